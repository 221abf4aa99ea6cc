"""``auslun bench soak``: a real server flies simulated runs back to back for a long stretch of
mission time (one hour by default, at x20: three minutes of wall time) while N viewers follow the
state stream; the server's memory, the messages lost and the state latency are reported.

- **Runs**: the shipped cases in turn (corridor, bay, yas), a new seed each, started as soon as
  the previous one ended, until the mission time flown adds up to ``--mission-time``.
- **Viewers**: ``--viewers`` websocket clients of ``/ws/state`` in this process, each reading as
  fast as messages come.
- **Lost**: each broadcast message carries ``seq`` (1, 2, ...; :mod:`gcs_server.api.ws`).  A
  viewer's lost messages are the numbers missing between the first and the last it received;
  the server counts, on its side, the messages replaced in a viewer's one-slot mailbox before
  the viewer took them (``/api/health`` ``stream.replaced``), the one way a message can be lost
  on TCP.  Both are printed; ``unexplained`` = lost - replaced (> 0 would be a loss the server
  did not count).
- **Events**: every viewer's events (from each message's ``events``) against the runs' stored
  event logs: a state may be replaced in a slow viewer's mailbox, its events never are.
- **Latency**: arrival at the viewer minus the state's ``wall_time`` (same machine clock), over
  the states of running runs (the heartbeat between runs repeats an old state); the catch-up
  state sent at connection is not counted.
- **Machine**: the viewers and the server share its cores with whatever else runs there; the
  1-minute load average at the start and the end is printed beside the figures.
- **Memory**: the server's resident set size (``VmRSS``), sampled every second.  Growth is
  measured from the end of a warm-up (the first 10 % of the mission time: imports, caches and
  SQLite's page cache fill during the first run) to the end, with the slope of a line fitted
  to the samples after the warm-up.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from auslun_core.cli.bench.server_proc import ServerProcess
from auslun_core.cli.common import CliError, emit, machine_description
from auslun_core.mission import load_mission

CASES = ("corridor", "bay", "yas")
WARMUP_FRACTION = 0.1


@dataclass
class _Viewer:
    received: int = 0
    lost: int = 0
    first_seq: int | None = None
    last_seq: int | None = None
    out_of_order: int = 0
    latencies_ms: list[float] = field(default_factory=list)
    events: list[tuple[float, str, str]] = field(default_factory=list)
    error: str | None = None


async def _view(url: str, v: _Viewer, sockets: list[Any]) -> None:
    """One viewer: reads every message as it comes (no task per message: the bench's own CPU
    is latency too) until the bench closes its socket."""
    import websockets

    try:
        async with websockets.connect(url, max_queue=None) as ws:
            sockets.append(ws)
            await ws.recv()  # the catch-up state: no seq, as old as it is
            async for text in ws:
                now = time.time()
                st = json.loads(text)
                seq = st.get("seq")
                if isinstance(seq, int):
                    if v.last_seq is not None:
                        if seq <= v.last_seq:
                            v.out_of_order += 1
                            continue
                        v.lost += seq - v.last_seq - 1
                    else:
                        v.first_seq = seq
                    v.last_seq = seq
                v.received += 1
                if st.get("events"):
                    v.events.extend((round(float(e["t_s"]), 3), e["kind"], e["reason"]) for e in st["events"])
                if st.get("status") == "running" and st.get("wall_time"):
                    v.latencies_ms.append((now - float(st["wall_time"])) * 1e3)
    except websockets.ConnectionClosedOK:
        pass
    except Exception as exc:  # a viewer that failed is reported, not hidden
        v.error = f"{type(exc).__name__}: {exc}"


def _cpu_s(pid: int) -> float | None:
    """User + system CPU seconds of a process (``/proc/PID/stat``)."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            parts = fh.read().rsplit(")", 1)[1].split()
        return (int(parts[11]) + int(parts[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return None


async def _soak(server: ServerProcess, mission_time_s: float, viewers: int, seed: int,
                progress: Any) -> dict[str, Any]:
    import httpx

    auth = server.auth()
    sockets: list[Any] = []
    vs = [_Viewer() for _ in range(viewers)]
    rss: list[tuple[float, int]] = []  # (mission time flown, bytes)
    async with httpx.AsyncClient(base_url=server.base, headers=auth, timeout=10.0) as c:
        mids = []
        for name in CASES:
            r = await c.post("/api/missions", json={"mission": load_mission(name).to_dict()})
            r.raise_for_status()
            mids.append(r.json()["id"])
        tasks = [asyncio.create_task(_view(f"ws://127.0.0.1:{server.port}/ws/state", v, sockets)) for v in vs]
        await asyncio.sleep(0.5)  # every viewer connected before the first run
        rss_start = server.rss_bytes()
        cpu0, wall0 = _cpu_s(server.pid), time.monotonic()
        load0 = os.getloadavg()[0]
        flown, runs = 0.0, 0
        outcomes: dict[str, int] = {}
        rid: str | None = None
        next_sample = time.monotonic()
        reported = 0.0
        while flown < mission_time_s:
            if rid is None:
                r = await c.post("/api/runs", json={"mission_id": mids[runs % len(mids)], "seed": seed + runs})
                if r.status_code == 409:  # the previous run is still closing
                    await asyncio.sleep(0.05)
                    continue
                r.raise_for_status()
                rid, runs = r.json()["id"], runs + 1
            run = (await c.get(f"/api/runs/{rid}")).json()
            t_run = float((run.get("snapshot") or {}).get("t_s") or 0.0)
            if run["status"] != "running":
                t_run = float(run.get("mission_time_s") or t_run)
                outcomes[run["outcome"] or run["status"]] = outcomes.get(run["outcome"] or run["status"], 0) + 1
                flown += t_run
                rid, t_run = None, 0.0
            now = time.monotonic()
            if now >= next_sample:
                b = server.rss_bytes()
                if b is not None:
                    rss.append((flown + t_run, b))
                next_sample = now + 1.0
            if progress is not None and flown + t_run > reported:
                progress(min(flown + t_run, mission_time_s) - reported)
                reported = min(flown + t_run, mission_time_s)
            if rid is not None and flown + t_run >= mission_time_s:
                await c.post(f"/api/runs/{rid}/abort")  # the mission time is flown: the bench ends here
                flown += t_run
                break
            await asyncio.sleep(0.2)
        wall_s = time.monotonic() - wall0
        cpu1 = _cpu_s(server.pid)
        load1 = os.getloadavg()[0]
        rss_end = server.rss_bytes()
        for _ in range(100):  # the last run closed, and its last state broadcast
            if rid is None or (await c.get(f"/api/runs/{rid}")).json()["status"] != "running":
                break
            await asyncio.sleep(0.1)
        await asyncio.sleep(0.3)
        published = int(((await c.get("/api/health")).json().get("stream") or {}).get("published") or 0)
        for _ in range(100):  # every viewer has read what was published by then (or gave up)
            if all(v.error is not None or (v.last_seq or 0) >= published for v in vs):
                break
            await asyncio.sleep(0.1)
        await asyncio.gather(*(ws.close() for ws in sockets))
        await asyncio.gather(*tasks)
        health = (await c.get("/api/health")).json()
        stored: list[tuple[float, str, str]] = []
        for r in (await c.get("/api/runs")).json():
            for line in (await c.get(f"/api/runs/{r['id']}/events.jsonl")).text.splitlines():
                e = json.loads(line)
                stored.append((round(float(e["t_s"]), 3), e["kind"], e["reason"]))
    return {"vs": vs, "stored_events": stored, "rss": rss, "rss_start": rss_start, "rss_end": rss_end,
            "flown_s": flown, "runs": runs, "load": (load0, load1),
            "outcomes": outcomes, "wall_s": wall_s, "health": health,
            "server_cpu_pct": None if cpu0 is None or cpu1 is None else 100.0 * (cpu1 - cpu0) / wall_s}


def bench_soak(mission_time_s: float = 3600.0, speed: float = 20.0, viewers: int = 50, seed: int = 1,
               work_dir: Path | None = None, progress: Any = None) -> dict[str, Any]:
    """The soak (module docstring); its figures."""
    work = work_dir if work_dir is not None else Path(tempfile.mkdtemp(prefix="auslun-soak-"))
    server = ServerProcess(work / "var", work / "serve.log", speed=speed)
    server.start()
    try:
        raw = asyncio.run(_soak(server, mission_time_s, viewers, seed, progress))
    finally:
        code = server.stop()
    vs: list[_Viewer] = raw["vs"]
    lat = np.asarray([x for v in vs for x in v.latencies_ms])
    t = np.asarray([s[0] for s in raw["rss"]])
    b = np.asarray([s[1] for s in raw["rss"]], dtype=float)
    after = t >= WARMUP_FRACTION * mission_time_s
    ref = float(b[after][0]) if after.any() else float(b[0]) if len(b) else float("nan")
    end = float(raw["rss_end"] or (b[-1] if len(b) else float("nan")))
    slope = float(np.polyfit(t[after], b[after], 1)[0]) if after.sum() >= 3 and np.ptp(t[after]) > 0 else 0.0
    stream = raw["health"].get("stream") or {}
    lost = sum(v.lost for v in vs)
    from collections import Counter

    stored = Counter(raw["stored_events"])
    events_lost = [sum((stored - Counter(v.events)).values()) for v in vs]
    events_extra = [sum((Counter(v.events) - stored).values()) for v in vs]
    return {
        "mission_time_s": round(raw["flown_s"], 1), "speed": speed, "viewers": viewers, "runs": raw["runs"],
        "outcomes": raw["outcomes"], "wall_s": round(raw["wall_s"], 1),
        "rss_start_mb": round((raw["rss_start"] or 0) / 2**20, 1), "rss_after_warmup_mb": round(ref / 2**20, 1),
        "rss_end_mb": round(end / 2**20, 1), "rss_max_mb": round(float(b.max()) / 2**20, 1) if len(b) else None,
        "rss_growth_pct": round(100.0 * (end - ref) / ref, 2) if ref > 0 else None,
        "rss_slope_mb_per_h": round(slope * 3600.0 / 2**20, 2),
        "messages_received": sum(v.received for v in vs), "messages_lost": lost,
        "messages_replaced_server": stream.get("replaced"), "messages_published": stream.get("published"),
        "unexplained_lost": max(0, lost - int(stream.get("replaced") or 0)),
        "out_of_order": sum(v.out_of_order for v in vs),
        "events_stored": sum(stored.values()), "events_lost": sum(events_lost),
        "events_lost_max_viewer": max(events_lost),
        "events_unstored": sum(events_extra), "events_dropped_server": stream.get("events_dropped"),
        "viewer_errors": [v.error for v in vs if v.error],
        "latency_p50_ms": float(np.percentile(lat, 50)) if len(lat) else None,
        "latency_p99_ms": float(np.percentile(lat, 99)) if len(lat) else None,
        "latency_max_ms": float(lat.max()) if len(lat) else None, "latency_samples": int(len(lat)),
        "server_cpu_pct": None if raw["server_cpu_pct"] is None else round(raw["server_cpu_pct"], 1),
        "load_average_1min": [round(x, 2) for x in raw["load"]],
        "storage": raw["health"].get("storage"), "server_exit_code": code, "work_dir": str(work),
    }


def cmd_bench_soak(args: argparse.Namespace) -> int:
    if not args.mission_time > 0:
        raise CliError(f"--mission-time: must be > 0 s, got {args.mission_time}")
    if not args.speed > 0:
        raise CliError(f"--speed: must be > 0, got {args.speed}")
    if args.viewers < 1:
        raise CliError(f"--viewers: must be >= 1, got {args.viewers}")
    from tqdm import tqdm

    with tqdm(total=args.mission_time, desc="bench soak", unit="mission s", file=sys.stderr,
              disable=args.no_progress, bar_format="{l_bar}{bar}| {n:.0f}/{total:.0f} mission s [{elapsed}<{remaining}]"
              ) as bar:
        res = bench_soak(args.mission_time, args.speed, args.viewers, args.seed,
                         work_dir=Path(args.work_dir) if args.work_dir else None, progress=bar.update)
    res["machine"] = machine_description()
    if args.json:
        emit(json.dumps(res, indent=2))
        return 0
    emit(f"{res['mission_time_s']:.0f} s of mission time at x{res['speed']:g} in {res['wall_s']:.0f} s of wall time: "
         f"{res['runs']} runs ({', '.join(f'{k} {v}' for k, v in sorted(res['outcomes'].items()))}), "
         f"{res['viewers']} viewers of /ws/state")
    emit(f"server RSS: {res['rss_start_mb']} MB at the start, {res['rss_after_warmup_mb']} MB after the warm-up, "
         f"{res['rss_end_mb']} MB at the end (max {res['rss_max_mb']} MB): growth {res['rss_growth_pct']} % "
         f"after the warm-up, slope {res['rss_slope_mb_per_h']} MB/h; server CPU {res['server_cpu_pct']} %")
    emit(f"messages: {res['messages_received']} received, {res['messages_lost']} lost (server: "
         f"{res['messages_replaced_server']} replaced unsent, of {res['messages_published']} published), "
         f"{res['unexplained_lost']} unexplained, {res['out_of_order']} out of order"
         + (f"; viewer errors: {res['viewer_errors']}" if res["viewer_errors"] else ""))
    emit(f"events: {res['events_stored']} in the store; missing at the viewers {res['events_lost']} in all (at most "
         f"{res['events_lost_max_viewer']} for one), {res['events_unstored']} streamed but not stored")
    if res["latency_p99_ms"] is not None:
        emit(f"state latency: p50 {res['latency_p50_ms']:.1f} ms, p99 {res['latency_p99_ms']:.1f} ms, "
             f"max {res['latency_max_ms']:.1f} ms over {res['latency_samples']} messages")
    st = res["storage"] or {}
    emit(f"storage: ok {st.get('ok')}, failed writes {st.get('failed_writes')}, pending {st.get('pending_writes')}; "
         f"server exit code {res['server_exit_code']}; loopback; machine: {res['machine']}, load average "
         f"{res['load_average_1min'][0]} at the start, {res['load_average_1min'][1]} at the end")
    return 0


def add_parsers(bench_sub: Any) -> None:
    """Register ``auslun bench soak``."""
    b = bench_sub.add_parser("soak", help="runs back to back for an hour of mission time with N state viewers",
                             description="Fly simulated runs back to back on a real server for --mission-time "
                                         "seconds of mission time while --viewers clients follow /ws/state: server "
                                         "RSS growth, messages lost and state latency (p50/p99), on loopback.")
    b.add_argument("--mission-time", type=float, default=3600.0, help="mission seconds to fly (default 3600)")
    b.add_argument("--speed", type=float, default=20.0, help="the server's simulated time per wall second")
    b.add_argument("--viewers", type=int, default=50)
    b.add_argument("--seed", type=int, default=1, help="the first run's seed (the next ones count up)")
    b.add_argument("--work-dir", help="where the data directory and the server's log go (default: a new temp dir)")
    b.add_argument("--no-progress", action="store_true", help="no progress bar")
    b.add_argument("--json", action="store_true")
    b.set_defaults(func=cmd_bench_soak)

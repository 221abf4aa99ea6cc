"""``auslun bench crash``: the server SIGKILLed at random moments of runs, again and again, on
one data directory; after each restart the database must pass ``PRAGMA integrity_check`` and
nothing the server had acknowledged may be missing.

Each cycle, while the server lives:

- a writer thread saves missions (``POST /api/missions``) and renames saved ones (``PUT``) at
  random intervals (0.05-0.4 s); a mission counts as *acknowledged* once its answer came;
- the main thread flies runs back to back on random saved missions (random seed; half of them
  whole missions, half cut at a random ``duration_s`` of 20-200 s of mission time; three in ten
  are aborted at a random moment); a run counts as *finished* once ``GET /api/runs/{id}`` says
  ``completed`` or ``aborted`` (a store read: the row is committed), and its record (status,
  outcome, summary, events, telemetry rows, replay states) is read then;
- a timer SIGKILLs the server at a random moment, 0.3-6 s of wall time into the cycle (whatever
  the server is doing: mid-run, mid-write, between runs, answering a request).

After the restart: ``PRAGMA integrity_check`` on the database file (a read-only connection
beside the server), then every acknowledged mission must be there with its last acknowledged
body (or the body of a request still unanswered at the kill), every finished run with the same
record, and no run may still be ``running`` (the run killed mid-flight is ``interrupted``).  A
restart is *clean* when all of that holds.
"""

from __future__ import annotations

import argparse
import json
import random
import sqlite3
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from auslun_core.cli.bench.server_proc import ServerProcess
from auslun_core.cli.common import CliError, emit, machine_description
from auslun_core.mission import load_mission

CASES = ("corridor", "bay", "yas")


@dataclass
class _Ledger:
    """What the server acknowledged: missions (id -> the bodies it may hold: the last
    acknowledged one and any sent after it whose answer never came) and finished runs' records."""

    missions: dict[str, list[dict[str, Any]]] = field(default_factory=dict)
    runs: dict[str, dict[str, Any]] = field(default_factory=dict)
    lock: threading.Lock = field(default_factory=threading.Lock)


def _run_record(c: Any, rid: str, now: dict[str, str] | None = None) -> dict[str, Any] | None:
    """A finished run's record as the API gives it (None while it is not finished; ``now``
    then says its mode)."""
    r = c.get(f"/api/runs/{rid}")
    r.raise_for_status()
    run = r.json()
    if run["status"] not in ("completed", "aborted"):
        if now is not None:
            now["doing"] = f"run {run['mode']}"
        return None
    events = c.get(f"/api/runs/{rid}/events.jsonl").text.splitlines()
    tel = c.get(f"/api/runs/{rid}/telemetry.csv").text.splitlines()
    rec = c.get(f"/api/runs/{rid}/record").json()
    return {"status": run["status"], "outcome": run["outcome"], "summary": run["summary"], "events": len(events),
            "telemetry_rows": len(tel) - 1, "states": len(rec.get("states", [])), "mission_id": run["mission_id"]}


def _normalised(name: str, body: dict[str, Any]) -> dict[str, Any]:
    """The mission as the server stores it (its name in the body, the file's normal form)."""
    from auslun_core.mission import Mission

    return Mission.from_dict(dict(body, name=name)).to_dict()


def _mission_writer(base: str, auth: dict[str, str], ledger: _Ledger, stop: threading.Event,
                    rng: random.Random, bodies: list[dict[str, Any]], counts: dict[str, int]) -> None:
    import httpx

    with httpx.Client(base_url=base, headers=auth, timeout=5.0) as c:
        while not stop.wait(rng.uniform(0.05, 0.4)):
            with ledger.lock:
                ids = list(ledger.missions)
            body = rng.choice(bodies)
            try:
                if ids and rng.random() < 0.3:
                    mid = rng.choice(ids)
                    name = f"renamed-{rng.randrange(10**6)}"
                    with ledger.lock:  # may be stored even if the answer never comes
                        ledger.missions[mid].append({"name": name, "mission": _normalised(name, body)})
                    r = c.put(f"/api/missions/{mid}", json={"name": name, "mission": body})
                    r.raise_for_status()
                    with ledger.lock:
                        ledger.missions[mid] = [{"name": r.json()["name"], "mission": r.json()["mission"]}]
                    counts["updates"] += 1
                else:
                    name = f"m-{rng.randrange(10**6)}"
                    r = c.post("/api/missions", json={"name": name, "mission": body})
                    r.raise_for_status()
                    with ledger.lock:
                        ledger.missions[r.json()["id"]] = [{"name": r.json()["name"], "mission": r.json()["mission"]}]
                    counts["creates"] += 1
            except httpx.HTTPError:
                if not stop.is_set():
                    counts["errors"] += 1  # an answer other than the kill's
                return


def _fly(base: str, auth: dict[str, str], ledger: _Ledger, kill_at: float, rng: random.Random,
         counts: dict[str, int], now: dict[str, str]) -> None:
    """Runs back to back until the kill; ``now["doing"]``: what the runs are at."""
    import httpx

    try:
        with httpx.Client(base_url=base, headers=auth, timeout=5.0) as c:
            while time.monotonic() < kill_at + 1.0:
                with ledger.lock:
                    ids = list(ledger.missions)
                if not ids:
                    time.sleep(0.05)
                    continue
                now["doing"] = "between runs"
                scenario = {"duration_s": rng.uniform(20.0, 200.0)} if rng.random() < 0.5 else None
                r = c.post("/api/runs", json={"mission_id": rng.choice(ids), "seed": rng.randrange(10**6),
                                               "scenario": scenario})
                if r.status_code == 409:  # the previous run is still being closed
                    time.sleep(0.05)
                    continue
                r.raise_for_status()
                rid = r.json()["id"]
                counts["runs_started"] += 1
                abort_at = time.monotonic() + rng.uniform(0.1, 3.0) if rng.random() < 0.3 else None
                now["doing"] = "run starting"
                while True:
                    if abort_at is not None and time.monotonic() >= abort_at:
                        c.post(f"/api/runs/{rid}/abort")
                        abort_at = None
                    rec = _run_record(c, rid, now)
                    if rec is not None:
                        with ledger.lock:
                            ledger.runs[rid] = rec
                        counts["runs_finished"] += 1
                        now["doing"] = "between runs"
                        break
                    time.sleep(0.1)
    except httpx.HTTPError:
        pass


def integrity_check(db: Path) -> str:
    """``PRAGMA integrity_check`` of the database file through a read-only connection ("ok" when sound)."""
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=10.0)
    try:
        rows = con.execute("PRAGMA integrity_check").fetchall()
    finally:
        con.close()
    return "; ".join(str(r[0]) for r in rows)


def _verify(server: ServerProcess, ledger: _Ledger) -> dict[str, Any]:
    import httpx

    out: dict[str, Any] = {"integrity": integrity_check(server.data_dir / "auslun.sqlite3"), "missions_lost": [],
                           "missions_changed": [], "runs_lost": [], "runs_changed": [], "runs_left_running": []}
    with httpx.Client(base_url=server.base, timeout=10.0) as c:
        for mid, bodies in ledger.missions.items():
            r = c.get(f"/api/missions/{mid}")
            if r.status_code == 404:
                out["missions_lost"].append(mid)
                continue
            m = r.json()
            if not any(m["name"] == b["name"] and m["mission"] == b["mission"] for b in bodies):
                out["missions_changed"].append(mid)
        for rid, rec in ledger.runs.items():
            if c.get(f"/api/runs/{rid}").status_code == 404:
                out["runs_lost"].append(rid)
                continue
            if _run_record(c, rid) != rec:
                out["runs_changed"].append(rid)
        runs = c.get("/api/runs").json()
        out["runs_left_running"] = [r["id"] for r in runs if r["status"] == "running"]
        out["interrupted"] = sum(1 for r in runs if r["status"] == "interrupted")
    out["clean"] = out["integrity"] == "ok" and not any(out[k] for k in (
        "missions_lost", "missions_changed", "runs_lost", "runs_changed", "runs_left_running"))
    return out


def bench_crash(kills: int = 20, seed: int = 1, speed: float = 50.0, work_dir: Path | None = None,
                progress: Any = None, kill_window_s: tuple[float, float] = (0.3, 6.0)) -> dict[str, Any]:
    """``kills`` SIGKILLs and restarts on one data directory, each a random time within
    ``kill_window_s`` into its cycle; the figures (module docstring)."""
    import numpy as np

    rng = random.Random(seed)
    work = work_dir if work_dir is not None else Path(tempfile.mkdtemp(prefix="auslun-crash-"))
    server = ServerProcess(work / "var", work / "serve.log", speed=speed)
    bodies = [load_mission(name).to_dict() for name in CASES]
    ledger = _Ledger()
    counts = {"creates": 0, "updates": 0, "errors": 0, "runs_started": 0, "runs_finished": 0}
    cycles: list[dict[str, Any]] = []
    restart_s = [server.start()]
    try:
        auth = server.auth()
        for k in range(kills):
            stop = threading.Event()
            writer = threading.Thread(target=_mission_writer, args=(server.base, auth, ledger, stop,
                                                                    random.Random(rng.random()), bodies, counts),
                                      daemon=True)
            writer.start()
            kill_after_s = rng.uniform(*kill_window_s)
            kill_at = time.monotonic() + kill_after_s
            now = {"doing": "no mission yet"}
            seen: dict[str, str] = {}

            def kill(now: dict[str, str] = now, seen: dict[str, str] = seen, stop: threading.Event = stop) -> None:
                seen["doing"] = now["doing"]
                stop.set()
                server.kill()

            timer = threading.Timer(kill_after_s, kill)
            timer.start()
            _fly(server.base, auth, ledger, kill_at, rng, counts, now)
            timer.join()
            doing = seen["doing"]
            writer.join(timeout=10)
            restart_s.append(server.start())
            check = _verify(server, ledger)
            cycles.append({"kill": k + 1, "after_s": round(kill_after_s, 3), "doing": doing,
                           "restart_s": round(restart_s[-1], 2), **check})
            if progress is not None:
                progress(cycles[-1])
    finally:
        server.stop()
    lost = sum(len(c["missions_lost"]) + len(c["missions_changed"]) + len(c["runs_lost"]) + len(c["runs_changed"])
               for c in cycles)
    doing_counts: dict[str, int] = {}
    for c in cycles:
        doing_counts[c["doing"]] = doing_counts.get(c["doing"], 0) + 1
    return {"kills": kills, "seed": seed, "speed": speed, "clean_restarts": sum(1 for c in cycles if c["clean"]),
            "integrity_ok": sum(1 for c in cycles if c["integrity"] == "ok"), "lost_or_changed": lost,
            "missions_acknowledged": len(ledger.missions), "mission_writes_acknowledged": counts["creates"]
            + counts["updates"], "runs_started": counts["runs_started"], "runs_finished": len(ledger.runs),
            "runs_interrupted": cycles[-1]["interrupted"] if cycles else 0, "killed_while": doing_counts,
            "restart_s_median": float(np.median(restart_s)), "restart_s_max": float(np.max(restart_s)),
            "work_dir": str(work), "cycles": cycles}


def cmd_bench_crash(args: argparse.Namespace) -> int:
    if args.kills < 1:
        raise CliError(f"--kills: must be >= 1, got {args.kills}")
    if not args.speed > 0:
        raise CliError(f"--speed: must be > 0, got {args.speed}")
    from tqdm import tqdm

    with tqdm(total=args.kills, desc="bench crash", unit="kill", file=sys.stderr, disable=args.no_progress) as bar:
        res = bench_crash(args.kills, args.seed, args.speed,
                          work_dir=Path(args.work_dir) if args.work_dir else None,
                          progress=lambda c: (bar.update(1), bar.set_postfix(clean=c["clean"], doing=c["doing"])))
    res["machine"] = machine_description()
    if args.json:
        emit(json.dumps(res, indent=2))
        return 0 if res["clean_restarts"] == res["kills"] else 1
    emit(f"{'kill':>4} {'after_s':>7} {'killed while':<20} {'restart_s':>9} {'integrity':<9} {'lost':>4} clean")
    for c in res["cycles"]:
        n_lost = len(c["missions_lost"]) + len(c["missions_changed"]) + len(c["runs_lost"]) + len(c["runs_changed"])
        emit(f"{c['kill']:>4} {c['after_s']:>7.2f} {c['doing']:<20} {c['restart_s']:>9.2f} {c['integrity']:<9} "
             f"{n_lost:>4} {'yes' if c['clean'] else 'NO'}")
    emit(f"clean restarts {res['clean_restarts']}/{res['kills']} (integrity_check ok {res['integrity_ok']}), "
         f"data lost or changed: {res['lost_or_changed']}")
    emit(f"acknowledged: {res['missions_acknowledged']} missions ({res['mission_writes_acknowledged']} writes), "
         f"{res['runs_finished']} finished runs of {res['runs_started']} started, {res['runs_interrupted']} "
         f"interrupted by the kills; restart median {res['restart_s_median']:.1f} s, max {res['restart_s_max']:.1f} s")
    emit(f"seed {res['seed']}, runs at x{res['speed']:g}, loopback; data in {res['work_dir']}; "
         f"machine: {res['machine']}")
    return 0 if res["clean_restarts"] == res["kills"] else 1


def add_parsers(bench_sub: Any) -> None:
    """Register ``auslun bench crash``."""
    b = bench_sub.add_parser("crash", help="SIGKILL the server at random moments of runs; check the store each restart",
                             description="Kill a real server (SIGKILL) at random moments of runs, restart it on the "
                                         "same data, and check PRAGMA integrity_check and that no acknowledged "
                                         "mission or finished run is lost. Exit code 1 if a restart is not clean.")
    b.add_argument("--kills", type=int, default=20)
    b.add_argument("--seed", type=int, default=1)
    b.add_argument("--speed", type=float, default=50.0, help="the server's simulated time per wall second")
    b.add_argument("--work-dir", help="where the data directory and the server's log go (default: a new temp dir)")
    b.add_argument("--no-progress", action="store_true", help="no progress bar")
    b.add_argument("--json", action="store_true")
    b.set_defaults(func=cmd_bench_crash)

"""``auslun bench mission`` and ``auslun bench link``: whole missions timed, in the simulated
world in fresh processes (mission time over wall time, start-up included), and over
MAVLink/UDP on loopback against the simulated vehicle (on the camera's onboard detections and
on rendered video with the GCS's template detector)."""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from auslun_core.cli.common import CliError, emit, machine_description
from auslun_core.sim.scenario import load_scenario

_STARTUP_CODE = ("import sys; from auslun_core.cli import build_parser; build_parser(['simulate']); "
                 "import auslun_core.sim.runner; from auslun_core.sim.scenario import load_scenario; "
                 "load_scenario(sys.argv[1])")


def _mission_wall(scenario: str, seed: int) -> tuple[float, float]:
    """Wall time of ``auslun simulate`` in a fresh process, and its mission time (s)."""
    t0 = time.perf_counter()
    out = subprocess.run(
        [sys.executable, "-m", "auslun_core.cli", "simulate", "--scenario", scenario, "--seed", str(seed),
         "--json"], capture_output=True, text=True, check=True, env={**os.environ, "PYTHONHASHSEED": "0"},
    )
    wall = time.perf_counter() - t0
    return wall, float(json.loads(out.stdout).get("sim_time_s") or 0.0)


def _startup_wall(scenario: str) -> float:
    """Wall time of a fresh process that imports what ``auslun simulate`` imports and loads the
    scenario, but flies nothing: the start-up part of :func:`_mission_wall`."""
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", _STARTUP_CODE, scenario], capture_output=True, check=True,
                   env={**os.environ, "PYTHONHASHSEED": "0"})
    return time.perf_counter() - t0


def cmd_bench_mission(args: argparse.Namespace) -> int:
    """Wall time of whole simulated missions in fresh processes (start-up included), and of the
    start-up alone (the same imports and scenario, no mission): the mission loop is their
    difference.  Where bytecode is not cached (``PYTHONDONTWRITEBYTECODE``), every fresh process
    compiles the modules it imports, and the start-up says so."""
    rows = []
    for scen in args.scenarios:
        load_scenario(scen)
        walls, sims, starts = [], [], []
        for k in range(args.repeat):
            wall_k, sim_k = _mission_wall(scen, args.seed + k)
            walls.append(wall_k)
            sims.append(sim_k)
            starts.append(_startup_wall(scen))
        wall = statistics.median(walls)
        sim = statistics.median(sims)
        start = statistics.median(starts)
        loop = statistics.median(w - s for w, s in zip(walls, starts, strict=True))
        speedup = sim / wall if wall else math.nan
        rows.append({"scenario": scen, "wall_s": wall, "startup_s": start, "loop_s": loop, "mission_time_s": sim,
                     "speedup": speedup, "runs": args.repeat})
    cached = not os.environ.get("PYTHONDONTWRITEBYTECODE")
    if args.json:
        emit(json.dumps({"machine": machine_description(), "bytecode_cached": cached, "rows": rows}, indent=2))
        return 0
    emit(f"{'scenario':<10} {'mission_s':>10} {'wall_s':>8} {'startup_s':>10} {'loop_s':>8} {'x real time':>12}")
    for r in rows:
        emit(f"{r['scenario']:<10} {r['mission_time_s']:>10.1f} {r['wall_s']:>8.2f} {r['startup_s']:>10.2f} "
             f"{r['loop_s']:>8.2f} {r['speedup']:>12.0f}")
    emit(f"medians of {args.repeat} missions per scenario, each in a fresh process (start-up counted in wall_s; "
         f"startup_s: the same imports and scenario without the mission; loop_s: their difference); "
         f"bytecode {'cached' if cached else 'NOT cached (PYTHONDONTWRITEBYTECODE): each process compiles'}; "
         f"machine: {machine_description()}")
    return 0


def _link_table(rows: list[dict[str, Any]]) -> None:
    emit(f"{'transport':<10} {'autopilot':<10} {'route':<8} {'speed':>5} {'outcome':<8} {'handoff_s':>9} "
         f"{'target_err_m':>12} {'wall_s':>7} {'frames':>7} {'msgs_rx':>8} {'msgs_lost':>9} {'det_fps':>8} "
         f"{'lost':>5} {'latency_ms':>10} {'timing':>7}")
    for r in rows:
        hand = "-" if r["time_to_handoff_s"] is None else f"{r['time_to_handoff_s']:.1f}"
        err = "-" if r["target_error_m"] is None else f"{r['target_error_m']:.2f}"
        fps = f"{r['detector_fps']:.1f}" if "detector_fps" in r else "-"
        v = r.get("video") or {}
        lost = str(v.get("frames_lost", "-"))
        lat = f"{v['latency_ms']:.1f}" if v.get("latency_measured") else "-"
        m = r["mavlink"]
        emit(f"{r['transport']:<10} {r['autopilot']:<10} {r['route']:<8} {r['speed']:>5g} {r['outcome']:<8} "
             f"{hand:>9} {err:>12} {r['wall_s']:>7.1f} {r['frames']:>7} {m['received']:>8} {m['lost']:>9} {fps:>8} "
             f"{lost:>5} {lat:>10} {v.get('timing', '-'):>7}")
    for r in rows:
        if r.get("video"):
            emit(f"{r['transport']}: 1280 px H.264 at 2 Mbit/s, 5 frames per simulated s; render "
                 f"{r['render_ms_mean']:.0f} ms, encode {r['encode_ms_mean']:.1f} ms, detector full frame "
                 f"{r['full_ms_mean']:.0f} ms ({r['full_searches']}), ROI {r['roi_ms_mean']:.0f} ms "
                 f"({r['roi_searches']})")


#: ``bench link``'s transports: the camera's onboard detections over MAVLink, or video.
LINK_TRANSPORTS = ("onboard", "udp", "rtp", "rtsp")
#: ``bench link --router``: none (vehicle and GCS direct), or each mission also flown through MAVProxy
LINK_ROUTERS = ("none", "mavproxy")


def _routed_vs_direct(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per transport and autopilot with both a direct and a routed row: routed time to handoff
    over direct, and the same counted from the first target detection (None unless both reached
    it): on a real link the search may find the target in passing or on the scan, which the
    router does not decide."""
    out = []
    for r in rows:
        if r["route"] == "direct":
            continue
        d = next((x for x in rows if x["route"] == "direct" and x["transport"] == r["transport"]
                  and x["autopilot"] == r["autopilot"]), None)
        if d is None:
            continue
        a, b = d["time_to_handoff_s"], r["time_to_handoff_s"]
        fa, fb = d.get("target_found_s"), r.get("target_found_s")
        after = None
        if None not in (a, b, fa, fb) and a > fa:
            after = (b - fb) / (a - fa)
        out.append({"transport": r["transport"], "autopilot": r["autopilot"], "route": r["route"],
                    "direct_handoff_s": a, "routed_handoff_s": b,
                    "handoff_ratio": b / a if a and b is not None else None,
                    "direct_found_s": fa, "routed_found_s": fb, "after_found_ratio": after,
                    "direct_loss": d["mavlink"]["loss"], "routed_loss": r["mavlink"]["loss"],
                    "router_cpu_s": r.get("router_cpu_s")})
    return out


def _mavproxy_factory(exe: Any, workdir: Path, figures: dict[str, Any]) -> Any:
    """A router factory for :func:`~auslun_core.drivers.vehicle_sim.loopback.run_mavlink_mission`:
    MAVProxy with one output, in ``workdir``; its start-up time and the CPU time it used go
    into ``figures`` (``router_startup_s``, ``router_cpu_s``) before it is stopped."""
    from auslun_core.drivers.vehicle_sim.mavproxy import mavproxy_router

    @contextmanager
    def factory() -> Iterator[Any]:
        with mavproxy_router(workdir, 1, executable=exe) as r:
            try:
                yield r
            finally:
                figures.update(router_startup_s=r.startup_s, router_cpu_s=r.cpu_s())

    return factory


def cmd_bench_link(args: argparse.Namespace) -> int:
    """Whole missions over MAVLink/UDP on loopback, one per transport and autopilot style: the
    camera's onboard detections, then the GCS's template detector on H.264 video over MPEG-TS/UDP,
    RTP and RTSP (where gst-rtsp-server is installed; the row says why not otherwise)."""
    import numpy as np

    from auslun_core.drivers.vehicle_sim.loopback import run_mavlink_mission
    from auslun_core.drivers.video import rtsp_available

    for name, v in (("--speed", args.speed), ("--video-speed", args.video_speed)):
        if not (math.isfinite(v) and v > 0):
            raise CliError(f"{name}: must be > 0, got {v}")
    transports = [t.strip() for t in args.transports.split(",") if t.strip()]
    autopilots = [a.strip() for a in args.autopilots.split(",") if a.strip()]
    for t in transports:
        if t not in LINK_TRANSPORTS:
            raise CliError(f"--transports: {t!r} is not one of {', '.join(LINK_TRANSPORTS)}")
    for a in autopilots:
        if a not in ("auslun", "ardupilot"):
            raise CliError(f"--autopilots: {a!r} is not auslun or ardupilot")
    if args.no_video:
        transports = ["onboard"]
    exe = None
    if args.router == "mavproxy":
        from auslun_core.drivers.vehicle_sim.mavproxy import find_mavproxy

        exe = find_mavproxy(args.mavproxy)
        if exe is None:
            raise CliError(f"--router mavproxy: no mavproxy.py at {args.mavproxy or 'the default place'} "
                           "(make mavproxy-deps, or --mavproxy PATH / $AUSLUN_MAVPROXY)")
    scenario = load_scenario(args.scenario, rng=np.random.default_rng([args.seed, 1]))
    rows: list[dict[str, Any]] = []
    skipped: list[dict[str, str]] = []
    with tempfile.TemporaryDirectory(prefix="auslun-bench-link-") as tmp:
        for transport in transports:
            if transport == "rtsp":
                ok, why = rtsp_available()
                if not ok:
                    skipped.append({"transport": "rtsp", "reason": why})
                    emit(f"RTSP row skipped: {why}", err=True)
                    continue
            for autopilot in autopilots:
                speed = args.speed if transport == "onboard" else args.video_speed
                for route in ("direct",) if exe is None else ("direct", "mavproxy"):
                    if not args.json:
                        via = "" if route == "direct" else f", through {route}"
                        emit(f"flying {scenario.name} (seed {args.seed}) over MAVLink at x{speed:g}, {transport}, "
                             f"{autopilot} autopilot{via} ...", err=True, flush=True)
                    figures: dict[str, Any] = {}
                    router = (None if route == "direct"
                              else _mavproxy_factory(exe, Path(tmp) / f"mavproxy-{len(rows)}", figures))
                    res = run_mavlink_mission(scenario, args.seed, speed=speed, autopilot=autopilot,
                                              video=None if transport == "onboard" else transport, router=router)
                    found = next((m["t"] for m in res.modes if m["mode"] == "TRACK_TARGET"), None)
                    rows.append({"transport": transport, "autopilot": autopilot, "route": route,
                                 "detections": res.link["detections"], "speed": speed, "outcome": res.outcome,
                                 "time_to_handoff_s": res.time_to_handoff_s, "target_found_s": found,
                                 "target_error_m": res.target_error_m,
                                 "laser_updates": res.estimator["target"]["bearing_range"], **res.link, **figures})
    compared = _routed_vs_direct(rows)
    if args.json:
        emit(json.dumps({"scenario": scenario.name, "seed": args.seed, "machine": machine_description(),
                         "rows": rows, "routed_vs_direct": compared, "skipped": skipped}, indent=2, default=float))
        return 0
    _link_table(rows)
    for c in compared:
        ratio = "-" if c["handoff_ratio"] is None else f"{c['handoff_ratio']:.3f}"
        after = "-" if c["after_found_ratio"] is None else f"{c['after_found_ratio']:.3f}"
        found = ("" if None in (c["routed_found_s"], c["direct_found_s"])
                 else f" (target found at {c['routed_found_s']:.1f} / {c['direct_found_s']:.1f} s)")
        cpu = "" if c["router_cpu_s"] is None else f"; MAVProxy used {c['router_cpu_s']:.1f} s of CPU"
        emit(f"{c['transport']}, {c['autopilot']}: through {c['route']} / direct time to handoff = {ratio}, "
             f"from the first detection {after}{found}; MAVLink loss {100 * c['routed_loss']:.2f} % / "
             f"{100 * c['direct_loss']:.2f} %{cpu}")
    emit(f"{scenario.name}, seed {args.seed}; vehicle and GCS on loopback; msgs_rx/msgs_lost: MAVLink messages the "
         f"GCS received from the vehicle and lost by sequence number; machine: {machine_description()}")
    return 0


def add_parsers(bench_sub: Any) -> None:
    """Register ``auslun bench link`` and ``auslun bench mission`` on the ``bench`` sub-command parsers."""
    lk = bench_sub.add_parser("link", help="whole missions over MAVLink, one per video transport and autopilot style",
                              description="Fly a mission over MAVLink/UDP on loopback against the simulated "
                                          "vehicle once per transport (the camera's onboard detections; rendered "
                                          "1280 px H.264 video over MPEG-TS/UDP, RTP and RTSP with the GCS's "
                                          "template detector) and autopilot style (auslun, ardupilot). Prints the "
                                          "outcome, time to handoff, target error, wall time, the MAVLink messages "
                                          "received and lost, the detector's rate, frames lost and the measured "
                                          "video latency. With --router mavproxy each mission is also flown "
                                          "through MAVProxy as a router.")
    lk.add_argument("--scenario", default="corridor", help="scenario name or file (default corridor)")
    lk.add_argument("--seed", type=int, default=3)
    lk.add_argument("--speed", type=float, default=10.0, help="vehicle speed with onboard detections (default 10)")
    lk.add_argument("--video-speed", type=float, default=2.0, help="vehicle speed on video (default 2)")
    lk.add_argument("--no-video", action="store_true", help="only the onboard-detection missions")
    lk.add_argument("--transports", default=",".join(LINK_TRANSPORTS),
                    help=f"comma-separated, of {', '.join(LINK_TRANSPORTS)} (default all)")
    lk.add_argument("--autopilots", default="auslun,ardupilot", help="comma-separated (default auslun,ardupilot)")
    lk.add_argument("--router", choices=LINK_ROUTERS, default="none",
                    help="mavproxy: fly each mission twice, direct and through MAVProxy as a router "
                         "(make mavproxy-deps), and compare the times to handoff (default none)")
    lk.add_argument("--mavproxy", metavar="PATH",
                    help="with --router mavproxy: the mavproxy.py to run (default $AUSLUN_MAVPROXY, "
                         "else .venv-mavproxy/bin/mavproxy.py of the checkout)")
    lk.add_argument("--json", action="store_true")
    lk.set_defaults(func=cmd_bench_link)

    b = bench_sub.add_parser("mission", help="speed of whole simulated missions (x real time)",
                             description="Run missions in fresh processes and report mission time / wall time.")
    b.add_argument("scenarios", nargs="*", default=["yas"])
    b.add_argument("--repeat", type=int, default=3)
    b.add_argument("--seed", type=int, default=1)
    b.add_argument("--json", action="store_true")
    b.set_defaults(func=cmd_bench_mission)

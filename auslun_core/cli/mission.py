"""``auslun simulate``, ``auslun campaign`` and ``auslun bench mission``: the closed mission
loop in the simulated world.  Part of the command-line edge (prints, degrees, exit code 2)."""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from auslun_core.cli.common import emit
from auslun_core.sim.scenario import load_scenario


def _modes_table(res: dict[str, Any]) -> list[str]:
    out = [f"{'t_s':>8}  {'mode':<13} reason"]
    for m in res["modes"]:
        out.append(f"{m['t']:>8.1f}  {m['mode']:<13} {m['reason']}")
    return out


def cmd_simulate(args: argparse.Namespace) -> int:
    import numpy as np

    from auslun_core.sim.runner import run_mission

    scenario = load_scenario(args.scenario, rng=np.random.default_rng([args.seed, 1]))
    if args.link == "mavlink":
        from auslun_core.drivers.vehicle_sim.loopback import run_mavlink_mission

        if args.plot or args.trigger_recovery_at is not None:
            emit("error: --plot and --trigger-recovery-at are not available with --link mavlink yet", err=True)
            return 2
        res = run_mavlink_mission(scenario, args.seed, speed=args.speed)
    else:
        res = run_mission(scenario, args.seed, trigger_recovery_at_s=args.trigger_recovery_at,
                          recovery_test_duration_s=args.recovery_duration, keep_history=bool(args.plot))
    doc = res.to_dict(with_events=False)
    if args.log:
        with open(args.log, "w") as fh:
            for ev in res.events:
                fh.write(json.dumps(ev, default=float) + "\n")
    if args.plot:
        _plot_mission(args.plot, scenario, res)
    if args.json:
        emit(json.dumps(doc, indent=2, default=float))
        return 0
    emit(f"{scenario.name} (seed {args.seed}): {res.outcome} after {res.sim_time_s:.1f} s of mission time")
    emit("\n".join(_modes_table(doc)))
    tth = "-" if res.time_to_handoff_s is None else f"{res.time_to_handoff_s:.1f} s"
    err = "-" if res.target_error_m is None else f"{res.target_error_m:.2f} m"
    emit(f"time to handoff {tth}; target localization error {err}; "
          f"minimum USV-to-target distance {res.min_usv_target_distance_m:.1f} m")
    for r in res.recoveries:
        dur = "" if r["t_end"] is None else f", {r['t_end'] - r['t_start']:.1f} s"
        emit(f"recovery ({r['kind']}) at {r['t_start']:.1f} s: {'success' if r['success'] else 'failed'}{dur}")
    for name, c in res.estimator.items():
        rej = ", ".join(f"{k} {v}" for k, v in sorted(c["rejected"].items())) or "none"
        emit(f"{name} estimator: {c['accepted']} updates accepted ({c['bearing_range']} bearing-range); "
              f"gated out: {rej}")
    if args.log:
        emit(f"events written to {args.log}")
    if args.plot:
        emit(f"figure written to {args.plot}")
    return 0


def _plot_mission(path: str, scenario: Any, res: Any) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from auslun_core.supervision.supervisor import Mode

    h = res.history
    t = np.asarray(h["t"])
    mode = np.asarray(h["mode"], dtype=int)
    names = list(Mode)
    colours = plt.get_cmap("tab10")
    fig = plt.figure(figsize=(14, 8))
    ax_p = fig.add_subplot(2, 2, 1)
    ax_y = fig.add_subplot(2, 2, 3, sharex=ax_p)
    ax_v = fig.add_subplot(1, 2, 2)
    for ax, key, label in ((ax_p, "pitch_deg", "pod pitch (deg, down +)"), (ax_y, "yaw_deg", "pod yaw (deg, left +)")):
        ax.plot(t, h[key], lw=0.8, color="black")
        ax.set_ylabel(label)
        ax2 = ax.twinx() if key == "pitch_deg" else None
        if ax2 is not None:
            ax2.plot(t, h["hfov_deg"], lw=0.8, color="#d62728")
            ax2.set_ylabel("HFOV (deg)", color="#d62728")
        start = 0
        for k in range(1, len(t) + 1):
            if k == len(t) or mode[k] != mode[start]:
                ax.axvspan(t[start], t[k - 1], color=colours(mode[start] % 10), alpha=0.15, lw=0)
                start = k
    handles = [plt.Rectangle((0, 0), 1, 1, color=colours(i % 10), alpha=0.3) for i in sorted(set(mode.tolist()))]
    ax_p.legend(handles, [names[i].value for i in sorted(set(mode.tolist()))], fontsize=7, loc="upper right")
    ax_y.set_xlabel("mission time (s)")
    poly = np.asarray(scenario.mission.polygon_xy_m + (scenario.mission.polygon_xy_m[0],))
    ax_v.plot(poly[:, 0], poly[:, 1], color="black", lw=1.2, label="search polygon")
    usv = np.asarray(h.get("usv_xy", []))
    if len(usv):
        ax_v.plot(usv[:, 0], usv[:, 1], color="#1f77b4", lw=1.2, label="USV track (truth)")
    tx, ty = scenario.target_xy_m
    ax_v.plot([tx], [ty], marker="*", ms=14, color="#d62728", ls="none", label="target (truth)")
    ux, uy = scenario.mission.uav_xy_m
    ax_v.plot([ux], [uy], marker="^", ms=10, color="black", ls="none", label="UAV")
    ax_v.set_aspect("equal")
    ax_v.set_xlabel("x east (m)")
    ax_v.set_ylabel("y north (m)")
    ax_v.legend(fontsize=8)
    ax_v.set_title(f"{scenario.name}, seed {res.seed}: {res.outcome}")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def cmd_campaign(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from auslun_core.sim.campaign import run_campaign

    load_scenario(args.scenario)  # validate before starting workers
    after = None if args.no_recovery_test else args.recovery_test_after
    with tqdm(total=args.runs, desc=f"campaign {args.scenario}", unit="run", file=sys.stderr,
              disable=args.no_progress) as bar:
        summary, results = run_campaign(args.scenario, args.runs, base_seed=args.seed, workers=args.workers,
                                        recovery_test_after_guide_s=after, progress=lambda: bar.update(1),
                                        engine=args.engine, scheduler=args.scheduler)
    if args.results:
        with open(args.results, "w") as fh:
            for r in results:
                fh.write(json.dumps(r, default=float) + "\n")
    if args.json:
        emit(json.dumps(summary, indent=2, default=float))
        return 0
    lo, hi = summary["completion_ci95"]
    emit(f"{args.scenario}: {summary['runs']} runs (seeds {args.seed}..{args.seed + args.runs - 1})")
    emit(f"  mission completion      {100 * summary['completion_rate']:.1f} % (95 % Wilson CI {100 * lo:.1f}"
          f"-{100 * hi:.1f} %)")
    if summary["recovery_success_rate"] is not None:
        rl, rh = summary["recovery_ci95"]
        emit(f"  recovery success        {100 * summary['recovery_success_rate']:.1f} % of "
              f"{summary['recoveries']} recoveries (95 % CI {100 * rl:.1f}-{100 * rh:.1f} %)")
    t = summary["time_to_handoff_s"]
    if t["median"] is not None:
        emit(f"  time to handoff         median {t['median']:.1f} s, p95 {t['p95']:.1f} s")
    e = summary["target_error_m"]
    if e["mean"] is not None:
        emit(f"  target localization     mean {e['mean']:.2f} m, p95 {e['p95']:.2f} m")
    if summary["failures"]:
        emit("  failed runs: " + ", ".join(f"{k}: {v}" for k, v in summary["failures"].items()))
    return 0


def cmd_bench_mission(args: argparse.Namespace) -> int:
    """Wall time of whole simulated missions in fresh processes (start-up included)."""
    from auslun_core.cli.common import machine_description

    rows = []
    for scen in args.scenarios:
        load_scenario(scen)
        walls, sims = [], []
        for k in range(args.repeat):
            t0 = time.perf_counter()
            out = subprocess.run(
                [sys.executable, "-m", "auslun_core.cli", "simulate", "--scenario", scen, "--seed", str(args.seed + k),
                 "--json"], capture_output=True, text=True, check=True, env={**os.environ, "PYTHONHASHSEED": "0"},
            )
            walls.append(time.perf_counter() - t0)
            sims.append(float(json.loads(out.stdout).get("sim_time_s") or 0.0))
        wall = statistics.median(walls)
        sim = statistics.median(sims)
        speedup = sim / wall if wall else math.nan
        rows.append({"scenario": scen, "wall_s": wall, "mission_time_s": sim, "speedup": speedup,
                     "runs": args.repeat})
    if args.json:
        emit(json.dumps({"machine": machine_description(), "rows": rows}, indent=2))
        return 0
    emit(f"{'scenario':<10} {'mission_s':>10} {'wall_s':>8} {'x real time':>12}")
    for r in rows:
        emit(f"{r['scenario']:<10} {r['mission_time_s']:>10.1f} {r['wall_s']:>8.2f} {r['speedup']:>12.0f}")
    emit(f"medians of {args.repeat} missions per scenario, each in a fresh process (start-up counted); "
          f"machine: {machine_description()}")
    return 0


def add_parsers(sub: Any, bench_sub: Any) -> None:
    s = sub.add_parser("simulate", help="one simulated mission, faster than real time",
                       description="Run one seeded mission in the simulated world: search, localize, guide, "
                                   "recover, hand off.")
    s.add_argument("--scenario", default="yas", help="yas, corridor, bay or a scenario JSON file (default yas)")
    s.add_argument("--seed", type=int, default=1)
    s.add_argument("--trigger-recovery-at", type=float, metavar="SECONDS",
                   help="force a USV visual loss (operator recovery test) at this mission time")
    s.add_argument("--recovery-duration", type=float, default=8.0, help="length of the forced loss (s, default 8)")
    s.add_argument("--log", metavar="FILE.jsonl", help="write every event as JSON lines")
    s.add_argument("--plot", metavar="FILE.png", help="pod histories with mode bands, and the plan view")
    s.add_argument("--link", choices=["sim", "mavlink"], default="sim",
                   help="sim: in-process world (default); mavlink: the simulated vehicle over MAVLink/UDP on loopback")
    s.add_argument("--speed", type=float, default=10.0, help="with --link mavlink: simulated s per wall s (default 10)")
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.set_defaults(func=cmd_simulate)

    c = sub.add_parser("campaign", help="Monte Carlo campaign of simulated missions",
                       description="Many seeded missions: completion rate (Wilson CI), recovery success, "
                                   "time to handoff, target localization error.")
    c.add_argument("--scenario", default="yas")
    c.add_argument("--runs", type=int, default=200)
    c.add_argument("--seed", type=int, default=1, help="first seed (runs use seed, seed+1, ...)")
    c.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    c.add_argument("--engine", choices=["local", "dask"], default="local")
    c.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler address (with --engine dask)")
    c.add_argument("--recovery-test-after", type=float, default=20.0, metavar="SECONDS",
                   help="forced USV visual loss this long after GUIDE starts, in every run (default 20)")
    c.add_argument("--no-recovery-test", action="store_true", help="no forced visual loss")
    c.add_argument("--results", metavar="FILE.jsonl", help="write every run's result")
    c.add_argument("--json", action="store_true")
    c.add_argument("--no-progress", action="store_true")
    c.set_defaults(func=cmd_campaign)

    v = sub.add_parser("sim-vehicle", help="the simulated world behind a real MAVLink endpoint",
                       description="Run the simulated vehicle (autopilot, gimbal, camera, rangefinder, USV) on UDP "
                                   "for a GCS to connect to.")
    v.add_argument("--scenario", default="yas")
    v.add_argument("--seed", type=int, default=1)
    v.add_argument("--udp", default="127.0.0.1:14550", help="HOST:PORT the vehicle sends to (default 127.0.0.1:14550)")
    v.add_argument("--speed", type=float, default=1.0, help="simulated seconds per wall second")
    v.add_argument("--duration", type=float, help="stop after this many wall seconds (default: until Ctrl-C)")
    v.add_argument("--video", metavar="tcp:HOST:PORT",
                   help="also render the camera and serve the frames there (JPEG over TCP); the camera advertises "
                        "the stream as VIDEO_STREAM_INFORMATION")
    v.add_argument("--video-rate", type=float, default=5.0, metavar="HZ",
                   help="with --video: frames per simulated second (default 5)")
    v.add_argument("--video-width", type=int, default=1280, metavar="PX",
                   help="with --video: frame width in pixels, the height from the pod's aspect ratio (default 1280)")
    v.add_argument("--onboard-detections", choices=["on", "off"],
                   help="send the simulated detector's output over MAVLink (default: on without --video, off with it)")
    v.add_argument("--write-templates", metavar="DIR",
                   help="write the renderer's vessel templates (target.png, usv.png, other.png, other_b.png) for "
                        "this --seed into DIR before starting; the operator uploads target.png")
    v.set_defaults(func=cmd_sim_vehicle)

    lk = bench_sub.add_parser("link", help="whole missions over MAVLink: onboard detections and on rendered video",
                              description="Fly a mission over MAVLink/UDP on loopback against the simulated "
                                          "vehicle twice: on the camera's onboard detections, and on rendered "
                                          "1280 px video with the GCS's template detector. Prints the outcome, "
                                          "time to handoff, target error, wall time and the detector's rate.")
    lk.add_argument("--scenario", default="corridor", help="scenario name or file (default corridor)")
    lk.add_argument("--seed", type=int, default=3)
    lk.add_argument("--speed", type=float, default=10.0, help="vehicle speed with onboard detections (default 10)")
    lk.add_argument("--video-speed", type=float, default=2.0, help="vehicle speed on video (default 2)")
    lk.add_argument("--no-video", action="store_true", help="only the onboard-detection mission")
    lk.add_argument("--json", action="store_true")
    lk.set_defaults(func=cmd_bench_link)

    b = bench_sub.add_parser("mission", help="speed of whole simulated missions (x real time)",
                             description="Run missions in fresh processes and report mission time / wall time.")
    b.add_argument("scenarios", nargs="*", default=["yas"])
    b.add_argument("--repeat", type=int, default=3)
    b.add_argument("--seed", type=int, default=1)
    b.add_argument("--json", action="store_true")
    b.set_defaults(func=cmd_bench_mission)



def cmd_bench_link(args: argparse.Namespace) -> int:
    """Whole missions over MAVLink/UDP on loopback: onboard detections, then the GCS's template
    detector on rendered video."""
    import numpy as np

    from auslun_core.cli.common import machine_description
    from auslun_core.drivers.vehicle_sim.loopback import run_mavlink_mission

    for name, v in (("--speed", args.speed), ("--video-speed", args.video_speed)):
        if not (math.isfinite(v) and v > 0):
            emit(f"error: {name}: must be > 0, got {v}", err=True)
            return 2
    scenario = load_scenario(args.scenario, rng=np.random.default_rng([args.seed, 1]))
    runs = [("onboard", False, args.speed)] + ([] if args.no_video else [("video", True, args.video_speed)])
    rows = []
    for label, video, speed in runs:
        if not args.json:
            emit(f"flying {scenario.name} (seed {args.seed}) over MAVLink at x{speed:g}, {label} detections ...",
                  err=True, flush=True)
        res = run_mavlink_mission(scenario, args.seed, speed=speed, video=video)
        rows.append({"detections": label, "speed": speed, "outcome": res.outcome,
                     "time_to_handoff_s": res.time_to_handoff_s, "target_error_m": res.target_error_m,
                     "laser_updates": res.estimator["target"]["bearing_range"], **res.link})
    if args.json:
        emit(json.dumps({"scenario": scenario.name, "seed": args.seed, "machine": machine_description(),
                          "rows": rows}, indent=2, default=float))
        return 0
    emit(f"{'detections':<11} {'speed':>6} {'outcome':<8} {'handoff_s':>9} {'target_err_m':>12} {'wall_s':>7} "
          f"{'frames':>7} {'det_fps':>8} {'dropped':>8}")
    for r in rows:
        hand = "-" if r["time_to_handoff_s"] is None else f"{r['time_to_handoff_s']:.1f}"
        err = "-" if r["target_error_m"] is None else f"{r['target_error_m']:.2f}"
        fps = f"{r['detector_fps']:.1f}" if "detector_fps" in r else "-"
        drop = str(r["dropped_frames"]) if "dropped_frames" in r else "-"
        emit(f"{r['detections']:<11} {r['speed']:>6g} {r['outcome']:<8} {hand:>9} {err:>12} {r['wall_s']:>7.1f} "
              f"{r['frames']:>7} {fps:>8} {drop:>8}")
    vid = next((r for r in rows if r["detections"] == "video"), None)
    if vid is not None:
        emit(f"video: 1280 px JPEG over TCP at 5 frames per simulated s; render {vid['render_ms_mean']:.0f} ms, "
              f"detector full frame {vid['full_ms_mean']:.0f} ms ({vid['full_searches']}), ROI "
              f"{vid['roi_ms_mean']:.0f} ms ({vid['roi_searches']})")
    emit(f"{scenario.name}, seed {args.seed}; vehicle and GCS on loopback; machine: {machine_description()}")
    return 0


def cmd_sim_vehicle(args: argparse.Namespace) -> int:
    """The simulated world behind a real MAVLink endpoint, until Ctrl-C or --duration."""
    import numpy as np

    from auslun_core.drivers.vehicle_sim.mavlink_vehicle import SimulatedVehicle
    from auslun_core.sim.world import World, WorldParams

    host, _, port = args.udp.rpartition(":")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        emit(f"error: --udp: expected HOST:PORT, got {args.udp!r}", err=True)
        return 2
    if not (math.isfinite(args.speed) and args.speed > 0):
        emit(f"error: --speed: must be > 0, got {args.speed}", err=True)
        return 2
    if not (math.isfinite(args.video_rate) and args.video_rate > 0):
        emit(f"error: --video-rate: must be > 0, got {args.video_rate}", err=True)
        return 2
    if not 128 <= args.video_width <= 4096:
        emit(f"error: --video-width: must be 128-4096 px, got {args.video_width}", err=True)
        return 2
    if args.video is not None:
        from auslun_core.drivers.video.transport import parse_address

        try:
            parse_address(args.video, allow_any_port=True)
        except ValueError as exc:
            emit(f"error: --video: {exc}", err=True)
            return 2
    scenario = load_scenario(args.scenario, rng=np.random.default_rng([args.seed, 1]))
    renderer = None
    if args.video is not None or args.write_templates is not None:
        from auslun_core.drivers.vehicle_sim.render import FrameRenderer, RenderParams

        aspect = scenario.mission.pod.aspect_ratio
        w_px = args.video_width
        renderer = FrameRenderer(RenderParams(width_px=w_px, height_px=max(64, round(w_px / aspect))),
                                 rng=np.random.default_rng([args.seed, 2]))
    if args.write_templates is not None:
        assert renderer is not None
        err = _write_templates(renderer, args.write_templates)
        if err:
            emit(f"error: --write-templates: {err}", err=True)
            return 2
        emit(f"templates written to {args.write_templates}: {', '.join(sorted(renderer.sprites))} (.png)",
              flush=True)
    onboard = args.video is None if args.onboard_detections is None else args.onboard_detections == "on"
    world = World(scenario, WorldParams(), np.random.default_rng(args.seed))
    server = publisher = None
    video_info = None
    if args.video is not None:
        from auslun_core.drivers.vehicle_sim.video_source import VideoPublisher
        from auslun_core.drivers.video.detector import VideoStreamInfo
        from auslun_core.drivers.video.transport import FrameStreamServer

        assert renderer is not None
        try:
            server = FrameStreamServer(args.video).start()
        except OSError as exc:
            emit(f"error: --video: cannot listen on {args.video}: {exc}", err=True)
            return 2
        publisher = VideoPublisher(server.publish, renderer, np.random.default_rng([args.seed, 3]),
                                   frame_rate_hz=args.video_rate)
        video_info = VideoStreamInfo(server.address, args.video_rate, renderer.params.width_px,
                                     renderer.params.height_px)
    vehicle = SimulatedVehicle(world, f"udpout:{host}:{port}", speed=args.speed, onboard_detections=onboard,
                               on_frame=publisher, video=video_info)
    emit(f"simulated MAVLink vehicle ({scenario.name}, seed {args.seed}, x{args.speed:g}) sending to "
          f"udp {host}:{port}; connect the GCS with udpin:{host}:{port}", flush=True)
    if server is not None and video_info is not None:
        emit(f"camera video at {server.address} ({args.video_rate:g} frames per simulated s, "
              f"{video_info.width_px}x{video_info.height_px} JPEG); onboard detections "
              f"{'on' if onboard else 'off'}", flush=True)
    vehicle.start()
    t0 = time.monotonic()
    try:
        while args.duration is None or time.monotonic() - t0 < args.duration:
            time.sleep(0.2)
    except KeyboardInterrupt:
        pass
    finally:
        vehicle.close()
        if publisher is not None:
            publisher.close()
        if server is not None:
            server.close()
    return 0


def _write_templates(renderer: Any, directory: str) -> str | None:
    """Write one PNG per sprite into ``directory`` (created if missing); an error message or None."""
    import cv2

    path = Path(directory)
    if path.exists() and not path.is_dir():
        return f"{directory} exists and is not a directory"
    try:
        path.mkdir(parents=True, exist_ok=True)
        for name in sorted(renderer.sprites):
            out = path / f"{name}.png"
            if not cv2.imwrite(str(out), renderer.template(name)):
                return f"cannot write {out}"
    except OSError as exc:
        return f"cannot write into {directory}: {exc.strerror or exc}"
    return None

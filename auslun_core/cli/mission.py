"""``auslun simulate``, ``auslun campaign`` and ``auslun sim-vehicle``: the closed mission loop
in the simulated world, many seeded missions, and the simulated vehicle behind a real MAVLink
endpoint.  Part of the command-line edge (prints, degrees, exit code 2 with a message naming
the flag)."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

from auslun_core.cli.common import CliError, emit
from auslun_core.sim.scenario import MAX_TARGET_DRIFT_M_S, load_scenario

TARGET_DRIFT_HELP = ("the target drifts at a speed drawn uniformly in [0, MAX] m/s with a random heading, per seed "
                     f"(0 to {MAX_TARGET_DRIFT_M_S:g} m/s; its start position and the traffic stay those of the "
                     "stationary target; default: as the scenario says)")


def _modes_table(res: dict[str, Any]) -> list[str]:
    out = [f"{'t_s':>8}  {'mode':<13} reason"]
    for m in res["modes"]:
        out.append(f"{m['t']:>8.1f}  {m['mode']:<13} {m['reason']}")
    return out


def _target_drift(value: float | None) -> float | None:
    """``--target-drift`` checked (CliError naming the flag): m/s, 0 to MAX_TARGET_DRIFT_M_S."""
    if value is None:
        return None
    if not math.isfinite(value) or value < 0:
        raise CliError(f"--target-drift: must be a finite number >= 0 (m/s), got {value}")
    if value > MAX_TARGET_DRIFT_M_S:
        raise CliError(f"--target-drift: at most {MAX_TARGET_DRIFT_M_S:g} m/s (a drifting target), got {value:g}")
    return value


def _velocity_line(scenario: Any) -> str:
    """The target's motion at t = 0, in m/s and degrees (counter-clockwise from east)."""
    vx, vy = scenario.target_velocity_m_s
    if vx == 0.0 and vy == 0.0:
        return "target stationary"
    turn = scenario.target_turn_rate_rad_s
    turning = f", turning {math.degrees(turn):+.2f} deg/s" if turn else ""
    return (f"target moving {math.hypot(vx, vy):.2f} m/s at {math.degrees(math.atan2(vy, vx)) % 360:.0f} deg from "
            f"east (vx {vx:.2f}, vy {vy:.2f} m/s){turning}")


def cmd_simulate(args: argparse.Namespace) -> int:
    import numpy as np

    from auslun_core.sim.runner import run_mission

    drift = _target_drift(args.target_drift)
    scenario = load_scenario(args.scenario, rng=np.random.default_rng([args.seed, 1]), target_drift_m_s=drift)
    if args.link == "mavlink":
        from auslun_core.drivers.vehicle_sim.loopback import loopback_video_uri, run_mavlink_mission

        if args.plot or args.trigger_recovery_at is not None:
            emit("error: --plot and --trigger-recovery-at are not available with --link mavlink yet", err=True)
            return 2
        if args.video is not None and args.video != "auto":
            try:
                loopback_video_uri(args.video)
            except ValueError as exc:
                raise CliError(f"--video: {exc}") from exc
        try:
            res = run_mavlink_mission(scenario, args.seed, speed=args.speed, autopilot=args.autopilot,
                                      video=args.video, video_codec=args.video_codec)
        except OSError as exc:  # e.g. RTSP without gst-rtsp-server, a port in use
            raise CliError(f"--video: {exc}") from exc
    elif args.video is not None:
        raise CliError("--video: only with --link mavlink (the in-process simulator has no video)")
    else:
        res = run_mission(scenario, args.seed, trigger_recovery_at_s=args.trigger_recovery_at,
                          recovery_test_duration_s=args.recovery_duration, keep_history=bool(args.plot))
    doc = res.to_dict(with_events=False)
    doc["target_drift_m_s"] = drift
    doc["target_velocity_m_s"] = [float(v) for v in scenario.target_velocity_m_s]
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
    emit(_velocity_line(scenario))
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
              f"gated out: {rej}; re-initialisations {c.get('reinitialisations', 0)}")
    for e in res.events:
        if e["kind"] == "track" and e.get("reinitialised"):
            emit(f"  {e['t']:8.1f} s  {e['reason']}")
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

    from auslun_core.cli.campaign_exec import run_campaign

    drift = _target_drift(args.target_drift)
    load_scenario(args.scenario, target_drift_m_s=drift)  # validate before starting workers
    after = None if args.no_recovery_test else args.recovery_test_after
    with tqdm(total=args.runs, desc=f"campaign {args.scenario}", unit="run", file=sys.stderr,
              disable=args.no_progress) as bar:
        summary, results = run_campaign(args.scenario, args.runs, base_seed=args.seed, workers=args.workers,
                                        recovery_test_after_guide_s=after, target_drift_m_s=drift,
                                        progress=lambda: bar.update(1), engine=args.engine,
                                        scheduler=args.scheduler)
    if args.results:
        with open(args.results, "w") as fh:
            for r in results:
                fh.write(json.dumps(r, default=float) + "\n")
    if args.json:
        emit(json.dumps(summary, indent=2, default=float))
        return 0
    lo, hi = summary["completion_ci95"]
    emit(f"{args.scenario}: {summary['runs']} runs (seeds {args.seed}..{args.seed + args.runs - 1})")
    if drift is not None:
        speeds = [math.hypot(*r["target_velocity_m_s"]) for r in results]
        emit(f"  target drift            speed uniform in [0, {drift:g}] m/s, random heading (drawn "
             f"{min(speeds):.2f}-{max(speeds):.2f} m/s)")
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
    rv = summary["revisits"]
    if rv["per_mission_mean"]:
        emit(f"  target revisits         {rv['per_mission_mean']:.1f} per mission (max {rv['per_mission_max']}), "
             f"USV out of view {rv['usv_out_of_view_s_mean']:.1f} s per mission (p95 "
             f"{rv['usv_out_of_view_s_p95']:.1f} s), {100 * rv['updated_share']:.0f} % updated the target")
    if summary["failures"]:
        emit("  failed runs: " + ", ".join(f"{k}: {v}" for k, v in summary["failures"].items()))
    return 0


def _udp_target(udp: str) -> tuple[str, str]:
    host, _, port = udp.rpartition(":")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise CliError(f"--udp: expected HOST:PORT, got {udp!r}")
    return host, port


def _check_sim_vehicle(args: argparse.Namespace) -> tuple[str, str]:
    """The flags of ``sim-vehicle`` checked (CliError naming the flag); the UDP host and port."""
    host, port = _udp_target(args.udp)
    if not (math.isfinite(args.speed) and args.speed > 0):
        raise CliError(f"--speed: must be > 0, got {args.speed}")
    if not (math.isfinite(args.video_rate) and args.video_rate > 0):
        raise CliError(f"--video-rate: must be > 0, got {args.video_rate}")
    if not 128 <= args.video_width <= 4096:
        raise CliError(f"--video-width: must be 128-4096 px, got {args.video_width}")
    if args.video is not None:
        from auslun_core.drivers.video import parse_stream_uri

        try:
            uri = parse_stream_uri(args.video, allow_any_port=True)
        except ValueError as exc:
            raise CliError(f"--video: {exc}") from exc
        if uri.scheme == "sdp":
            raise CliError(f"--video: the camera sends to udp://, rtp:// or rtsp://, not to a file ({args.video})")
        if uri.scheme != "rtp" and args.sdp is not None:
            raise CliError("--sdp: only with --video rtp://HOST:PORT")
    if not 10_000 <= args.video_bitrate <= 200_000_000:
        raise CliError(f"--video-bitrate: must be 10000-200000000 bit/s, got {args.video_bitrate}")
    return host, port


def _signing(path: str | None) -> Any:
    """The vehicle's MAVLink signing with ``--mavlink-key FILE`` (None without; CliError naming the flag)."""
    if path is None:
        return None
    from auslun_core.drivers.mavlink.signing import MavlinkSigning, load_key

    try:
        return MavlinkSigning(load_key(path))
    except ValueError as exc:
        raise CliError(f"--mavlink-key: {exc}") from exc


def _with_lens(scenario: Any, name: str) -> Any:
    """The scenario with its pod's camera the shipped lens ``name`` (its HFOV range and record)."""
    import dataclasses

    from auslun_core.camera import ZoomModel
    from auslun_core.lens import load_lenses

    lenses = load_lenses()
    if name not in lenses:
        raise CliError(f"--lens: unknown lens {name!r} (shipped: {', '.join(sorted(lenses))})")
    lens = lenses[name]
    mission = scenario.mission
    pod = dataclasses.replace(mission.pod, zoom=ZoomModel(lens.hfov_narrow_rad, lens.hfov_wide_rad), lens=lens)
    return dataclasses.replace(scenario, mission=dataclasses.replace(mission, pod=pod))


def _wait(duration_s: float | None) -> None:
    """Until ``duration_s`` of wall time has passed (None: forever) or Ctrl-C."""
    t0 = time.monotonic()
    try:
        while duration_s is None or time.monotonic() - t0 < duration_s:
            time.sleep(0.2)
    except KeyboardInterrupt:
        pass


def cmd_sim_vehicle(args: argparse.Namespace) -> int:
    """The simulated world behind a real MAVLink endpoint, until Ctrl-C or --duration."""
    import numpy as np

    from auslun_core.drivers.vehicle_sim.stack import VehicleStack, camera_renderer

    host, port = _check_sim_vehicle(args)
    signing = _signing(args.mavlink_key)
    scenario = load_scenario(args.scenario, rng=np.random.default_rng([args.seed, 1]))
    if args.lens is not None:
        scenario = _with_lens(scenario, args.lens)
    renderer = None
    if args.video is not None or args.write_templates is not None:
        renderer = camera_renderer(scenario, args.seed, args.video_width)
    if args.write_templates is not None:
        assert renderer is not None
        err = _write_templates(renderer, args.write_templates)
        if err:
            raise CliError(f"--write-templates: {err}")
        emit(f"templates written to {args.write_templates}: {', '.join(sorted(renderer.sprites))} (.png)",
             flush=True)
    onboard = args.video is None if args.onboard_detections is None else args.onboard_detections == "on"
    stack = VehicleStack(scenario, args.seed, renderer=renderer)
    info = None
    if args.video is not None:
        try:
            info = stack.serve_video(args.video, rate_hz=args.video_rate, codec=args.video_codec,
                                     bitrate_bps=args.video_bitrate, sdp_path=args.sdp)
        except (OSError, ValueError) as exc:
            raise CliError(f"--video: cannot serve {args.video}: {exc}") from exc
    with stack:
        stack.connect(f"udpout:{host}:{port}", speed=args.speed, onboard_detections=onboard,
                      autopilot=args.autopilot, signing=signing)
        emit(f"simulated MAVLink vehicle ({scenario.name}, seed {args.seed}, x{args.speed:g}, "
             f"{args.autopilot} autopilot) sending to "
             f"udp {host}:{port}; connect the GCS with udpin:{host}:{port}", flush=True)
        if signing is not None:
            emit(f"MAVLink signing on: {signing.key.describe()} from {args.mavlink_key}; unsigned, badly signed "
                 f"and replayed messages are dropped", flush=True)
        if info is not None:
            assert stack.sender is not None
            emit(f"camera video {args.video_codec.upper()} at {args.video_bitrate / 1e6:g} Mbit/s to "
                 f"{stack.sender.address} ({args.video_rate:g} frames per simulated s, "
                 f"{info.width_px}x{info.height_px}, SEI frame stamps); onboard detections "
                 f"{'on' if onboard else 'off'}", flush=True)
        stack.start()
        _wait(args.duration)
    if signing is not None:
        dropped = signing.counters.as_dict()["dropped"]
        words = {"unsigned": "unsigned", "bad_signature": "badly signed", "replayed": "replayed"}
        emit("MAVLink signing: " + ", ".join(f"{dropped[k]} {w}" for k, w in words.items()) + " dropped", flush=True)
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


def add_parsers(sub: Any) -> None:
    """Register ``auslun simulate``, ``campaign`` and ``sim-vehicle`` (their benchmarks are in
    :mod:`auslun_core.cli.bench.mission`)."""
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
    s.add_argument("--autopilot", choices=["auslun", "ardupilot"], default="auslun",
                   help="with --link mavlink: the simulated vehicle's behaviour (see sim-vehicle --help); with "
                        "ardupilot the pod zooms by RANGE through the mission pod's lens")
    s.add_argument("--video", metavar="URI|auto",
                   help="with --link mavlink: the camera renders and sends H.264 there and the GCS detects on it "
                        "with the template detector: udp://127.0.0.1:PORT (MPEG-TS), rtp://127.0.0.1:PORT, "
                        "rtsp://127.0.0.1:0/main.264 (gst-rtsp-server), udp / rtp / rtsp (any free loopback "
                        "port), or auto (MPEG-TS, the GCS taking the URI from VIDEO_STREAM_INFORMATION); "
                        "default: the camera's onboard detections, no video")
    s.add_argument("--video-codec", choices=["h264", "h265"], default="h264", help="with --video (default h264)")
    s.add_argument("--target-drift", type=float, metavar="MAX", help=TARGET_DRIFT_HELP)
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
    c.add_argument("--target-drift", type=float, metavar="MAX", help=TARGET_DRIFT_HELP)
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
    v.add_argument("--video", metavar="URI",
                   help="also render the camera and send it as H.264 with SEI frame stamps: udp://HOST:PORT "
                        "(MPEG-TS over UDP, sent to HOST:PORT), rtp://HOST:PORT (RTP; the SDP written to --sdp or "
                        "beside it in a temporary file, printed) or rtsp://HOST:PORT/PATH (served through "
                        "gst-rtsp-server where installed; port 0: any free one); the camera advertises the stream "
                        "as VIDEO_STREAM_INFORMATION")
    v.add_argument("--sdp", metavar="FILE", help="with --video rtp://...: write the stream's SDP here")
    v.add_argument("--video-codec", choices=["h264", "h265"], default="h264", help="with --video (default h264)")
    v.add_argument("--video-bitrate", type=int, default=2_000_000, metavar="BPS",
                   help="with --video: the encoder's target bit rate (default 2000000)")
    v.add_argument("--video-rate", type=float, default=5.0, metavar="HZ",
                   help="with --video: frames per simulated second (default 5)")
    v.add_argument("--video-width", type=int, default=1280, metavar="PX",
                   help="with --video: frame width in pixels, the height from the pod's aspect ratio (default 1280)")
    v.add_argument("--onboard-detections", choices=["on", "off"],
                   help="send the simulated detector's output over MAVLink (default: on without --video, off with it)")
    v.add_argument("--write-templates", metavar="DIR",
                   help="write the renderer's vessel templates (target.png, usv.png, other.png, other_b.png) for "
                        "this --seed into DIR before starting; the operator uploads target.png")
    v.add_argument("--lens", metavar="NAME",
                   help="the camera's zoom lens, a shipped record (siyi_a8_mini, siyi_zr10, siyi_zr30): its HFOV "
                        "range becomes the pod's, and with --autopilot ardupilot RANGE maps onto its multiplier; the "
                        "GCS takes the same with serve --lens NAME or the mission's pod.lens")
    v.add_argument("--mavlink-key", metavar="FILE",
                   help="sign every message with this MAVLink 2 key and refuse (and count) unsigned, badly signed "
                        "or replayed ones, commands included; FILE as for serve --mavlink-key (32 raw bytes, 64 hex "
                        "digits or a MAVProxy passphrase line)")
    v.add_argument("--autopilot", choices=["auslun", "ardupilot"], default="auslun",
                   help="the vehicle's behaviour: auslun (default: the zoom takes an HFOV) or ardupilot (ArduPilot "
                        "with a SIYI pod: HFOV zoom DENIED, RANGE onto the zoom multiplier, the zoom in "
                        "CAMERA_SETTINGS.zoomLevel, a fixed CAMERA_FOV_STATUS hfov)")
    v.set_defaults(func=cmd_sim_vehicle)

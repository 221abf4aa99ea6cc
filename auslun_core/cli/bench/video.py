"""``auslun bench video``: H.264 decode rate on one core, capture-to-detection latency by stage on
loopback, and the frame-time pairing error of each timing means.

Frames are the simulated camera's (1280x720 by default): a seeded yas world whose pod sweeps
across the target, rendered once and cycled, encoded at ``--bitrate`` as the camera encodes them
(:class:`~auslun_core.drivers.video.codec.VideoEncoder`, one thread).

1. **Decode rate.** The encoded stream decoded again and again on one thread
   (:class:`~auslun_core.drivers.video.codec.VideoDecoder`, ``thread_count=1``, with the
   conversion to BGR the detector needs): frames per second.
2. **Latency by stage.** A :class:`~auslun_core.drivers.video.sender.StreamSender` sends the
   frames at ``--rate`` over ``--transport`` (MPEG-TS/UDP by default, RTP or RTSP) on 127.0.0.1,
   each stamped with its capture time on this process's monotonic clock; a
   :class:`~auslun_core.drivers.video.source.StreamSource` decodes them; the template detector
   (the renderer's templates, ROI tracking as in a mission) runs on each newest frame. Stages per
   frame: *encode* (the sender's own timing), *decode* (the decode rate's per-frame time),
   *transport* (capture to decoded frame, minus those two: muxing, UDP, demuxing, queueing),
   *detect* (the detector's time on the frame). Capture-to-detection is the sum, measured end to
   end.
3. **Pairing error.** With SEI timing a frame's capture time is read from the stream: its error is
   the stamp's rounding (1 us).  Without it (a camera that writes no stamp) the time is arrival
   minus the latency estimate; its error against the true capture time is printed too, to show
   what the stamp saves.  At the pod's top slew rate (the mission pod's ``max_rate_rad_s``) an
   error of e seconds is an attitude error of e times that rate.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import time
from typing import Any

from auslun_core.cli.common import CliError, emit, machine_description

TRANSPORT_NAMES = {"udp": "MPEG-TS/UDP", "rtp": "RTP/UDP + SDP", "rtsp": "RTSP (RTP over TCP)"}


def _pct(xs: list[float], q: float) -> float:
    if not xs:
        return math.nan
    s = sorted(xs)
    return s[min(len(s) - 1, max(0, math.ceil(q / 100 * len(s)) - 1))]


def _frames(n: int, width_px: int, seed: int) -> tuple[list[Any], Any]:
    """``n`` rendered camera frames of a seeded yas world, the pod sweeping across the target."""
    import numpy as np

    from auslun_core.drivers.vehicle_sim.stack import camera_renderer
    from auslun_core.drivers.vehicle_sim.video_source import world_scene
    from auslun_core.observation import PodCommand
    from auslun_core.sim.scenario import load_scenario
    from auslun_core.sim.world import World, WorldParams

    scenario = load_scenario("yas", rng=np.random.default_rng([seed, 1]))
    world = World(scenario, WorldParams(random_faults=()), np.random.default_rng(seed))
    d = world.target_position_m - world.uav_position_m
    dist = math.hypot(d[0], d[1])
    pitch = math.atan2(-d[2], dist)
    yaw0 = math.atan2(d[1], d[0]) - world.params.uav_heading_rad
    hfov = 2.0 * math.atan(world.params.target_length_m / (2.0 * dist * 0.15))
    renderer = camera_renderer(scenario, seed, width_px)
    rng = np.random.default_rng([seed, 3])
    frames = []
    for k in range(n):
        yaw = yaw0 + 0.25 * hfov * math.sin(2 * math.pi * k / n)
        world.command_pod(PodCommand(pitch, yaw, hfov, 1.0))
        for _ in range(5):
            world.advance(0.1)
        scene = world_scene(world)
        frames.append(renderer.render(scene.pose, scene.vessels, rng))
    return frames, renderer


def _decode_rate(frames: list[Any], bitrate: int, rate_hz: float, repeat: int) -> dict[str, float]:
    from auslun_core.drivers.video.codec import FrameStamp, VideoDecoder, VideoEncoder

    h, w = frames[0].shape[:2]
    enc = VideoEncoder(w, h, rate_hz=rate_hz, bitrate_bps=bitrate, keyint=max(2, round(rate_hz)))
    t0 = time.perf_counter()
    units = [au for k, f in enumerate(frames) for _p, _key, au in enc.encode(f, FrameStamp(k, k / rate_hz))]
    encode_ms = 1e3 * (time.perf_counter() - t0) / len(frames)
    best = math.inf
    for _ in range(repeat):
        dec = VideoDecoder("h264", threads=1)
        t0 = time.perf_counter()
        n = sum(len(dec.decode(au)) for au in units)
        best = min(best, (time.perf_counter() - t0) / max(1, n))
    return {"decode_fps": 1.0 / best, "decode_ms": 1e3 * best, "encode_ms": encode_ms,
            "kbytes_per_frame": sum(len(u) for u in units) / len(units) / 1e3}


def _pipeline(frames: list[Any], renderer: Any, bitrate: int, rate_hz: float, duration_s: float,
              decode_ms: float, transport: str = "udp") -> dict[str, Any]:
    import threading

    from auslun_core.drivers.vehicle_sim.loopback import loopback_video_uri
    from auslun_core.drivers.video import StreamSender, StreamSource, VisionDetector
    from auslun_core.drivers.video.codec import FrameStamp
    from auslun_core.observation import Identity

    uri = loopback_video_uri(transport)
    h, w = frames[0].shape[:2]
    templates = {k: v for k, v in renderer.templates().items() if k is not Identity.OTHER}
    vd = VisionDetector(None, templates)
    captured: dict[int, float] = {}
    stop = threading.Event()
    total_ms: list[float] = []
    to_decoded_ms: list[float] = []
    detect_ms: list[float] = []
    arrival_err_ms: list[float] = []
    sei_err_us: list[float] = []
    with StreamSender(uri, w, h, rate_hz=rate_hz, bitrate_bps=bitrate).start() as sender, \
            StreamSource(sender.address, backoff_min_s=0.05).start() as source:

        def feed() -> None:
            k = 0
            while not stop.is_set():
                t = time.monotonic()
                captured[k] = t
                sender.publish(t, frames[k % len(frames)], FrameStamp(k, t))
                k += 1
                stop.wait(max(0.0, t + 1.0 / rate_hz - time.monotonic()))

        feeder = threading.Thread(target=feed, daemon=True)
        feeder.start()
        seen = 0
        t_end = time.monotonic() + duration_s
        latency_est: float | None = None
        while time.monotonic() < t_end:
            got = source.wait_newer(seen, 1.0)
            if got is None:
                continue
            t_got = time.monotonic()
            seen, t_s, frame, _ = got
            k = min(captured, key=lambda j: abs(captured[j] - t_s))
            sei_err_us.append(1e6 * abs(t_s - captured[k]))
            if latency_est is not None:  # what arrival timing would have given this frame
                arrival_err_ms.append(1e3 * abs((t_got - latency_est) - captured[k]))
            latency_est = source.latency_s
            t0 = time.perf_counter()
            vd.process(t_s, frame)
            detect_ms.append(1e3 * (time.perf_counter() - t0))
            to_decoded_ms.append(1e3 * (t_got - t_s))
            total_ms.append(1e3 * (time.monotonic() - t_s))
        stop.set()
        feeder.join(timeout=5.0)
        status = source.status()
        encode_ms = sender.encode_ms_mean
    transport_ms = [max(0.0, x - encode_ms - decode_ms) for x in to_decoded_ms]
    stats = vd.stats()
    return {"frames": len(total_ms), "source": status,
            "stages_ms": {"encode_mean": encode_ms, "decode_p50": decode_ms,
                          "transport_p50": _pct(transport_ms, 50), "transport_p99": _pct(transport_ms, 99),
                          "detect_p50": _pct(detect_ms, 50), "detect_p99": _pct(detect_ms, 99)},
            "capture_to_decoded_ms": {"p50": _pct(to_decoded_ms, 50), "p99": _pct(to_decoded_ms, 99)},
            "capture_to_detection_ms": {"p50": _pct(total_ms, 50), "p99": _pct(total_ms, 99),
                                        "max": max(total_ms) if total_ms else math.nan},
            "pairing": {"sei_max_us": max(sei_err_us) if sei_err_us else math.nan,
                        "arrival_p50_ms": _pct(arrival_err_ms, 50), "arrival_p99_ms": _pct(arrival_err_ms, 99)},
            "detector": {"full_searches": stats.full_searches, "roi_searches": stats.roi_searches}}


def cmd_bench_video(args: argparse.Namespace) -> int:
    import cv2

    from auslun_core.mission import PodParams

    if not 16 <= args.frames <= 2000:
        raise CliError(f"--frames: must be 16-2000, got {args.frames}")
    if not 10_000 <= args.bitrate <= 200_000_000:
        raise CliError(f"--bitrate: must be 10000-200000000 bit/s, got {args.bitrate}")
    if not (math.isfinite(args.rate) and 1 <= args.rate <= 60):
        raise CliError(f"--rate: must be 1-60 frames/s, got {args.rate}")
    if not (math.isfinite(args.duration) and 2 <= args.duration <= 600):
        raise CliError(f"--duration: must be 2-600 s, got {args.duration}")
    if not 320 <= args.width <= 3840 or args.width % 2:
        raise CliError(f"--width: must be an even number of px, 320-3840, got {args.width}")
    cv2.setNumThreads(1)  # one core for the detector, as the goal says
    if not args.json:
        emit(f"rendering {args.frames} frames {args.width} px wide ...", err=True, flush=True)
    frames, renderer = _frames(args.frames, args.width, args.seed)
    rate = _decode_rate(frames, args.bitrate, args.rate, repeat=3)
    if not args.json:
        emit(f"streaming for {args.duration:g} s over {TRANSPORT_NAMES[args.transport]} on loopback ...", err=True,
             flush=True)
    if args.transport == "rtsp":
        from auslun_core.drivers.video import rtsp_available

        ok, why = rtsp_available()
        if not ok:
            raise CliError(f"--transport: rtsp is not available here: {why}")
    pipe = _pipeline(frames, renderer, args.bitrate, args.rate, args.duration, rate["decode_ms"], args.transport)
    slew = PodParams().max_rate_rad_s
    doc = {"machine": machine_description(), "python": platform.python_version(), "transport": args.transport,
           "size": [frames[0].shape[1], frames[0].shape[0]], "bitrate_bps": args.bitrate, "rate_hz": args.rate,
           "decode": rate, **pipe,
           "attitude_error_deg_at_top_slew": {
               "sei": math.degrees(slew) * pipe["pairing"]["sei_max_us"] / 1e6,
               "arrival_p99": math.degrees(slew) * pipe["pairing"]["arrival_p99_ms"] / 1e3}}
    if args.json:
        emit(json.dumps(doc, indent=2, default=float))
        return 0
    st, lat, pair = pipe["stages_ms"], pipe["capture_to_detection_ms"], pipe["pairing"]
    emit(f"H.264 {doc['size'][0]}x{doc['size'][1]} at {args.bitrate / 1e6:g} Mbit/s, "
         f"{rate['kbytes_per_frame']:.1f} kB/frame")
    emit(f"  decode (1 thread, to BGR)   {rate['decode_fps']:7.1f} frames/s   ({rate['decode_ms']:.2f} ms/frame)")
    emit(f"  encode (1 thread)           {rate['encode_ms']:7.2f} ms/frame")
    emit(f"latency on loopback, {TRANSPORT_NAMES[args.transport]}, {pipe['frames']} frames at {args.rate:g} Hz (ms)")
    emit(f"  encode {st['encode_mean']:.1f} | transport p50 {st['transport_p50']:.1f} p99 {st['transport_p99']:.1f} "
         f"| decode {st['decode_p50']:.1f} | detect p50 {st['detect_p50']:.1f} p99 {st['detect_p99']:.1f}")
    emit(f"  capture to detection        p50 {lat['p50']:.1f}  p99 {lat['p99']:.1f}  max {lat['max']:.1f}")
    emit(f"  frames lost {pipe['source']['frames_lost']}, dropped {pipe['source']['frames_dropped']}, "
         f"decode errors {pipe['source']['decode_errors']}")
    emit(f"pairing error: SEI stamp max {pair['sei_max_us']:.1f} us; arrival - latency p50 "
         f"{pair['arrival_p50_ms']:.2f} ms, p99 {pair['arrival_p99_ms']:.2f} ms "
         f"(at the top slew rate: {doc['attitude_error_deg_at_top_slew']['arrival_p99']:.3f} deg)")
    emit(f"machine: {doc['machine']}")
    return 0


def add_parsers(bench_sub: Any) -> None:
    """Register ``auslun bench video``."""
    b = bench_sub.add_parser("video", help="H.264 decode rate, capture-to-detection latency by stage, pairing error",
                             description=(__doc__ or "").split("\n\n")[0])
    b.add_argument("--frames", type=int, default=60, help="rendered frames, cycled (default 60)")
    b.add_argument("--width", type=int, default=1280, help="frame width in px (default 1280, height 16:9)")
    b.add_argument("--bitrate", type=int, default=2_000_000, help="encoder bit rate (default 2000000)")
    b.add_argument("--rate", type=float, default=10.0, help="frames per second sent (default 10)")
    b.add_argument("--duration", type=float, default=10.0, help="seconds of streaming (default 10)")
    b.add_argument("--transport", choices=sorted(TRANSPORT_NAMES), default="udp",
                   help="udp (MPEG-TS, default), rtp (RTP + SDP) or rtsp (through gst-rtsp-server)")
    b.add_argument("--seed", type=int, default=4242)
    b.add_argument("--json", action="store_true")
    b.set_defaults(func=cmd_bench_video)

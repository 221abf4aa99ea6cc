"""``auslun bench vision``: the template detector on rendered frames, scored against the projected truth.

The frames are scored as the GCS receives them: by default each width's scenes are encoded as one
H.264 stream at 2 Mbit/s and 10 frames/s and decoded again (``--codec h264 --bitrate 2000000``;
``h265`` likewise; ``--codec none`` scores the rendered pixels).  H.264 is the default because the
video link carries it and the detector's aims are stated on such frames; the rendered frames are
the easier case (no blocking, no blur of the small vessels' details).

For each apparent target width a seeded set of scenes is drawn (:func:`random_scene`): a pod
pose looking at the sea near the horizon, the target at a random image position below the
horizon, one to three distractor vessels (other vessels, sometimes the USV) at similar widths,
sea texture, whitecaps and sun glint.  Each scene is also drawn without the target for the
false-alarm count.  Figures (aims in brackets):

* detection rate: frames where a TARGET detection with confidence >= tau_c lies within half a
  box width of the truth (>= 99 % at every width 0.05-0.5, on H.264 frames at 2 Mbit/s);
* box-centre error of those detections, fraction of the image width (<= 2 %);
* false alarms: frames without the target with a TARGET detection >= tau_c (none);
* identity confusions: confident detections of one vessel labelled as another identity, over
  all confident detections matched to a vessel (none);
* frames/s of a full-frame search and of a region-of-interest search around the truth, with
  OpenCV restricted to one thread (>= 10 and >= 30 on one core of the slower AMD EPYC machines,
  which run this code about 2.5 times slower than the Intel Xeon the figures were first taken
  on: about >= 25 and >= 75 there).  The CPU is printed with the figures.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import time
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from auslun_core import params
from auslun_core.camera import vfov_from_hfov
from auslun_core.cli.common import emit
from auslun_core.drivers.vehicle_sim.render import FrameRenderer, PodPose, ProjectedVessel, RenderParams, RenderVessel
from auslun_core.drivers.video import DetectorParams, Roi, TemplateDetector
from auslun_core.drivers.video.codec import CODECS, compress_roundtrip
from auslun_core.drivers.video.image import Image
from auslun_core.observation import Detection, Identity

#: The supervisor's confidence threshold tau_c.
TAU_C = params.CONFIDENCE_MIN
DEFAULT_WIDTHS = (0.05, 0.1, 0.2, 0.3, 0.5)
DISTRACTOR_SPRITES = ("other", "other_b")
#: The command line's default codec and bit rate (module docstring), the stream's frame rate and
#: key-frame interval.
DEFAULT_CODEC = "h264"
DEFAULT_BITRATE_BPS = 2_000_000
STREAM_RATE_HZ = 10.0
KEYINT = 10


@dataclass(frozen=True)
class BenchScene:
    """A pose and its vessels; ``target_index`` is None when the target is not in the scene."""

    pose: PodPose
    vessels: tuple[RenderVessel, ...]
    target_index: int | None


def _overlaps(a: tuple[float, float, float, float], b: tuple[float, float, float, float], pad: float) -> bool:
    (au, av, aw, ah), (bu, bv, bw, bh) = a, b
    return abs(au - bu) < aw + bw + pad and abs(av - bv) < ah + bh + pad


def random_scene(renderer: FrameRenderer, rng: np.random.Generator, target_width: float, *,
                 with_target: bool = True, distractors: tuple[int, int] = (1, 3),
                 usv_prob: float = 0.5) -> BenchScene:
    """A seeded scene with the target at apparent width ``target_width`` (fraction of the image
    width) somewhere below the horizon, and distractors at 0.5-1.5 times that width."""
    p = renderer.params
    aspect = p.aspect_ratio
    hfov = math.radians(rng.uniform(3.0, 20.0))
    th = math.tan(0.5 * hfov)
    tv = math.tan(0.5 * vfov_from_hfov(hfov, aspect))
    pitch = rng.uniform(0.2, 0.8) * 2.0 * math.atan(tv)  # fraction of the VFOV: horizon in the upper part or above
    pose = PodPose(pitch, float(rng.uniform(-math.pi, math.pi)), hfov, (0.0, 0.0, float(rng.uniform(60.0, 150.0))))
    v_horizon = -math.tan(pitch) / tv
    R = pose.R_L_C()
    p_uav = np.asarray(pose.uav_position_m)
    sprites = [renderer.sprites[n] for n in ("target", *DISTRACTOR_SPRITES, "usv")]
    aspect_of = {s.name: s.aspect for s in sprites}
    placed: list[tuple[float, float, float, float]] = []
    vessels: list[RenderVessel] = []

    def place(name: str, w: float) -> bool:
        hu = 0.5 * w * 2.0  # half width in u units (u spans 2 over the image)
        hv = hu * aspect / aspect_of[name]
        v_lo = max(v_horizon + 0.02, -1.0 + hv + 0.02)
        v_hi = 1.0 - hv - 0.02
        u_lim = 1.0 - hu - 0.02
        if v_hi <= v_lo or u_lim <= 0.0:
            return False
        for _ in range(30):
            u, v = float(rng.uniform(-u_lim, u_lim)), float(rng.uniform(v_lo, v_hi))
            if any(_overlaps((u, v, hu, hv), b, 0.02) for b in placed):
                continue
            d_L = R @ np.array([1.0, -u * th, -v * tv])
            if d_L[2] >= -1e-9:
                continue
            t = float(p_uav[2] / -d_L[2])  # the camera depth x of the point, since d_C[0] = 1
            pos = p_uav + t * d_L
            vessels.append(RenderVessel((float(pos[0]), float(pos[1]), 0.0), 2.0 * t * th * w, name))
            placed.append((u, v, hu, hv))
            return True
        return False

    target_index: int | None = None
    if with_target and place("target", target_width):
        target_index = 0
    n = int(rng.integers(distractors[0], distractors[1] + 1))
    for _ in range(n):
        name = DISTRACTOR_SPRITES[int(rng.integers(0, len(DISTRACTOR_SPRITES)))]
        place(name, float(np.clip(target_width * rng.uniform(0.5, 1.5), 0.03, 0.6)))
    if rng.uniform() < usv_prob:
        place("usv", float(np.clip(target_width * rng.uniform(0.3, 0.8), 0.03, 0.4)))
    return BenchScene(pose, tuple(vessels), target_index)


def _match(det: Detection, truth: list[ProjectedVessel]) -> int | None:
    """Index of the vessel a detection is on: the one whose box holds the detection's centre
    (within half its width across and half its height up and down), the nearest relative to
    its box where boxes overlap.  Half the vessel's width as a radius in every direction gave a
    part of a vessel behind a large one (a cargo ship's stern above a large target's bow) to
    the large one, and an OTHER box on the cargo ship counted as an identity confusion."""
    best, best_d = None, math.inf
    for i, t in enumerate(truth):
        du = abs(det.u - t.u) / t.width  # u spans 2: half a box's width is its width in u units
        dv = abs(det.v - t.v) / max(t.height, 1e-9)  # likewise half its height in v units
        d = max(du, dv)
        if d < 1.0 and d < best_d:
            best, best_d = i, d
    return best


def centre_error_fraction(det: Detection, truth: ProjectedVessel, aspect_ratio: float) -> float:
    """Box-centre error as a fraction of the image width."""
    return 0.5 * math.hypot(det.u - truth.u, (det.v - truth.v) / aspect_ratio)


@dataclass(frozen=True)
class BenchFrame:
    """One scored frame: the pixels the detector sees (rendered, or after the codec round trip),
    the projected truth of every vessel, and the index of the target in it (None: no target)."""

    image: Image
    truth: tuple[ProjectedVessel, ...]
    target_index: int | None


def bench_frames(renderer: FrameRenderer, rng: np.random.Generator, w: float, frames_per_width: int, *,
                 codec: str | None = None, bitrate_bps: int = DEFAULT_BITRATE_BPS,
                 rate_hz: float = STREAM_RATE_HZ) -> list[BenchFrame]:
    """``frames_per_width`` scenes at target width ``w``, each with and then without the target.

    With ``codec`` (``h264`` or ``h265``) the frames are encoded as one stream at ``bitrate_bps``
    and ``rate_hz`` (a key frame every ``KEYINT`` frames) and decoded again: every frame is a new
    scene, so the encoder spends the stream's average budget (bitrate / rate) on a frame it cannot
    predict from the previous one, the hardest case of a live link (a pod slewing onto a new
    view).  The draws from ``rng`` are the same with and without the codec.
    """
    images: list[Image] = []
    meta: list[tuple[tuple[ProjectedVessel, ...], int | None]] = []
    for _ in range(frames_per_width):
        for with_target in (True, False):
            scene = random_scene(renderer, rng, w, with_target=with_target)
            images.append(renderer.render(scene.pose, scene.vessels, rng))
            meta.append((tuple(renderer.project(scene.pose, scene.vessels)), scene.target_index))
    if codec is not None:
        images = compress_roundtrip(images, bitrate_bps=bitrate_bps, rate_hz=rate_hz, codec=codec, keyint=KEYINT)
    return [BenchFrame(img, truth, ti) for img, (truth, ti) in zip(images, meta, strict=True)]


def _score_width(detector: TemplateDetector, frames: list[BenchFrame], w: float,
                 aspect: float) -> tuple[dict[str, Any], list[float], list[float]]:
    """The figures of one apparent target width, and the full-frame and ROI search times (s)."""
    hits = roi_hits = n_target = n_without = false_alarms = confusions = confident = 0
    errors: list[float] = []
    t_full: list[float] = []
    t_roi: list[float] = []
    for bf in frames:
        frame, truth = bf.image, list(bf.truth)
        t0 = time.perf_counter()
        dets = detector.detect(frame)
        t_full.append(time.perf_counter() - t0)
        strong = [d for d in dets if d.confidence >= TAU_C]
        for d in strong:
            i = _match(d, truth)
            if i is not None:
                confident += 1
                confusions += d.identity is not truth[i].identity
        if bf.target_index is None:
            n_without += 1
            false_alarms += any(d.identity is Identity.TARGET for d in strong)
            continue
        n_target += 1
        tt = truth[bf.target_index]
        found = [d for d in strong if d.identity is Identity.TARGET and _match(d, truth) == bf.target_index]
        if found:
            hits += 1
            errors.append(centre_error_fraction(found[0], tt, aspect))
        roi = Roi.around(Detection(Identity.TARGET, 1.0, tt.u, tt.v, tt.width), aspect_ratio=aspect)
        t0 = time.perf_counter()
        rdets = detector.detect(frame, roi)
        t_roi.append(time.perf_counter() - t0)
        roi_hits += any(d.identity is Identity.TARGET and d.confidence >= TAU_C
                        and _match(d, truth) == bf.target_index for d in rdets)
    row = {
        "width": w, "frames_with_target": n_target, "frames_without_target": n_without,
        "detection_rate": hits / max(1, n_target), "roi_detection_rate": roi_hits / max(1, n_target),
        "centre_error_median": statistics.median(errors) if errors else None,
        "centre_error_max": max(errors) if errors else None,
        "false_alarm_rate": false_alarms / max(1, n_without),
        "identity_confusion_rate": confusions / max(1, confident),
        "fps_full": len(t_full) / sum(t_full), "fps_roi": len(t_roi) / max(1e-9, sum(t_roi)),
    }
    return row, t_full, t_roi


def cpu_name() -> str:
    """The CPU's model name (from /proc/cpuinfo where there is one) and its logical core count."""
    name = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.lower().startswith("model name"):
                    name = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return f"{name} ({os.cpu_count()} logical cores)"


def vision_benchmark(rng: np.random.Generator, frames_per_width: int = 40,
                     widths: tuple[float, ...] = DEFAULT_WIDTHS, *, render_params: RenderParams | None = None,
                     detector_params: DetectorParams | None = None, codec: str | None = None,
                     bitrate_bps: int = DEFAULT_BITRATE_BPS) -> dict[str, Any]:
    """Run the detector on seeded rendered scenes; figures per width and overall (module docstring).

    ``codec`` None scores the rendered frames as they are; ``h264`` / ``h265`` scores them after
    an encode-decode round trip at ``bitrate_bps`` (:func:`bench_frames`).
    """
    if frames_per_width < 1:
        raise ValueError(f"frames_per_width: must be >= 1, got {frames_per_width!r}")
    if codec is not None and codec not in CODECS:
        raise ValueError(f"codec: expected one of {sorted(CODECS)} or None, got {codec!r}")
    renderer = FrameRenderer(render_params, rng=rng)
    detector = TemplateDetector(renderer.templates(), detector_params)
    aspect = renderer.params.aspect_ratio
    threads = cv2.getNumThreads()
    rows: list[dict[str, Any]] = []
    all_full: list[float] = []
    all_roi: list[float] = []
    for w in widths:
        frames = bench_frames(renderer, rng, w, frames_per_width, codec=codec, bitrate_bps=bitrate_bps)
        cv2.setNumThreads(1)
        try:
            row, t_full, t_roi = _score_width(detector, frames, w, aspect)
        finally:
            cv2.setNumThreads(threads)
        all_full += t_full
        all_roi += t_roi
        rows.append(row)
    big = [r for r in rows if r["width"] >= 0.1 - 1e-9]

    def pooled(key: str, subset: list[dict[str, Any]]) -> float:
        n = sum(r["frames_with_target"] for r in subset)
        return sum(r[key] * r["frames_with_target"] for r in subset) / max(1, n)

    errs_max = [r["centre_error_max"] for r in rows if r["centre_error_max"] is not None]
    return {
        "tau_c": TAU_C, "frame": [renderer.params.width_px, renderer.params.height_px],
        "frames_per_width": frames_per_width, "codec": codec,
        "bitrate_bps": bitrate_bps if codec is not None else None, "cpu": cpu_name(), "rows": rows,
        "summary": {
            "detection_rate_w_ge_0_1": pooled("detection_rate", big),
            "detection_rate_all": pooled("detection_rate", rows),
            "detection_rate_min": min(r["detection_rate"] for r in rows),
            "false_alarm_rate": statistics.fmean(r["false_alarm_rate"] for r in rows),
            "centre_error_max": max(errs_max) if errs_max else None,
            "identity_confusion_rate": statistics.fmean(r["identity_confusion_rate"] for r in rows),
            "fps_full": len(all_full) / sum(all_full),
            "fps_roi": len(all_roi) / max(1e-9, sum(all_roi)),
        },
    }


def format_table(result: dict[str, Any]) -> str:
    """A readable table of :func:`vision_benchmark`'s result."""
    codec = result.get("codec")
    pixels = ("rendered frames" if codec is None else
              f"{codec.upper()} at {result['bitrate_bps'] / 1e6:g} Mbit/s, {STREAM_RATE_HZ:g} frames/s")
    lines = [f"vision benchmark: {result['frame'][0]}x{result['frame'][1]} {pixels}, tau_c = {result['tau_c']}, "
             f"{result['frames_per_width']} scenes per width (with and without the target)",
             f"cpu: {result.get('cpu', '?')}, one OpenCV thread",
             f"{'width':>6} {'detect':>7} {'roi det':>7} {'err med':>8} {'err max':>8} {'false al':>8} "
             f"{'confus':>7} {'fps':>6} {'fps roi':>7}"]

    def pct(x: float | None) -> str:
        return "-" if x is None else f"{100.0 * x:.1f}%"

    for r in result["rows"]:
        lines.append(f"{r['width']:>6.2f} {pct(r['detection_rate']):>7} {pct(r['roi_detection_rate']):>7} "
                     f"{pct(r['centre_error_median']):>8} {pct(r['centre_error_max']):>8} "
                     f"{pct(r['false_alarm_rate']):>8} {pct(r['identity_confusion_rate']):>7} "
                     f"{r['fps_full']:>6.1f} {r['fps_roi']:>7.1f}")
    s = result["summary"]
    lines.append(f"summary: detection {pct(s['detection_rate_w_ge_0_1'])} at widths >= 0.1, lowest width "
                 f"{pct(s['detection_rate_min'])} (aim >= 99% at every width), "
                 f"false alarms {pct(s['false_alarm_rate'])} (0), centre error max {pct(s['centre_error_max'])} "
                 f"(<= 2%), confusions {pct(s['identity_confusion_rate'])} (0)")
    lines.append(f"speed on one core: {s['fps_full']:.1f} frames/s full frame, {s['fps_roi']:.1f} frames/s ROI "
                 f"(>= 10 and >= 30 on the slower machines, about >= 25 and >= 75 on an Intel Xeon of this kind)")
    return "\n".join(lines)


def _bitrate(text: str) -> int:
    try:
        value = int(float(text))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--bitrate: expected bit/s, e.g. 2000000, got {text!r}") from None
    if not 10_000 <= value <= 200_000_000:
        raise argparse.ArgumentTypeError(f"--bitrate: must be 10000-200000000 bit/s, got {text!r}")
    return value


def cmd_bench_vision(args: argparse.Namespace) -> int:
    codec = None if args.codec == "none" else args.codec
    result = vision_benchmark(np.random.default_rng(args.seed), frames_per_width=args.frames, codec=codec,
                              bitrate_bps=args.bitrate)
    emit(json.dumps(result, indent=2) if args.json else format_table(result))
    return 0


def add_parsers(bench_sub: Any) -> None:
    """Register ``auslun bench vision`` on the ``bench`` sub-command parsers."""
    b = bench_sub.add_parser("vision", help="template detector on rendered (H.264) frames vs projected truth",
                             description="Seeded rendered scenes at apparent target widths 0.05-0.5, encoded and "
                                         "decoded as the video link does (H.264 at 2 Mbit/s by default): "
                                         "detection rate, box-centre error, false alarms, identity confusions, "
                                         "frames/s of full-frame and ROI searches on one core (the CPU is "
                                         "printed).")
    b.add_argument("--frames", type=int, default=40, help="scenes per width, each with and without the target "
                                                          "(default 40)")
    b.add_argument("--seed", type=int, default=2026, help="seed (default 2026)")
    b.add_argument("--codec", choices=("h264", "h265", "none"), default=DEFAULT_CODEC,
                   help="encode and decode each width's scenes as one stream with this codec before detection; "
                        "none: the rendered frames (default h264, what the video link carries)")
    b.add_argument("--bitrate", type=_bitrate, default=DEFAULT_BITRATE_BPS, metavar="BPS",
                   help="the codec's bit rate in bit/s (default 2000000)")
    b.add_argument("--json", action="store_true", help="print JSON")
    b.set_defaults(func=cmd_bench_vision)

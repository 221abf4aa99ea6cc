"""The template detector (drivers.video.matching) on frames as the video link delivers them: rendered
scenes encoded as H.264 at 2 Mbit/s and decoded again, at apparent widths from the far search
(0.05) to the final approach (0.5); the pyramid's pixel mapping; the masked check that keeps a
vessel on the horizon; the background mask of a template."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from auslun_core.cli.bench.vision import TAU_C, BenchFrame, _match, bench_frames, centre_error_fraction
from auslun_core.drivers.vehicle_sim import FrameRenderer, PodPose, RenderVessel
from auslun_core.drivers.vehicle_sim.render import ProjectedVessel
from auslun_core.drivers.video import DetectorParams, Roi, TemplateDetector
from auslun_core.drivers.video.codec import compress_roundtrip
from auslun_core.drivers.video.match_parts import background_mask as _background_mask
from auslun_core.observation import Detection, Identity

ASPECT = 1280 / 720
WIDTHS = (0.05, 0.1, 0.3, 0.5)
SCENES_PER_WIDTH = 4


@pytest.fixture(scope="module")
def renderer() -> FrameRenderer:
    return FrameRenderer(rng=np.random.default_rng(31337))


@pytest.fixture(scope="module")
def detector(renderer: FrameRenderer) -> TemplateDetector:
    return TemplateDetector(renderer.templates())


@pytest.fixture(scope="module")
def h264_frames(renderer: FrameRenderer) -> dict[float, list[BenchFrame]]:
    """Seeded scenes per width (each with and without the target), through H.264 at 2 Mbit/s."""
    rng = np.random.default_rng(4242)
    return {w: bench_frames(renderer, rng, w, SCENES_PER_WIDTH, codec="h264", bitrate_bps=2_000_000)
            for w in WIDTHS}


def _confident_targets(dets: tuple[Detection, ...]) -> list[Detection]:
    return [d for d in dets if d.identity is Identity.TARGET and d.confidence >= TAU_C]


@pytest.mark.parametrize("width", WIDTHS)
def test_finds_the_target_on_h264_frames(detector: TemplateDetector, h264_frames: dict[float, list[BenchFrame]],
                                         width: float) -> None:
    frames = h264_frames[width]
    with_target = [f for f in frames if f.target_index is not None]
    assert len(with_target) == SCENES_PER_WIDTH
    found = 0
    for bf in with_target:
        assert bf.target_index is not None
        truth = bf.truth[bf.target_index]
        hits = [d for d in _confident_targets(detector.detect(bf.image))
                if _match(d, list(bf.truth)) == bf.target_index]
        if hits:
            found += 1
            assert centre_error_fraction(hits[0], truth, ASPECT) <= 0.02
            assert hits[0].width == pytest.approx(truth.width, rel=0.15)
    assert found == len(with_target)


@pytest.mark.parametrize("width", WIDTHS)
def test_no_false_target_or_confusion_on_h264_frames(detector: TemplateDetector,
                                                     h264_frames: dict[float, list[BenchFrame]],
                                                     width: float) -> None:
    for bf in h264_frames[width]:
        dets = [d for d in detector.detect(bf.image) if d.confidence >= TAU_C]
        if bf.target_index is None:
            assert not any(d.identity is Identity.TARGET for d in dets)
        for d in dets:
            i = _match(d, list(bf.truth))
            if i is not None:
                assert d.identity is bf.truth[i].identity


def test_roi_tracks_the_target_on_h264_frames(detector: TemplateDetector,
                                              h264_frames: dict[float, list[BenchFrame]]) -> None:
    for width in WIDTHS:
        for bf in h264_frames[width]:
            if bf.target_index is None:
                continue
            t = bf.truth[bf.target_index]
            roi = Roi.around(Detection(Identity.TARGET, 1.0, t.u + 0.2 * t.width, t.v, t.width * 1.1),
                             aspect_ratio=ASPECT)
            hits = [d for d in _confident_targets(detector.detect(bf.image, roi))
                    if _match(d, list(bf.truth)) == bf.target_index]
            assert hits, f"width {width}: the ROI search lost the target"


def _horizon_scene(renderer: FrameRenderer, width: float) -> tuple[PodPose, list[RenderVessel]]:
    """The pod looking 2 deg down with a 10 deg HFOV; the target's centre just below the horizon
    (v about -0.66), so its superstructure stands against the sky."""
    hfov = math.radians(10.0)
    pose = PodPose(math.radians(2.0), 0.0, hfov, (0.0, 0.0, 100.0))
    th = math.tan(0.5 * hfov)
    # a point at distance x is at depression atan(100 / x): 0.15 deg, just below the horizon
    x = 100.0 / math.tan(math.radians(0.15))
    length = width * 2.0 * x * th
    return pose, [RenderVessel((x, 0.0, 0.0), length, "target")]


def test_a_target_on_the_horizon_is_found_by_the_masked_check(renderer: FrameRenderer,
                                                              detector: TemplateDetector) -> None:
    rng = np.random.default_rng(5)
    for width in (0.2, 0.4):
        pose, vessels = _horizon_scene(renderer, width)
        truth = renderer.project(pose, vessels)[0]
        frame = compress_roundtrip([renderer.render(pose, vessels, rng)], bitrate_bps=2_000_000)[0]
        plain = TemplateDetector(renderer.templates(), DetectorParams(mask_background_dn=0.0))
        got = [d for d in _confident_targets(detector.detect(frame)) if _match(d, [truth]) == 0]
        assert got, f"width {width}: the target on the horizon was missed"
        assert centre_error_fraction(got[0], truth, ASPECT) <= 0.02
        # without the mask (no neutral coarse template, no masked check) the sky behind the
        # superstructure keeps the same target below tau_c
        best_plain = max((d.confidence for d in plain.detect(frame) if d.identity is Identity.TARGET
                          and _match(d, [truth]) == 0), default=0.0)
        assert best_plain < TAU_C


@pytest.mark.parametrize("width_px", [60, 150, 420, 700])
def test_pyramid_levels_map_back_to_full_resolution_pixels(width_px: int) -> None:
    """A template pasted at a known place on noise is found there at every pyramid level."""
    rng = np.random.default_rng(width_px)
    tpl = np.full((64, 256), 60, np.uint8)
    tpl[20:40, 10:240] = 200
    tpl[40:60, 30:220] = 20
    tpl[5:20, 60:110] = 230
    det = TemplateDetector({Identity.TARGET: tpl}, DetectorParams(mask_background_dn=0.0))
    frame = np.clip(rng.normal(60, 4, (720, 1280)), 0, 255).astype(np.uint8)
    h_px = round(width_px / 4)
    x0, y0 = 301, 211
    frame[y0:y0 + h_px, x0:x0 + width_px] = cv2.resize(tpl, (width_px, h_px), interpolation=cv2.INTER_AREA)
    dets = det.detect(frame)
    assert dets and dets[0].confidence >= TAU_C
    cx = (dets[0].u + 1.0) * 0.5 * 1280 - 0.5
    cy = (dets[0].v + 1.0) * 0.5 * 720 - 0.5
    assert cx == pytest.approx(x0 + 0.5 * (width_px - 1), abs=max(1.0, 0.01 * width_px))
    assert cy == pytest.approx(y0 + 0.5 * (h_px - 1), abs=max(1.0, 0.01 * width_px))
    assert dets[0].width * 1280 == pytest.approx(width_px, rel=0.08)  # the width ladder's steps are 5 %


def test_background_mask_of_a_flat_backed_template_and_none_on_clutter(renderer: FrameRenderer) -> None:
    gray = cv2.cvtColor(renderer.template("target"), cv2.COLOR_BGR2GRAY).astype(np.float32)
    mask = _background_mask(gray, 12.0)
    assert mask is not None
    assert 0.3 < float(mask.mean()) < 0.9
    assert mask[0, 0] == 0.0 and mask[-3, gray.shape[1] // 2] == 1.0  # a corner is water, the hull is not
    clutter = np.random.default_rng(1).uniform(0, 255, gray.shape).astype(np.float32)
    assert _background_mask(clutter, 12.0) is None
    assert _background_mask(gray, 0.0) is None


def test_new_params_are_validated() -> None:
    for kwargs, name in (({"coarse_level_max": -1}, "coarse_level_max"), ({"coarse_peaks": 0}, "coarse_peaks"),
                         ({"roi_max_candidates": 0}, "roi_max_candidates"),
                         ({"mask_background_dn": 300.0}, "mask_background_dn"),
                         ({"contained_width_ratio": 1.0}, "contained_width_ratio"),
                         ({"masked_check_score_min": 1.5}, "masked_check_score_min"),
                         ({"grow_factors": (0.8,)}, "grow_factors"), ({"min_contrast_dn": -1.0}, "min_contrast_dn"),
                         ({"refine_once_overlap": 2.0}, "refine_once_overlap")):
        with pytest.raises(ValueError, match=name):
            DetectorParams(**kwargs)


def test_a_detection_is_scored_on_the_vessel_whose_box_holds_it() -> None:
    """bench vision's truth matching: a box on the stern of a cargo ship that lies above a large
    target's bow is the cargo ship's, not the target's (its centre is within half the target's
    width but above its box); overlapping boxes go to the nearer relative to its box."""
    target = ProjectedVessel(0.034, -0.136, 0.5, 0.12, 900.0, Identity.TARGET, "target")
    cargo = ProjectedVessel(-0.181, -0.605, 0.45, 0.10, 1500.0, Identity.OTHER, "other")
    truth = [target, cargo]
    stern = Detection(Identity.OTHER, 0.95, 0.193, -0.632, 0.077)
    assert _match(stern, truth) == 1
    assert _match(Detection(Identity.TARGET, 0.95, 0.05, -0.12, 0.5), truth) == 0
    assert _match(Detection(Identity.OTHER, 0.95, 0.05, 0.4, 0.1), truth) is None  # below both boxes
    assert _match(Detection(Identity.OTHER, 0.95, 0.7, -0.136, 0.1), truth) is None  # right of both

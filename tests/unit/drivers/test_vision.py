"""The template detector (drivers.video.matching) on frames of the renderer (drivers.vehicle_sim.render):
finds the target among distractors at the projected truth, rejects a scene without it, a wrong
template stays below tau_c, the ROI (tracking) mode finds it faster."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from auslun_core.cli.bench.vision import TAU_C, centre_error_fraction, random_scene
from auslun_core.drivers.vehicle_sim import FrameRenderer, PodPose, RenderParams, RenderVessel, make_sprite
from auslun_core.drivers.video import DetectorParams, Roi, TemplateDetector
from auslun_core.observation import Detection, Identity

ASPECT = 1280 / 720


@pytest.fixture(scope="module")
def renderer() -> FrameRenderer:
    return FrameRenderer(rng=np.random.default_rng(7))


@pytest.fixture(scope="module")
def detector(renderer: FrameRenderer) -> TemplateDetector:
    return TemplateDetector(renderer.templates())


def _targets(dets: tuple[Detection, ...]) -> list[Detection]:
    return [d for d in dets if d.identity is Identity.TARGET and d.confidence >= TAU_C]


def test_projection_matches_the_camera_model(renderer: FrameRenderer) -> None:
    hfov = math.radians(10.0)
    pose = PodPose(0.0, 0.0, hfov, (0.0, 0.0, 100.0))
    # 1000 m ahead, 20 m to the left, on the camera's level: u = -tan(alpha)/tan(H/2), w = L/(2 x tan(H/2))
    pv = renderer.project(pose, [RenderVessel((1000.0, 20.0, 100.0), 30.0, "target")])[0]
    assert pv.u == pytest.approx(-0.02 / math.tan(hfov / 2))
    assert pv.v == pytest.approx(0.0, abs=1e-12)
    assert pv.width == pytest.approx(30.0 / (2000.0 * math.tan(hfov / 2)))
    assert pv.identity is Identity.TARGET


def test_render_is_seeded_and_sized(renderer: FrameRenderer) -> None:
    scene = random_scene(renderer, np.random.default_rng(1), 0.1)
    a = renderer.render(scene.pose, scene.vessels, np.random.default_rng(2))
    b = renderer.render(scene.pose, scene.vessels, np.random.default_rng(2))
    assert a.shape == (720, 1280, 3) and a.dtype == np.uint8
    assert np.array_equal(a, b)


@pytest.mark.parametrize("width", [0.06, 0.1, 0.2, 0.35, 0.5])
def test_finds_the_target_among_distractors(renderer: FrameRenderer, detector: TemplateDetector, width: float) -> None:
    rng = np.random.default_rng(int(width * 1000))
    for _ in range(3):
        scene = random_scene(renderer, rng, width, distractors=(2, 3))
        assert scene.target_index is not None and len(scene.vessels) >= 2
        frame = renderer.render(scene.pose, scene.vessels, rng)
        truth = renderer.project(scene.pose, scene.vessels)[scene.target_index]
        found = _targets(detector.detect(frame))
        assert len(found) == 1
        assert centre_error_fraction(found[0], truth, ASPECT) <= min(0.02, 0.1 * truth.width)
        assert found[0].width == pytest.approx(truth.width, rel=0.1)


def test_rejects_a_scene_without_the_target(renderer: FrameRenderer, detector: TemplateDetector) -> None:
    rng = np.random.default_rng(11)
    for width in (0.08, 0.2, 0.4):
        scene = random_scene(renderer, rng, width, with_target=False, distractors=(3, 3), usv_prob=1.0)
        frame = renderer.render(scene.pose, scene.vessels, rng)
        assert _targets(detector.detect(frame)) == []


def test_wrong_template_stays_below_tau_c(renderer: FrameRenderer) -> None:
    wrong = FrameRenderer(sprites={"target": make_sprite("other_b", np.random.default_rng(99))})
    detector = TemplateDetector({Identity.TARGET: wrong.template("target")})
    rng = np.random.default_rng(12)
    for width in (0.1, 0.3):
        scene = random_scene(renderer, rng, width, distractors=(0, 0), usv_prob=0.0)  # the true target alone
        frame = renderer.render(scene.pose, scene.vessels, rng)
        dets = detector.detect(frame)
        assert all(d.confidence < TAU_C for d in dets)


def test_roi_mode_tracks_faster(renderer: FrameRenderer, detector: TemplateDetector) -> None:
    rng = np.random.default_rng(13)
    scene = random_scene(renderer, rng, 0.15, distractors=(2, 2))
    assert scene.target_index is not None
    frame = renderer.render(scene.pose, scene.vessels, rng)
    truth = renderer.project(scene.pose, scene.vessels)[scene.target_index]
    full = _targets(detector.detect(frame))
    assert len(full) == 1
    roi = Roi.around(full[0], aspect_ratio=ASPECT)

    def timed(r: Roi | None) -> float:
        t0 = time.perf_counter()
        for _ in range(3):
            detector.detect(frame, r)
        return time.perf_counter() - t0

    tracked = _targets(detector.detect(frame, roi))
    assert len(tracked) == 1
    assert centre_error_fraction(tracked[0], truth, ASPECT) <= min(0.02, 0.1 * truth.width)
    assert timed(roi) < 0.5 * timed(None)
    # an ROI away from the target finds no target
    far = Roi(truth.u + 3 * truth.width, truth.u + 5 * truth.width, truth.v - 0.2, truth.v + 0.2,
              truth.width / 1.3, truth.width * 1.3)
    if far.u_max < 1.0:
        assert _targets(detector.detect(frame, far)) == []


def test_params_are_validated() -> None:
    with pytest.raises(ValueError, match="scale_step"):
        DetectorParams(scale_step=0.9)
    with pytest.raises(ValueError, match="width_min_fraction"):
        DetectorParams(width_min_fraction=0.7)
    with pytest.raises(ValueError, match="width_px"):
        RenderParams(width_px=10)
    with pytest.raises(ValueError, match="TARGET"):
        TemplateDetector({Identity.USV: np.random.default_rng(0).integers(0, 255, (20, 80)).astype(np.uint8)})

"""The template detector's coarse-to-fine pipeline (drivers.video.matching): the coarse search's
FFT correlation against OpenCV's, the horizon rejected as a straight edge, the screening that
moves a candidate to the vessel's width and drops clutter, a target hit that is a part of a
larger other vessel, a target claim inside a large well-scoring other vessel dropped, the new
parameters' validation."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from auslun_core.cli.bench.vision import TAU_C, _match, centre_error_fraction
from auslun_core.drivers.vehicle_sim import FrameRenderer, PodPose, RenderVessel
from auslun_core.drivers.video import DetectorParams, TemplateDetector
from auslun_core.drivers.video.codec import compress_roundtrip
from auslun_core.drivers.video.match_parts import Hit, Pyramid, SpectralImage, to_gray
from auslun_core.observation import Identity

ASPECT = 1280 / 720


@pytest.fixture(scope="module")
def renderer() -> FrameRenderer:
    return FrameRenderer(rng=np.random.default_rng(2718))


@pytest.fixture(scope="module")
def detector(renderer: FrameRenderer) -> TemplateDetector:
    return TemplateDetector(renderer.templates())


def _sea(rng: np.random.Generator, shape: tuple[int, int] = (720, 1280)) -> np.ndarray:
    """Grey sea: noise around the renderer's deep-sea grey, smoothed a little."""
    sea = rng.normal(70.0, 6.0, shape).astype(np.float32)
    return np.clip(cv2.GaussianBlur(sea, (5, 5), 1.0), 0, 255).astype(np.uint8)


def _paste(frame: np.ndarray, tpl_bgr: np.ndarray, cx: int, cy: int, width_px: int) -> tuple[int, int]:
    """Paste a template (grey) centred at (cx, cy), ``width_px`` wide; its height."""
    g = cv2.cvtColor(tpl_bgr, cv2.COLOR_BGR2GRAY)
    h = max(4, round(width_px * g.shape[0] / g.shape[1]))
    small = cv2.resize(g, (width_px, h), interpolation=cv2.INTER_AREA)
    x0, y0 = cx - width_px // 2, cy - h // 2
    frame[y0:y0 + h, x0:x0 + width_px] = small
    return width_px, h


@pytest.mark.parametrize("shape", [(180, 320), (90, 160), (77, 203)])
def test_fft_correlation_equals_opencv(shape: tuple[int, int]) -> None:
    rng = np.random.default_rng(shape[1])
    img = _sea(rng, shape)
    img[10:30, 20:60] = 200  # some structure, and a flat patch
    img[40:60, 80:140] = 70
    spec = SpectralImage(img)
    for tw, th in ((14, 4), (22, 6), (45, 11)):
        tpl = rng.integers(0, 255, (th, tw)).astype(np.uint8)
        ref = cv2.matchTemplate(img, tpl, cv2.TM_CCOEFF_NORMED)
        got = spec.ncc(*spec.template_spectrum(tpl), tw, th)
        assert got.shape == ref.shape
        # the same everywhere the window is not flat (OpenCV's value there is arbitrary)
        std = cv2.sqrt(cv2.boxFilter((img.astype(np.float32) - 70.0) ** 2, -1, (tw, th), anchor=(0, 0),
                                     borderType=cv2.BORDER_CONSTANT))[:ref.shape[0], :ref.shape[1]]
        busy = std > 2.0
        assert np.abs(got - ref)[busy].max() < 1e-3


def _horizon_frame(renderer: FrameRenderer, rng: np.random.Generator) -> tuple[np.ndarray, tuple[float, float, float]]:
    """A bright flat sky over the sea (the horizon at row 60, a straight edge right across the
    frame) and a small target (64 px) well below it, through H.264 at 2 Mbit/s."""
    frame = _sea(rng)
    frame[:60] = 205
    w, _ = _paste(frame, renderer.template("target"), 700, 420, 64)
    bgr = cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR)
    out = compress_roundtrip([bgr], bitrate_bps=2_000_000)[0]
    return out, (700.0, 420.0, float(w))


def test_the_horizon_is_no_candidate_and_the_target_is_one(renderer: FrameRenderer) -> None:
    frame, (cx, cy, w) = _horizon_frame(renderer, np.random.default_rng(44))
    gray = to_gray(frame)
    counts = []
    for drop in (0.0, DetectorParams().coarse_line_drop):
        det = TemplateDetector(renderer.templates(), DetectorParams(coarse_line_drop=drop))
        p = det.params
        ranked = det._coarse(Pyramid(gray), 1280, max(p.width_min_fraction, p.min_width_px / 1280),
                             p.width_max_fraction, p.screen_candidates_per_identity, fft=True)
        targets = next(lst for lst in ranked if lst and det._templates[lst[0].template].identity is Identity.TARGET)
        counts.append(sum(abs(c.cy - 60.0) < 0.5 * c.h + 4.0 for c in targets))
        assert any(abs(c.cx - cx) < 0.5 * w and abs(c.cy - cy) < 0.25 * w for c in targets)
    assert counts[1] < counts[0], counts
    found = [d for d in TemplateDetector(renderer.templates()).detect(frame)
             if d.identity is Identity.TARGET and d.confidence >= TAU_C]
    assert found and abs((found[0].u + 1.0) * 640.0 - cx) < 0.25 * w


def test_screening_moves_a_candidate_to_the_vessel_width_and_drops_clutter(renderer: FrameRenderer,
                                                                           detector: TemplateDetector) -> None:
    rng = np.random.default_rng(5)
    frame = _sea(rng)
    w, h = _paste(frame, renderer.template("target"), 400, 300, 80)
    k = next(i for i, t in enumerate(detector._templates) if t.identity is Identity.TARGET)
    off = Hit(0.7, 404.0, 302.0, 96.0, 96.0 * h / w, k, neutral=True)  # 20 % too wide, a little off
    clutter = Hit(0.7, 900.0, 500.0, 80.0, 80.0 * h / w, k, neutral=True)  # plain sea
    got = detector._screen(Pyramid(frame), [clutter, off])
    assert len(got) == 1
    assert got[0].w == pytest.approx(80.0, rel=0.08)
    assert abs(got[0].cx - 400.0) < 4.0 and abs(got[0].cy - 300.0) < 4.0


def test_a_target_hit_on_a_part_of_a_larger_other_vessel_loses_its_margin(renderer: FrameRenderer,
                                                                          detector: TemplateDetector) -> None:
    rng = np.random.default_rng(9)
    frame = _sea(rng)
    ow, oh = _paste(frame, renderer.template("other"), 500, 300, 240)
    tw, th = _paste(frame, renderer.template("target"), 950, 500, 160)
    pyramid = Pyramid(frame)
    k = next(i for i, t in enumerate(detector._templates) if t.identity is Identity.TARGET)
    # a claim on the other vessel's left 60 % (as a target template fits a bow), and one on the target
    part = Hit(0.85, 500.0 - 0.2 * ow, 300.0, 0.6 * ow, 0.6 * ow * th / tw, k, margin=0.15)
    assert detector._part_of_rival(pyramid, part).margin < detector.params.identity_margin
    # a margin of part_check_margin_max or more is not examined
    assert detector._part_of_rival(pyramid, Hit(0.85, part.cx, part.cy, part.w, part.h, k, margin=0.25)).margin == 0.25
    # the target itself stays confident (the other templates around it fit nothing as well), and
    # no confident target is claimed on the other vessel
    dets = [d for d in detector.detect(frame) if d.confidence >= TAU_C]
    targets = [d for d in dets if d.identity is Identity.TARGET]
    assert len(targets) == 1 and abs((targets[0].u + 1.0) * 640.0 - 950.0) < 0.1 * tw


def test_a_target_claim_inside_a_large_well_scoring_vessel_of_a_small_margin_is_dropped(
        detector: TemplateDetector) -> None:
    """A USV filling 0.4 of the frame whose identity is close between two templates (margin
    0.03, so its confidence is small), and the target's template claiming a part of it (132 px,
    margin 0.245, past the part-of-vessel check): the claim is a detail of the USV, judged by
    the USV box's score, not by its margin-scaled confidence (seed 4242's false alarm)."""
    idx = {t.identity: i for i, t in enumerate(detector._templates)}
    usv = Hit(0.783, 426.0, 474.0, 500.0, 116.0, idx[Identity.USV], margin=0.03)
    part = Hit(0.857, 495.0, 481.0, 132.0, 32.0, idx[Identity.TARGET], margin=0.245)
    assert detector._confidence(part) >= TAU_C > detector._confidence(usv)
    kept = detector._explained([usv, part])
    assert [detector._templates[h.template].identity for h in kept] == [Identity.USV]
    # a target beside the USV (not inside its box) stays, as does one inside a poorly scoring box
    beside = Hit(0.857, 900.0, 481.0, 132.0, 32.0, idx[Identity.TARGET], margin=0.245)
    assert beside in detector._explained([usv, beside])
    weak = Hit(0.55, 426.0, 474.0, 500.0, 116.0, idx[Identity.USV], margin=0.03)
    assert part in detector._explained([weak, part])
    # a USV claim inside a large target box of a small margin is still judged by its confidence
    big_target = Hit(0.783, 426.0, 474.0, 500.0, 116.0, idx[Identity.TARGET], margin=0.03)
    usv_part = Hit(0.857, 495.0, 481.0, 132.0, 32.0, idx[Identity.USV], margin=0.245)
    assert usv_part in detector._explained([big_target, usv_part])


def test_a_small_target_on_the_horizon_scene_keeps_its_place(renderer: FrameRenderer,
                                                             detector: TemplateDetector) -> None:
    """A rendered scene: pod 1.5 deg down, the target (0.05 of the width) below the horizon."""
    hfov = math.radians(12.0)
    pose = PodPose(math.radians(1.5), 0.0, hfov, (0.0, 0.0, 100.0))
    x = 100.0 / math.tan(math.radians(3.0))
    vessels = [RenderVessel((x, 0.0, 0.0), 0.05 * 2.0 * x * math.tan(0.5 * hfov), "target")]
    truth = renderer.project(pose, vessels)[0]
    frame = compress_roundtrip([renderer.render(pose, vessels, np.random.default_rng(3))], bitrate_bps=2_000_000)[0]
    got = [d for d in detector.detect(frame) if d.identity is Identity.TARGET and d.confidence >= TAU_C
           and _match(d, [truth]) == 0]
    assert got and centre_error_fraction(got[0], truth, ASPECT) <= 0.02


def test_pipeline_params_are_validated() -> None:
    for kwargs, name in (({"coarse_line_drop": 1.5}, "coarse_line_drop"),
                         ({"screen_candidates_per_identity": 0}, "screen_candidates_per_identity"),
                         ({"screen_template_px": 0}, "screen_template_px"),
                         ({"screen_score_min": -0.1}, "screen_score_min"),
                         ({"screen_steps": ()}, "screen_steps"), ({"screen_steps": (0, 40)}, "screen_steps"),
                         ({"coarse_whole_width_ratio": 1.0}, "coarse_whole_width_ratio"),
                         ({"margin_rescore_confidence_min": 2.0}, "margin_rescore_confidence_min"),
                         ({"part_check_margin_max": -1.0}, "part_check_margin_max")):
        with pytest.raises(ValueError, match=name):
            DetectorParams(**kwargs)


def test_a_small_box_on_a_vessel_many_times_as_wide_is_a_detail_of_it(detector: TemplateDetector) -> None:
    """Seed 5151's confusion: a 41 px OTHER hit at confidence 1.0 on a USV's bow in sun glint,
    inside the USV's box (265 px) at 0.81: a detail of the USV (the larger slack for a box three
    times as wide), while the same box inside one only twice its width stays (the 0.15 slack)."""
    idx = {t.identity: i for i, t in enumerate(detector._templates)}
    usv = Hit(0.773, 612.0, 596.0, 265.0, 50.0, idx[Identity.USV], margin=0.2)
    bow = Hit(0.884, 690.0, 600.0, 41.0, 10.0, idx[Identity.OTHER], margin=0.172)
    assert detector._confidence(bow) == pytest.approx(1.0)
    assert 0.8 < detector._confidence(usv) < 0.85
    assert detector._explained([usv, bow]) == [usv]
    near_size = Hit(0.773, 690.0, 600.0, 82.0, 16.0, idx[Identity.USV], margin=0.2)
    assert bow in detector._explained([near_size, bow])
    # a confident small vessel beside the large one is no detail of it
    beside = Hit(0.884, 900.0, 600.0, 41.0, 10.0, idx[Identity.OTHER], margin=0.172)
    assert beside in detector._explained([usv, beside])


def test_a_weak_or_doubtful_hit_does_not_settle_a_vessel_for_another_candidate(detector: TemplateDetector) -> None:
    """A vessel is refined once, unless the hit there came from another identity's candidate and
    cannot be confirmed, or its identity is in doubt (margin below identity_margin): seeds 6464
    and 2222 (a target refined at a width where its margin was 0.08, 0.20 at the next candidate's
    width) and 2222's region of interest (a weak USV hit on the target)."""
    idx = {t.identity: i for i, t in enumerate(detector._templates)}
    T, U = Identity.TARGET, Identity.USV
    cand = Hit(0.67, 869.0, 475.0, 72.0, 16.0, idx[T])
    sure = Hit(0.97, 867.0, 475.0, 66.0, 15.0, idx[T], margin=0.28)
    doubtful = Hit(0.886, 867.0, 475.0, 59.0, 13.0, idx[T], margin=0.085)
    weak_usv = Hit(0.62, 867.0, 475.0, 66.0, 15.0, idx[U], margin=1.0)
    strong_usv = Hit(0.93, 867.0, 475.0, 66.0, 15.0, idx[U], margin=0.3)
    assert detector._settled(cand, T, [sure], [T])
    assert not detector._settled(cand, T, [doubtful], [T])
    assert not detector._settled(cand, T, [weak_usv], [U])  # refined from a USV candidate, unconfirmable
    assert detector._settled(cand, T, [strong_usv], [U])
    far = Hit(0.97, 300.0, 475.0, 66.0, 15.0, idx[T], margin=0.28)
    assert not detector._settled(cand, T, [far], [T])
    wider = Hit(0.97, 867.0, 475.0, 120.0, 26.0, idx[T], margin=0.28)  # another width: the whole vessel
    assert not detector._settled(cand, T, [wider], [T])


def test_small_widths_are_searched_at_half_resolution(detector: TemplateDetector) -> None:
    """Below coarse_small_width_fraction the coarse search takes the level on which the template
    is still coarse_small_template_px wide: half resolution for a target 0.045-0.06 of the frame
    wide (a quarter, with 4 rows, lost it in sun glint on seed 8675)."""
    levels: list[int] = []
    original = Pyramid.level

    def spy(self: Pyramid, k: int) -> tuple[np.ndarray, int]:
        levels.append(k)
        return original(self, k)

    frame = cv2.cvtColor(_sea(np.random.default_rng(1)), cv2.COLOR_GRAY2BGR)
    for params, want in ((DetectorParams(), 1), (DetectorParams(coarse_small_template_px=14), 2)):
        levels.clear()
        d = TemplateDetector({t.identity: t.gray for t in detector._templates}, params)
        Pyramid.level = spy  # type: ignore[method-assign]
        try:
            d._coarse(Pyramid(to_gray(frame)), 1280, 0.045, 0.06, 4, fft=True)
        finally:
            Pyramid.level = original  # type: ignore[method-assign]
        assert levels and set(levels) == {want}


def test_a_sure_hit_is_not_suppressed_by_a_better_scoring_one_in_doubt(detector: TemplateDetector) -> None:
    """Seed 1029: the target at 59 px scored 0.915 with a margin of 0.09 over the next identity
    (confidence 0.90, just below tau_c) and at 77 px 0.872 with a margin of 0.26 (confidence
    1.0); ranked by score the first suppressed the second and the target was missed."""
    idx = {t.identity: i for i, t in enumerate(detector._templates)}
    doubtful = Hit(0.915, 108.0, 382.0, 59.0, 13.0, idx[Identity.TARGET], margin=0.09)
    sure = Hit(0.872, 110.0, 382.0, 77.0, 17.0, idx[Identity.TARGET], margin=0.263)
    assert detector._confidence(doubtful) < TAU_C <= detector._confidence(sure)
    assert detector._decided([doubtful, sure], 16) == [sure]
    # two sure hits of one vessel: the better score stays
    better = Hit(0.95, 110.0, 382.0, 70.0, 16.0, idx[Identity.TARGET], margin=0.3)
    assert detector._decided([sure, better], 16) == [better]


def test_screening_drops_a_flat_patch_whatever_its_correlation(renderer: FrameRenderer) -> None:
    """A faint copy of the target (2-3 DN of contrast, as the codec's blocks on a plain sky)
    correlates with the template as well as the target does, but is no vessel: the screening
    drops it (seed 6021: five such candidates on the sky came before a target on the horizon)."""
    rng = np.random.default_rng(6)
    frame = _sea(rng)
    g = cv2.cvtColor(renderer.template("target"), cv2.COLOR_BGR2GRAY).astype(np.float32)
    h = max(4, round(80 * g.shape[0] / g.shape[1]))
    small = cv2.resize(g, (80, h), interpolation=cv2.INTER_AREA)
    faint = np.clip(200.0 + 0.06 * (small - small.mean()), 0, 255).astype(np.uint8)
    assert faint.std() < 5.0
    frame[:200] = 200  # a plain sky, the faint copy in it
    frame[100:100 + h, 560:640] = faint
    _paste(frame, renderer.template("target"), 400, 300, 80)
    templates = renderer.templates()
    k = next(i for i, t in enumerate(TemplateDetector(templates)._templates) if t.identity is Identity.TARGET)
    sky = Hit(0.9, 600.0, 100.0 + h / 2, 80.0, float(h), k)
    vessel = Hit(0.9, 400.0, 300.0, 80.0, float(h), k)
    got = TemplateDetector(templates)._screen(Pyramid(frame), [sky, vessel])
    assert len(got) == 1 and abs(got[0].cx - 400.0) < 4.0
    # without the contrast floor the faint copy passes, scoring as the vessel does
    loose = TemplateDetector(templates, DetectorParams(min_contrast_dn=0.0))._screen(Pyramid(frame), [sky, vessel])
    assert len(loose) == 2

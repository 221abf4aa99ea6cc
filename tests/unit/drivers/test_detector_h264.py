"""The vision detector (drivers.video.detector) on an H.264 clip: a full-frame search finds the
target and the USV, the next frames are searched by region of interest around them and keep
both, a scene without them drops the tracks and forces a full-frame search."""

from __future__ import annotations

import numpy as np
import pytest

from auslun_core.cli.bench.vision import TAU_C, _match, random_scene
from auslun_core.drivers.vehicle_sim import FrameRenderer
from auslun_core.drivers.video import TrackingParams, VisionDetector
from auslun_core.drivers.video.codec import compress_roundtrip
from auslun_core.observation import Identity


@pytest.fixture(scope="module")
def renderer() -> FrameRenderer:
    return FrameRenderer(rng=np.random.default_rng(777))


@pytest.mark.parametrize("width", [0.2, 0.4])  # the USV at 0.3-0.8 times that, within the searched range
def test_tracks_target_and_usv_by_roi_on_h264(renderer: FrameRenderer, width: float) -> None:
    rng = np.random.default_rng(int(1000 * width))
    scene = random_scene(renderer, rng, width, distractors=(1, 2), usv_prob=1.0)
    assert scene.target_index is not None
    truth = renderer.project(scene.pose, scene.vessels)
    usv_index = next(i for i, t in enumerate(truth) if t.identity is Identity.USV)
    empty = random_scene(renderer, rng, width, with_target=False, distractors=(0, 0), usv_prob=0.0)
    # four frames of the scene (new sensor noise each), then one of empty sea, as one stream
    frames = [renderer.render(scene.pose, scene.vessels, rng) for _ in range(4)]
    frames.append(renderer.render(empty.pose, empty.vessels, rng))
    decoded = compress_roundtrip(frames, bitrate_bps=2_000_000)
    vd = VisionDetector(None, renderer.templates(), tracking=TrackingParams(full_search_every_n_frames=10))
    for k, frame in enumerate(decoded[:4]):
        dets = [d for d in vd.process(0.1 * k, frame) if d.confidence >= TAU_C]
        for ident, index in ((Identity.TARGET, scene.target_index), (Identity.USV, usv_index)):
            assert any(d.identity is ident and _match(d, truth) == index for d in dets), (k, ident)
    stats = vd.stats()
    assert (stats.full_searches, stats.roi_searches) == (1, 3)
    # two ROI searches without the vessels drop both tracks; the next frame is searched whole
    for t_s in (0.4, 0.5):
        assert not any(d.confidence >= TAU_C and d.identity is not Identity.OTHER for d in vd.process(t_s, decoded[4]))
    assert (vd.stats().full_searches, vd.stats().roi_searches) == (1, 5)
    vd.process(0.6, decoded[4])
    assert vd.stats().full_searches == 2

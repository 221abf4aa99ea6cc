"""A mission on real video: the simulated ArduPilot-with-SIYI vehicle (HFOV zoom DENIED, the GCS
zooming by RANGE through the lens model) renders its camera, encodes it as H.264 at 2 Mbit/s with
SEI frame stamps and serves it over RTSP (gst-rtsp-server) on loopback; the GCS's template
detector finds the target on the decoded frames and the supervisor tracks it.  RTSP needs
gst-rtsp-server (``make test`` installs it); where it is missing the test is skipped with the
reason.

The mission is flown for its first 80 s of mission time (40 s of wall at x2): the stream, its
SEI timing, the decoder, the lens-model zoom and the template detector all take part by then
(TRACK_TARGET at 16 s).  The whole mission to HANDOFF over RTSP against this vehicle takes 503 s
of mission time (250-290 s of wall at x2 on these 2 cores; it timed out at 330 s in CI beside
the other tests) and is measured by ``auslun bench link`` with every transport against both
vehicle styles (README, *Real links*): CI must stay under 20 minutes.  MPEG-TS/UDP video flies a
whole mission through the server in
``test_serve_mavlink.py::test_serve_with_video_finds_the_target_with_the_uploaded_template``
(``--video auto``)."""

from __future__ import annotations

import numpy as np
import pytest

from auslun_core.drivers.vehicle_sim.loopback import run_mavlink_mission
from auslun_core.drivers.video import rtsp_available
from auslun_core.sim.scenario import load_scenario

SEED = 3
RTSP_OK, RTSP_WHY = rtsp_available()


@pytest.mark.slow
@pytest.mark.parametrize("transport", [
    pytest.param("rtsp", marks=pytest.mark.skipif(not RTSP_OK, reason=f"RTSP MISSION NOT FLOWN: {RTSP_WHY}")),
])
def test_a_mission_on_h264_video_against_the_ardupilot_vehicle_tracks_the_target(transport: str) -> None:
    scenario = load_scenario("corridor", rng=np.random.default_rng([SEED, 1]))
    res = run_mavlink_mission(scenario, SEED, speed=2.0, video=transport, autopilot="ardupilot",
                              wall_timeout_s=40.0)
    video = res.link["video"]
    modes = [m["mode"] for m in res.modes]
    assert "TRACK_TARGET" in modes, (res.modes, video)
    first = next(m for m in res.modes if m["mode"] == "TRACK_TARGET")
    assert first["t"] < 40.0 and "target detected" in first["reason"], first
    assert res.link["detections"] == "video" and res.link["frames_processed"] > 200
    assert video["timing"] == "sei" and video["decode_errors"] == 0 and video["latency_measured"]
    assert video["frames_lost"] <= 0.02 * video["frames"], video
    assert video["fps"] > 8.0, video

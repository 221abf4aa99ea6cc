"""Rendered video of the simulated world -> H.264 over MPEG-TS/UDP -> the GCS's template detector.

A World whose pod looks at the target (zoomed so the target spans 15 % of the image width)
is rendered with the frame renderer, streamed over 127.0.0.1, and the VisionDetector with the
renderer's templates is scored against the renderer's projected truth.  The last test runs the
whole chain with the SimulatedVehicle over MAVLink/UDP and the video as H.264 with SEI stamps.  Every wait is
bounded; every socket and thread is closed.
"""

from __future__ import annotations

import math
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from support import until as _until

from auslun_core.cli.bench.vision import centre_error_fraction
from auslun_core.drivers.mavlink import MavlinkLink, mavlink, mavlink_driver_set
from auslun_core.drivers.vehicle_sim import FrameRenderer, RenderParams, SimulatedVehicle, VideoPublisher, world_scene
from auslun_core.drivers.video import (
    FrameStamp,
    StreamSender,
    StreamSource,
    TrackingParams,
    VisionDetector,
    request_video_stream,
)
from auslun_core.estimation.model import NoiseParams
from auslun_core.observation import Detection, Identity, PodCommand
from auslun_core.sim.scenario import load_scenario
from auslun_core.sim.world import World, WorldParams
from auslun_core.supervision.supervisor import SupervisorParams

TAU_C = SupervisorParams().confidence_min
QUIET = NoiseParams(range_sigma_m=1e-9, azimuth_sigma_rad=1e-9, elevation_sigma_rad=1e-9)


def _pointed_world(seed: int = 7, target_width: float = 0.15) -> World:
    """A yas world whose pod has slewed and zoomed onto the target (no noise, no faults)."""
    params = WorldParams(noise=QUIET, random_faults=(), false_alarm_prob=0.0, box_center_sigma=0.0,
                         box_width_sigma_fraction=0.0, identity_confusion_prob=0.0)
    rng = np.random.default_rng(seed)
    world = World(load_scenario("yas", rng), params, rng)
    d = world.target_position_m - world.uav_position_m
    dist = math.hypot(d[0], d[1])
    pitch = math.atan2(-d[2], dist)
    yaw = math.atan2(d[1], d[0]) - params.uav_heading_rad
    hfov = 2.0 * math.atan(params.target_length_m / (2.0 * dist * target_width))
    world.command_pod(PodCommand(pitch, yaw, hfov, 1.0))
    for _ in range(60):
        world.advance(0.1)
    assert world.pod_true == pytest.approx((pitch, yaw, hfov), abs=1e-6)
    return world


def _udp_uri() -> str:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return f"udp://127.0.0.1:{s.getsockname()[1]}"


def _targets(dets: tuple[Detection, ...]) -> list[Detection]:
    return [d for d in dets if d.identity is Identity.TARGET]


@pytest.fixture(scope="module")
def renderer() -> FrameRenderer:
    return FrameRenderer(RenderParams(), rng=np.random.default_rng(11))


def test_rendered_scene_agrees_with_the_worlds_own_projection(renderer: FrameRenderer) -> None:
    world = _pointed_world()
    scene = world_scene(world)
    truth = renderer.project(scene.pose, scene.vessels)
    (det,) = world.detections  # the statistical detector without noise: the exact projection
    assert det.identity is Identity.TARGET and truth[0].identity is Identity.TARGET
    assert (truth[0].u, truth[0].v, truth[0].width) == pytest.approx((det.u, det.v, det.width), abs=1e-9)
    assert truth[0].fully_in_image and truth[0].width == pytest.approx(0.15, rel=1e-3)
    assert [v.sprite for v in scene.vessels] == ["target", "usv", "other", "other_b", "other"]


def test_streamed_frames_give_the_target_within_two_percent_and_none_without_it(renderer: FrameRenderer) -> None:
    world = _pointed_world()
    scene = world_scene(world)
    truth = renderer.project(scene.pose, scene.vessels)[0]
    aspect = renderer.params.aspect_ratio
    rng = np.random.default_rng(5)
    uri = _udp_uri()
    p = renderer.params
    # every frame a key frame (the receiver may join at any one), so 8 Mbit/s keeps them sharp; the
    # detector on 2 Mbit/s streams with P-frames is what the whole-mission tests fly
    with StreamSender(uri, p.width_px, p.height_px, rate_hz=5.0, keyint=1, bitrate_bps=8_000_000).start() as sender, \
            StreamSource(uri, backoff_min_s=0.05).start() as source, \
            VisionDetector(source, renderer.templates()).start() as vd:
        assert vd.detections() == (0.0, ())  # nothing received yet
        results: list[tuple[float, tuple[Detection, ...]]] = []
        for k, with_target in enumerate([True, True, False, False, False]):
            vessels = scene.vessels if with_target else scene.vessels[1:]
            t_s = world.t_s + 0.2 * k
            frame = renderer.render(scene.pose, vessels, rng)

            def processed(t: float = t_s, f: np.ndarray = frame, j: int = k) -> bool:
                if abs(vd.detections()[0] - t) > 1e-6:  # the receiver may join late: the frame again until seen
                    sender.publish(t, f, FrameStamp(j, t))
                    time.sleep(0.05)
                    return False
                return True

            assert _until(processed, 15.0), (k, source.status(), sender.frames_encoded)
            results.append(vd.detections())
            assert results[-1][0] == pytest.approx(t_s, abs=1e-6)  # the frame's own time, from its SEI stamp
        stats = vd.stats()
    for t_frame, dets in results[:2]:
        assert _targets(dets), (t_frame, dets, stats)
        best = _targets(dets)[0]
        assert best.confidence >= TAU_C
        assert centre_error_fraction(best, truth, aspect) <= 0.02
        # the width only sizes the next search (the bearing uses the centre, checked to 2 % above).
        # The box on this H.264 scene is 11 % short of the projected hull on a quiet machine; on
        # a loaded one (the receiver joining late, the frame sent again until seen) it has come
        # out 26 % short (0.111 of 0.150), with the detector before and after its last redesign:
        # held here to 30 %, the width's own limit stated in the README
        assert best.width == pytest.approx(truth.width, rel=0.3)
    for _, dets in results[2:]:  # ROI searches, then the full-frame search after the loss
        assert all(d.confidence < TAU_C for d in _targets(dets)), dets
    assert stats.full_searches >= 2 and stats.roi_searches >= 3
    assert stats.full_ms_mean > stats.roi_ms_mean > 0.0
    assert source.decode_errors == 0 and source.timing == "sei"


def test_a_wrong_target_template_stays_below_tau_c_and_can_be_swapped_at_run_time(renderer: FrameRenderer) -> None:
    world = _pointed_world()
    scene = world_scene(world)
    frame = renderer.render(scene.pose, scene.vessels, np.random.default_rng(6))
    vd = VisionDetector(None, renderer.templates(), tracking=TrackingParams(full_search_every_n_frames=1))
    assert _targets(vd.process(1.0, frame))[0].confidence >= TAU_C
    wrong = renderer.template("other_b")  # the fishing boat's picture uploaded as the target's
    vd.set_templates({Identity.TARGET: [wrong], Identity.USV: [renderer.template("usv")],
                      Identity.OTHER: [renderer.template("other")]})
    dets = vd.process(2.0, frame)
    assert all(d.confidence < TAU_C for d in _targets(dets)), dets
    vd.set_target_template(renderer.template("target"))  # the operator uploads the right one
    assert _targets(vd.process(3.0, frame))[0].confidence >= TAU_C
    assert vd.detections()[0] == 3.0
    with pytest.raises(ValueError, match="templates"):
        vd.set_templates({Identity.USV: [renderer.template("usv")]})  # no target: refused, old ones kept
    assert _targets(vd.process(4.0, frame))[0].confidence >= TAU_C


def test_vehicle_video_reaches_the_gcs_detector_with_the_vehicles_frame_time() -> None:
    world = _pointed_world()
    small = FrameRenderer(RenderParams(width_px=640, height_px=360), rng=np.random.default_rng(12))
    published: list[float] = []
    lock = threading.Lock()
    link = MavlinkLink("udpin:127.0.0.1:0")
    sender = StreamSender(_udp_uri(), 640, 360, rate_hz=5.0).start()

    def publish(t_s: float, frame: np.ndarray, stamp: FrameStamp) -> None:
        with lock:
            published.append(t_s)
        sender.publish(t_s, frame, stamp)

    publisher = VideoPublisher(publish, small, np.random.default_rng(13), frame_rate_hz=5.0)
    info = sender.advert()
    vehicle = SimulatedVehicle(world, f"udpout:127.0.0.1:{link.local_port}", speed=2.0, onboard_detections=False,
                               on_frame=publisher, video=info)
    client: StreamSource | None = None
    vd: VisionDetector | None = None
    try:
        vehicle.start()
        assert link.wait(lambda: link.uav is not None, 5.0)
        got = request_video_stream(link, timeout_s=5.0)
        assert got is not None and got.uri == sender.uri.text.rsplit(":", 1)[1]  # MPEG_TS: the port
        assert got.stream_type == 3 and got.encoding == "h264" and got.receiver_uri() == sender.uri.text
        assert (got.frame_rate_hz, got.width_px, got.height_px) == (5.0, 640, 360)
        assert link.wait(lambda: link.ack(mavlink.MAV_CMD_REQUEST_MESSAGE) == mavlink.MAV_RESULT_ACCEPTED, 2.0)
        client = StreamSource(got.receiver_uri(), clock=lambda: link.clock_s, backoff_min_s=0.1).start()
        vd = VisionDetector(client, small.templates()).start()
        drivers = mavlink_driver_set(link, vd)
        seen: list[tuple[float, Detection]] = []

        def target_seen() -> bool:
            obs = drivers.observe()
            confident = [d for d in _targets(obs.detections) if d.confidence >= TAU_C]
            if confident and (not seen or obs.t_s > seen[-1][0]):  # each new frame once
                seen.append((obs.t_s, confident[0]))
            return len(seen) >= 3

        assert _until(target_seen, 15.0), f"frames {client.frames}, detector {vd.stats()}"
        with lock:
            times = list(published)
        for t_s, det in seen:
            assert any(abs(t_s - t) < 1e-5 for t in times), (t_s, times[-5:])  # the vehicle's frame time
            assert abs(det.u) < 0.1 and abs(det.v) < 0.1  # the pod looks at the target
        assert seen[-1][0] > seen[0][0] >= 6.0
        assert seen[-1][0] <= link.clock_s + 1e-6  # not ahead of the autopilot's clock
        assert link.last_message("DEBUG_FLOAT_ARRAY") is None  # onboard detections off: all from the video
        stats = vd.stats()
        assert stats.frames_processed >= 3 and stats.roi_searches >= 1 and client.decode_errors == 0
        assert client.timing == "sei" and client.latency_measured  # the vehicle clock at arrival - the stamp
    finally:
        if vd is not None:
            vd.close()
        if client is not None:
            client.close()
        vehicle.close()
        publisher.close()
        sender.close()
        link.close()


def test_sim_vehicle_command_serves_video_and_writes_templates(tmp_path: Path) -> None:
    import subprocess
    import sys

    import cv2

    out = tmp_path / "templates"
    link = MavlinkLink("udpin:127.0.0.1:0")
    video = _udp_uri()
    try:
        proc = subprocess.Popen([sys.executable, "-m", "auslun_core.cli", "sim-vehicle", "--udp",
                                 f"127.0.0.1:{link.local_port}", "--video", video, "--write-templates",
                                 str(out), "--duration", "20"], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                                text=True)
        try:
            assert link.wait(lambda: link.uav is not None, 15.0)
            info = request_video_stream(link, timeout_s=5.0)
            assert info is not None and info.receiver_uri() == video and info.width_px == 1280
            with StreamSource(info.receiver_uri(), backoff_min_s=0.1).start() as client:
                assert _until(lambda: client.frames >= 2, 10.0)
                frame = client.latest()
                assert frame is not None and frame[1].shape == (720, 1280, 3)
            assert link.last_message("DEBUG_FLOAT_ARRAY") is None  # off by default with --video
        finally:
            proc.terminate()
            stdout, _ = proc.communicate(timeout=10)
    finally:
        link.close()
    assert f"camera video H264 at 2 Mbit/s to {video}" in stdout and "onboard detections off" in stdout
    for name in ("target", "usv", "other", "other_b"):
        img = cv2.imread(str(out / f"{name}.png"))
        assert img is not None and img.shape[1] == 256
    (tmp_path / "a_file").write_text("x")
    for args, flag in [(["--write-templates", str(tmp_path / "a_file")], "--write-templates"),
                       (["--video", "udp:127.0.0.1:5600"], "--video"), (["--video", "tcp:127.0.0.1:5600"], "--video"),
                       (["--video", f"{video}", "--sdp", str(tmp_path / "x.sdp")], "--sdp"),
                       (["--video", f"{video}", "--video-bitrate", "5"], "--video-bitrate")]:
        bad = subprocess.run([sys.executable, "-m", "auslun_core.cli", "sim-vehicle", *args, "--duration", "0"],
                             capture_output=True, text=True, check=False, timeout=30)
        assert bad.returncode == 2 and flag in bad.stderr, bad.stderr

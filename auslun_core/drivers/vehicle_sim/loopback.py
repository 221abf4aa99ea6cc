"""A mission flown over real MAVLink: the simulated vehicle on one UDP endpoint, the MAVLink
driver set and the supervisor on the other, both on loopback (``auslun simulate --link
mavlink``).

The GCS side is the one :class:`~auslun_core.supervision.run.MissionRun` on the frame clock
(:meth:`~auslun_core.supervision.run.MissionRun.poll`): the supervisor steps on every new frame
time the drivers report (the vehicle's clock), so the same run loop flies here as in the
in-process simulator and the server.  The world is in this process, so the record has its
ground truth.  Detections are the camera's onboard detections, sent
over MAVLink like everything else, or with ``video`` the GCS's own: the vehicle renders its
camera (1280 px wide by default), encodes it as H.264 with SEI frame stamps and sends it on
loopback, and a :class:`~auslun_core.drivers.video.detector.VisionDetector` with the renderer's
target and USV templates (what an operator would upload; no other-vessel templates) detects on
the frames a :class:`~auslun_core.drivers.video.source.StreamSource` decodes.  ``video`` is a
transport (``udp``: MPEG-TS over UDP, ``rtp``: RTP with an SDP, ``rtsp``: RTSP through the
gst-rtsp-server relay), a URI of one, or ``auto``: MPEG-TS over UDP, the GCS taking the
address from the camera's VIDEO_STREAM_INFORMATION as QGroundControl does.  The result's
``link`` dict holds the wall time and, with video, the stream's and the detector's figures.
"""

from __future__ import annotations

import socket
import time
from collections.abc import Callable
from contextlib import AbstractContextManager, ExitStack
from typing import Any, Protocol

from auslun_core.drivers.mavlink import MavlinkLink, MessageCounter, mavlink_driver_set
from auslun_core.drivers.vehicle_sim.stack import VehicleStack
from auslun_core.drivers.vehicle_sim.vehicle_commands import UAV_SYSID, USV_SYSID
from auslun_core.drivers.vehicle_sim.video_source import VideoPublisher
from auslun_core.drivers.video import StreamSource, VisionDetector, request_video_stream
from auslun_core.drivers.video.sender import StreamSender
from auslun_core.drivers.video.uri import parse_stream_uri
from auslun_core.lens import pinhole_lens
from auslun_core.observation import Identity
from auslun_core.sim.runner import supervisor_for
from auslun_core.sim.scenario import Scenario
from auslun_core.supervision.run import MissionResult, MissionRun


class Router(Protocol):
    """A MAVLink router between the vehicle and the GCS (e.g.
    :class:`~auslun_core.drivers.vehicle_sim.mavproxy.MavproxyRouter`)."""

    @property
    def vehicle_port(self) -> int: ...  # the vehicle sends to udpout:127.0.0.1:vehicle_port

    @property
    def gcs_ports(self) -> tuple[int, ...]: ...  # the GCS listens on udpin:127.0.0.1:gcs_ports[0]


#: the systems of the simulated vehicle, whose messages the link counts
VEHICLE_SYSIDS = frozenset({UAV_SYSID, USV_SYSID})


def run_mavlink_mission(scenario: Scenario, seed: int, *, speed: float = 10.0, frame_rate_hz: float = 10.0,
                        wall_timeout_s: float | None = None, video: str | None = None, video_rate_hz: float = 5.0,
                        video_width_px: int = 1280, autopilot: str = "auslun", video_codec: str = "h264",
                        video_bitrate_bps: int = 2_000_000,
                        router: Callable[[], AbstractContextManager[Router]] | None = None) -> MissionResult:
    """Fly ``scenario`` over MAVLink/UDP on 127.0.0.1 until HANDOFF completes, an abort, the
    scenario's time limit, or ``wall_timeout_s`` of wall time (module docstring for ``video``).
    ``autopilot="ardupilot"``: the vehicle refuses HFOV zoom as ArduPilot does, and the GCS's pod
    zooms by RANGE through the mission pod's lens (``pod.lens``, else a pinhole zoom between its
    HFOV limits).  ``router``: a context manager factory (e.g. ``lambda: mavproxy_router(dir)``):
    the vehicle sends to the router's vehicle port and the GCS listens on its first GCS port,
    for the whole mission; the router is started first and stopped last.  The result's ``link``
    dict counts the MAVLink messages the vehicle sent and the GCS received from it, and the
    loss by sequence numbers (``mavlink``, :class:`~auslun_core.drivers.mavlink.MessageCounter`)."""
    stack = ExitStack()
    try:
        gcs_device = "udpin:127.0.0.1:0"
        if router is not None:
            r = stack.enter_context(router())  # entered first, stopped last
            gcs_device = f"udpin:127.0.0.1:{r.gcs_ports[0]}"
        sim = stack.enter_context(VehicleStack(scenario, seed))  # before the link, closed after it: publisher, server
        link = MavlinkLink(gcs_device)
    except BaseException:
        stack.close()
        raise
    counter = MessageCounter(VEHICLE_SYSIDS)
    link.add_handler(counter)
    world = sim.world
    detector: VisionDetector | None = None
    source: StreamSource | None = None
    limit = wall_timeout_s if wall_timeout_s is not None else 2.0 * scenario.duration_s / speed + 30.0
    poll_s = 0.25 / (frame_rate_hz * speed)
    try:
        if video is not None:
            send_uri = loopback_video_uri("udp" if video == "auto" else video)
            sim.serve_video(send_uri, rate_hz=video_rate_hz, width_px=video_width_px, codec=video_codec,
                            bitrate_bps=video_bitrate_bps)
            assert sim.renderer is not None and sim.sender is not None
            templates: dict[Identity, Any] = {k: v for k, v in sim.renderer.templates().items()
                                              if k is not Identity.OTHER}
        vehicle_port = link.local_port if router is None else r.vehicle_port
        vehicle = sim.connect(f"udpout:127.0.0.1:{vehicle_port}", speed=speed,
                              autopilot=autopilot)  # onboard detections without video
        vehicle.start()
        if video is not None:
            assert sim.sender is not None
            uri = sim.sender.address
            if video == "auto":
                info = request_video_stream(link, timeout_s=10.0)
                if info is None:
                    raise RuntimeError("the camera did not answer the VIDEO_STREAM_INFORMATION request")
                uri = info.receiver_uri()
            source = stack.enter_context(StreamSource(uri, codec=video_codec, clock=lambda: link.clock_s).start())
            detector = stack.enter_context(VisionDetector(source, templates).start())
        zoom = scenario.mission.pod.zoom
        # the simulated ArduPilot sends the SIYI multiplier in tenths: the GCS's lens knows that resolution
        step = 0.1 if autopilot == "ardupilot" else 0.0
        lens = scenario.mission.pod.lens or pinhole_lens("mission pod", zoom.hfov_max_rad, zoom.hfov_min_rad,
                                                         zoom_step=step)
        drivers = mavlink_driver_set(link, detector, lens=lens)  # None: the camera's onboard detections
        pose, pod = drivers.pose, drivers.pod
        if not link.wait(lambda: pose.has_pose and pod.has_feedback and pod.configured  # type: ignore[attr-defined]
                         and link.usv is not None, 10.0):
            raise RuntimeError("the simulated MAVLink vehicle did not come up")
        mission = MissionRun(drivers, supervisor_for(scenario), duration_s=scenario.duration_s, truth=world,
                             real_link=True, scenario=scenario.name, seed=seed)
        wall0 = time.monotonic()
        while time.monotonic() - wall0 < limit and not mission.done:
            time.sleep(poll_s)
            mission.poll()
        wall_s = time.monotonic() - wall0
    finally:
        sim.close_vehicle()
        _drain(counter)
        link.close()
        stack.close()  # the detector, the source, the stack's publisher and sender, then the router
    res = mission.result()
    res.link = _link_figures(wall_s, mission, detector, sim.publisher, source, sim.sender)
    res.link["mavlink"] = {"sent": vehicle.messages_sent, **counter.as_dict()}
    return res


def _drain(counter: MessageCounter, quiet_s: float = 0.2, timeout_s: float = 2.0) -> None:
    """Wait (at most ``timeout_s``) until the link has received nothing more for ``quiet_s``:
    what the vehicle sent before it closed is counted (in flight, or in a router)."""
    deadline = time.monotonic() + timeout_s
    n, since = counter.received, time.monotonic()
    while time.monotonic() < deadline:
        time.sleep(0.02)
        if counter.received != n:
            n, since = counter.received, time.monotonic()
        elif time.monotonic() - since >= quiet_s:
            return


def _free_udp_port_pair() -> int:
    """An even UDP port on 127.0.0.1 whose next port is free too (RTP and its RTCP)."""
    for _ in range(50):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as a:
            a.bind(("127.0.0.1", 0))
            port = int(a.getsockname()[1]) & ~1
        try:
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as a, \
                    socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as b:
                a.bind(("127.0.0.1", port))
                b.bind(("127.0.0.1", port + 1))
        except OSError:
            continue
        return port
    raise OSError("no free pair of UDP ports on 127.0.0.1")


def loopback_video_uri(video: str) -> str:
    """A loopback address for a transport name (``udp``, ``rtp``, ``rtsp``) with free ports; a
    URI is returned as it is.

    Raises:
        ValueError: neither a transport name nor a stream URI.
    """
    if video == "udp":
        return f"udp://127.0.0.1:{_free_udp_port_pair()}"
    if video == "rtp":
        return f"rtp://127.0.0.1:{_free_udp_port_pair()}"
    if video == "rtsp":
        return "rtsp://127.0.0.1:0/main.264"
    return parse_stream_uri(video, allow_any_port=True).text


def _link_figures(wall_s: float, mission: MissionRun, detector: VisionDetector | None,
                  publisher: VideoPublisher | None, source: StreamSource | None = None,
                  sender: StreamSender | None = None) -> dict[str, Any]:
    out: dict[str, Any] = {"wall_s": wall_s, "frames": mission.frames, "detections": "video" if detector else "onboard"}
    if detector is not None:
        st = detector.stats()
        out.update(detector_fps=st.fps, frames_processed=st.frames_processed, dropped_frames=st.dropped_frames,
                   full_ms_mean=st.full_ms_mean, roi_ms_mean=st.roi_ms_mean, full_searches=st.full_searches,
                   roi_searches=st.roi_searches)
    if publisher is not None:
        out.update(render_ms_mean=publisher.render_ms_mean, frames_skipped_by_renderer=publisher.frames_skipped)
    if source is not None:
        out["video"] = source.status()
    if sender is not None:
        out.update(encode_ms_mean=sender.encode_ms_mean, video_bytes_sent=sender.bytes_sent,
                   video_uri=sender.address)
    return out

"""The simulated vehicle with its rendered camera video, wired once: the world, the camera
renderer, the H.264 stream sender and the publisher, and the MAVLink vehicle.

Used by ``auslun sim-vehicle`` (a vehicle for a GCS to connect to) and by the loopback
mission (:mod:`auslun_core.drivers.vehicle_sim.loopback`).  Built in three steps, so that
each can fail on its own input::

    stack = VehicleStack(scenario, seed)                  # the world (generator seed)
    info = stack.serve_video("udp://127.0.0.1:5600")      # optional: renderer, sender, publisher
    vehicle = stack.connect("udpout:127.0.0.1:14550")     # the SimulatedVehicle (not started)
    stack.start()
    ...
    stack.close()                                         # vehicle, publisher, sender

Seeds: the world draws from ``default_rng(seed)``, the renderer from ``[seed, 2]`` and the
rendering noise of the published frames from ``[seed, 3]``.
"""

from __future__ import annotations

import numpy as np

from auslun_core.drivers.mavlink.signing import MavlinkSigning
from auslun_core.drivers.vehicle_sim.mavlink_vehicle import SimulatedVehicle
from auslun_core.drivers.vehicle_sim.render import FrameRenderer, RenderParams
from auslun_core.drivers.vehicle_sim.video_source import VideoPublisher
from auslun_core.drivers.video.advert import VideoStreamInfo
from auslun_core.drivers.video.sender import StreamSender
from auslun_core.sim.scenario import Scenario
from auslun_core.sim.world import World, WorldParams

#: The camera's default frame width (px) and frame rate (frames per simulated s).
DEFAULT_VIDEO_WIDTH_PX = 1280
DEFAULT_VIDEO_RATE_HZ = 5.0


def camera_renderer(scenario: Scenario, seed: int, width_px: int = DEFAULT_VIDEO_WIDTH_PX) -> FrameRenderer:
    """The renderer of the vehicle's camera in a seeded run: ``width_px`` wide, the height from
    the pod's aspect ratio (even, at least 64 px); its sprites are the templates an operator uploads."""
    height_px = max(64, 2 * round(width_px / scenario.mission.pod.aspect_ratio / 2))  # even: 4:2:0 video
    return FrameRenderer(RenderParams(width_px=width_px, height_px=height_px), rng=np.random.default_rng([seed, 2]))


class VehicleStack:
    """A simulated vehicle and, optionally, its camera video (see the module docstring).

    Args:
        scenario: the scenario the world is built from.
        seed: the run's seed.
        renderer: the camera renderer, if already made (e.g. to write its templates first);
            :meth:`serve_video` makes one with :func:`camera_renderer` otherwise.

    Attributes: ``world``, ``renderer``, ``sender``, ``publisher``, ``video_info`` and
    ``vehicle``, None until the step that makes them (and still set after :meth:`close`).
    """

    def __init__(self, scenario: Scenario, seed: int, *, renderer: FrameRenderer | None = None) -> None:
        self.scenario = scenario
        self.seed = seed
        self.world = World(scenario, WorldParams(), np.random.default_rng(seed))
        self.renderer = renderer
        self.sender: StreamSender | None = None
        self.publisher: VideoPublisher | None = None
        self.video_info: VideoStreamInfo | None = None
        self.vehicle: SimulatedVehicle | None = None
        self._vehicle_closed = self._video_closed = False

    def serve_video(self, uri: str = "udp://127.0.0.1:5600", *, rate_hz: float = DEFAULT_VIDEO_RATE_HZ,
                    width_px: int = DEFAULT_VIDEO_WIDTH_PX, codec: str = "h264", bitrate_bps: int = 2_000_000,
                    sdp_path: str | None = None) -> VideoStreamInfo:
        """Render the camera at ``rate_hz`` frames per simulated second and send it as H.264 (or
        H.265) to ``uri`` (``udp://`` MPEG-TS, ``rtp://`` with an SDP at ``sdp_path``, or
        ``rtsp://``); returns what the camera advertises.  ``width_px`` is used only when no
        renderer was given.  :class:`OSError` if the output cannot be opened,
        :class:`ValueError` on a bad address (nothing is left open)."""
        if self.sender is not None:
            raise RuntimeError("serve_video: the video is already served")
        if self.renderer is None:
            self.renderer = camera_renderer(self.scenario, self.seed, width_px)
        params = self.renderer.params
        sender = StreamSender(uri, params.width_px, params.height_px, codec=codec, rate_hz=rate_hz,
                              bitrate_bps=bitrate_bps, sdp_path=sdp_path).start()
        try:
            publisher = VideoPublisher(sender.publish, self.renderer, np.random.default_rng([self.seed, 3]),
                                       frame_rate_hz=rate_hz)
        except BaseException:
            sender.close()
            raise
        self.sender, self.publisher = sender, publisher
        self.video_info = sender.advert()
        return self.video_info

    def connect(self, device: str, *, speed: float = 1.0, onboard_detections: bool | None = None,
                autopilot: str = "auslun", signing: MavlinkSigning | None = None) -> SimulatedVehicle:
        """The vehicle on the MAVLink connection string ``device`` (not started), feeding the
        video publisher if there is one.  ``onboard_detections`` (the simulated detector's
        output over MAVLink) defaults to on without video and off with it; ``autopilot`` picks
        the vehicle's behaviour (``auslun`` or ``ardupilot``, see
        :class:`~auslun_core.drivers.vehicle_sim.mavlink_vehicle.SimulatedVehicle`); with
        ``signing`` it signs and refuses what is not signed with its key."""
        if self.vehicle is not None:
            raise RuntimeError("connect: the vehicle is already connected")
        onboard = self.video_info is None if onboard_detections is None else onboard_detections
        self.vehicle = SimulatedVehicle(self.world, device, speed=speed, onboard_detections=onboard,
                                        on_frame=self.publisher, video=self.video_info, autopilot=autopilot,
                                        signing=signing)
        return self.vehicle

    def start(self) -> VehicleStack:
        """Start the vehicle's thread (after :meth:`connect`)."""
        if self.vehicle is None:
            raise RuntimeError("start: connect the vehicle first")
        self.vehicle.start()
        return self

    def close_vehicle(self) -> None:
        """Stop and close the vehicle only (the video keeps serving until :meth:`close`)."""
        if self.vehicle is not None and not self._vehicle_closed:
            self._vehicle_closed = True
            self.vehicle.close()

    def close(self) -> None:
        """Close the vehicle, then the publisher, then the video sender; safe to call twice.
        The attributes stay set (their figures can be read after closing)."""
        self.close_vehicle()
        if self._video_closed:
            return
        self._video_closed = True
        if self.publisher is not None:
            self.publisher.close()
        if self.sender is not None:
            self.sender.close()

    def __enter__(self) -> VehicleStack:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

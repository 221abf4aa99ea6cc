"""Rendered camera video of a simulated :class:`~auslun_core.sim.world.World`.

:func:`world_scene` turns the world's state after a tick into what
:class:`~auslun_core.drivers.vehicle_sim.render.FrameRenderer` draws: the camera pose (the stabilised pod's
true line of sight, with the gimbal angles relative to the jittering body exactly as the world
computes them, the true HFOV, the UAV position and attitude) and the vessels at their true
positions and lengths (the target as sprite ``target``, the USV as ``usv``, the traffic
alternately as ``other`` and ``other_b``).

:class:`VideoPublisher` is a callable for ``SimulatedVehicle(on_frame=...)``: at ``frame_rate_hz``
of simulated time it takes the scene (cheap, in the vehicle thread) and renders it and publishes
it with its :class:`~auslun_core.drivers.video.codec.FrameStamp` (the world time, the pod's angles
and HFOV) to a :class:`~auslun_core.drivers.video.sender.StreamSender`, whose encoder writes the
stamp into the stream.
Rendering a 1280x720 frame takes tens of milliseconds, so by default it happens in the
publisher's own thread (``background=True``): a scene taken while the previous one is still
being drawn replaces any scene not yet drawn (``frames_skipped``), and the vehicle keeps its
tick rate.  With ``background=False`` it renders in the caller's thread, every scene, in order
(deterministic for a given seed).  Every random draw uses the generator passed in.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from auslun_core.drivers.vehicle_sim.render import FrameRenderer, PodPose, RenderVessel
from auslun_core.drivers.video.codec import FrameStamp
from auslun_core.frames import R_L_B
from auslun_core.sim.world import TARGET_INDEX, USV_INDEX, World

log = logging.getLogger(__name__)

#: Sprites of the traffic vessels, in turn by traffic index.
TRAFFIC_SPRITES = ("other", "other_b")


@dataclass(frozen=True)
class CameraScene:
    """One frame to draw: its time on the vehicle clock, the camera pose and the vessels."""

    t_s: float
    pose: PodPose
    vessels: tuple[RenderVessel, ...]


def camera_pose(world: World) -> PodPose:
    """The camera pose of the world's current frame (see the module docstring).

    The world keeps the pod's line of sight at the commanded angles relative to the nominal
    body (heading ``params.uav_heading_rad``, level); the gimbal angles relative to the actual
    body are recomputed here as in ``World._sense``, so the rendered image agrees with the
    world's own projection (and its statistical detections).
    """
    p = world.params
    pitch, yaw, hfov = world.pod_true
    roll, pitch_b, yaw_b = world.uav_attitude_rad
    R_LB = R_L_B(roll, pitch_b, yaw_b)
    yaw_l = p.uav_heading_rad + yaw
    cp = math.cos(pitch)
    los_L = np.array([math.cos(yaw_l) * cp, math.sin(yaw_l) * cp, -math.sin(pitch)])
    bx, by, bz = R_LB.T @ los_L
    horiz = math.hypot(bx, by)
    pitch_g = math.atan2(-bz, horiz)
    yaw_g = math.atan2(by, bx) if horiz > 1e-2 else yaw - (yaw_b - p.uav_heading_rad)
    pos = world.uav_position_m
    return PodPose(pitch_down_rad=pitch_g, yaw_left_rad=yaw_g, hfov_rad=hfov,
                   uav_position_m=(float(pos[0]), float(pos[1]), float(pos[2])), attitude_rad=(roll, pitch_b, yaw_b))


def world_vessels(world: World) -> tuple[RenderVessel, ...]:
    """Target, USV and traffic at their true positions (on the water) and lengths."""
    pos: NDArray[np.float64] = world.vessel_positions_m
    lengths = [world.params.target_length_m, world.params.usv_length_m] + [v.length_m for v in world.scenario.traffic]
    out = []
    for i in range(len(pos)):
        if i == TARGET_INDEX:
            sprite = "target"
        elif i == USV_INDEX:
            sprite = "usv"
        else:
            sprite = TRAFFIC_SPRITES[(i - 2) % len(TRAFFIC_SPRITES)]
        out.append(RenderVessel((float(pos[i, 0]), float(pos[i, 1]), 0.0), float(lengths[i]), sprite))
    return tuple(out)


def world_scene(world: World) -> CameraScene:
    """The scene of the world's current frame."""
    return CameraScene(world.t_s, camera_pose(world), world_vessels(world))


class VideoPublisher:
    """Renders the world at ``frame_rate_hz`` (simulated time) and publishes the frames.

    Args:
        publish: where frames go, ``publish(t_s, frame_bgr, stamp)`` (e.g.
            :meth:`StreamSender.publish`).
        renderer: the frame renderer (its sprites are the detector's templates).
        rng: the generator of the rendering noise.
        frame_rate_hz: frames per simulated second (> 0; at most the vehicle's tick rate).
        background: render in the publisher's thread (module docstring); call :meth:`close`.
    """

    def __init__(self, publish: Callable[[float, Any, FrameStamp], object], renderer: FrameRenderer,
                 rng: np.random.Generator, *, frame_rate_hz: float = 5.0, background: bool = True) -> None:
        if not (math.isfinite(frame_rate_hz) and frame_rate_hz > 0):
            raise ValueError(f"frame_rate_hz: must be > 0, got {frame_rate_hz!r}")
        self._publish = publish
        self.renderer = renderer
        self._rng = rng
        self.period_s = 1.0 / frame_rate_hz
        self.background = background
        self._next_t: float | None = None
        self.frames_rendered = 0
        self.frames_skipped = 0
        self.render_s_total = 0.0
        self._cond = threading.Condition()
        self._pending: CameraScene | None = None
        self._stop = False
        self._thread: threading.Thread | None = None
        if background:
            self._thread = threading.Thread(target=self._run, name="video-render", daemon=True)
            self._thread.start()

    @property
    def render_ms_mean(self) -> float:
        """Mean wall time to render one frame (ms; 0 before any)."""
        return 1e3 * self.render_s_total / self.frames_rendered if self.frames_rendered else 0.0

    def __call__(self, world: World) -> None:
        """The ``on_frame`` hook: take a scene when a frame is due."""
        t = world.t_s
        if self._next_t is not None and t < self._next_t - 1e-6:
            return
        self._next_t = t + self.period_s if self._next_t is None or t > self._next_t + self.period_s \
            else self._next_t + self.period_s
        scene = world_scene(world)
        if self._thread is None:
            self._draw(scene)
            return
        with self._cond:
            if self._pending is not None:
                self.frames_skipped += 1
            self._pending = scene
            self._cond.notify()

    def render(self, scene: CameraScene) -> Any:
        """Draw one scene (uses the generator)."""
        return self.renderer.render(scene.pose, scene.vessels, self._rng)

    def close(self) -> None:
        """Stop the render thread (a scene still pending is dropped)."""
        with self._cond:
            self._stop = True
            self._cond.notify()
        if self._thread is not None and self._thread.is_alive():
            self._thread.join(timeout=5.0)

    def __enter__(self) -> VideoPublisher:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _draw(self, scene: CameraScene) -> None:
        t0 = time.perf_counter()
        frame = self.render(scene)
        self.render_s_total += time.perf_counter() - t0
        stamp = FrameStamp(self.frames_rendered, scene.t_s, scene.pose.pitch_down_rad, scene.pose.yaw_left_rad,
                           scene.pose.hfov_rad)
        self.frames_rendered += 1
        self._publish(scene.t_s, frame, stamp)

    def _run(self) -> None:
        while True:
            with self._cond:
                while self._pending is None and not self._stop:
                    self._cond.wait(0.5)
                if self._stop:
                    return
                scene, self._pending = self._pending, None
            assert scene is not None
            try:
                self._draw(scene)
            except Exception:
                log.exception("rendering the frame at t=%.2f s failed", scene.t_s)


__all__ = ["TRAFFIC_SPRITES", "CameraScene", "VideoPublisher", "camera_pose", "world_scene", "world_vessels"]

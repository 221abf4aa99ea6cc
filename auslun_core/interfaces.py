"""Driver protocols: the small interfaces the core is driven through, and :class:`DriverSet`.

They belong to the core (the core defines the ports, the shells in :mod:`auslun_core.drivers`
implement them), so that the pure core never imports a shell.

Each driver stamps what it returns with the time it was observed (seconds, the driver's
clock: simulated time in the simulator, the UAV autopilot's time on MAVLink; monotone).  The
core never reads a clock.  Units: radians, metres, seconds, local ENU; pod angles relative to
the UAV body, pitch down / yaw left positive.  Methods may be called once per tick, in any
order.  Implementations: :mod:`auslun_core.sim.drivers` (the simulated world) and
:mod:`auslun_core.drivers.mavlink` (a MAVLink 2 link); ``tests/contracts/drivers.py`` is
the contract both pass.

Pure: imports only the core (``observation``, ``types``) and numpy.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from auslun_core.observation import Detection, Observation, PodCommand, PodFeedback, UsvCommand
from auslun_core.types import FloatArray


class PodDriver(Protocol):
    """Pitch-yaw-zoom pod."""

    def command(self, cmd: PodCommand) -> None:
        """Set pitch, yaw, HFOV (rad), the largest rate to get there (rad/s) and the laser switch.

        Raises:
            ValueError: a command field that is not finite, or an HFOV that is not > 0.
        """

    def feedback(self) -> tuple[float, PodFeedback]:
        """(time, measured body-relative angles, HFOV and the chi flags)."""
        ...

    # Optional: ``feedback_at(t_s) -> (time, PodFeedback)`` with the angles and HFOV at the
    # driver-clock time ``t_s``.  :meth:`DriverSet.observe` uses it, when a pod has it, to pair a
    # camera frame that arrives late (video) with the pod's pointing when it was taken.


class LaserDriver(Protocol):
    """Laser rangefinder along the optical axis."""

    def latest(self) -> tuple[float, float] | None:
        """(time, range in m) of a return that arrived since the last call; None if none."""
        ...


class DatalinkDriver(Protocol):
    """Datalink to the cooperative USV."""

    def range_to_usv(self) -> tuple[float, float] | None:
        """(time, range in m) of a range report since the last call (quantized); None if none."""
        ...

    def send_navigation(self, cmd: UsvCommand) -> None:
        """Send the target-relative vector and heading to the USV."""

    def lidar_acquired(self) -> bool:
        """The USV reports close-range LiDAR acquisition of the target."""
        ...


class DetectorDriver(Protocol):
    """Vessel detector on the pod's camera frames."""

    def detections(self) -> tuple[float, tuple[Detection, ...]]:
        """(frame time, detections of the latest frame)."""
        ...


class PoseDriver(Protocol):
    """UAV pose from VIO."""

    def pose(self) -> tuple[float, FloatArray, tuple[float, float, float]]:
        """(time, position in L (m), (roll, pitch, yaw) rad)."""
        ...

    def link_ok(self) -> bool:
        """The UAV link is alive (heartbeats within their timeout)."""
        ...


@dataclass
class DriverSet:
    """The five drivers of one link (simulated or MAVLink), and one tick's exchange with them.

    :meth:`observe` builds one :class:`~auslun_core.observation.Observation` stamped with the
    detector's frame time (the pod read at that time when it can, see :class:`PodDriver`);
    :meth:`apply` sends one tick's commands.  Built by :func:`auslun_core.sim.drivers.sim_driver_set`
    and :func:`auslun_core.drivers.mavlink.mavlink_driver_set`.
    """

    pod: PodDriver
    laser: LaserDriver
    datalink: DatalinkDriver
    detector: DetectorDriver
    pose: PoseDriver

    def observe(self) -> Observation:
        """One observation from the latest driver outputs, stamped with the frame time;
        ``clock_s`` is the later of the frame time and the pod feedback's time."""
        t_frame, dets = self.detector.detections()
        _, pos, att = self.pose.pose()
        at = getattr(self.pod, "feedback_at", None)  # a pod that keeps history: the angles at the frame time
        t_pod, fb = at(t_frame) if callable(at) else self.pod.feedback()
        laser = self.laser.latest()
        dl = self.datalink.range_to_usv()
        return Observation(
            t_s=t_frame,
            uav_position_m=np.asarray(pos, dtype=float),
            uav_attitude_rad=att,
            pod=fb,
            detections=dets,
            laser_range_m=None if laser is None else laser[1],
            datalink_range_m=None if dl is None else dl[1],
            usv_lidar_acquired=self.datalink.lidar_acquired(),
            link_ok=self.pose.link_ok(),
            pod_fault=getattr(self.pod, "fault", None),  # a pod that can tell (MAVLink: another controller)
            clock_s=max(t_frame, t_pod),
        )

    def apply(self, pod: PodCommand, usv: UsvCommand | None) -> None:
        """Send one tick's commands: the pod command, and the USV command when there is one."""
        self.pod.command(pod)
        if usv is not None:
            self.datalink.send_navigation(usv)


__all__ = ["DatalinkDriver", "DetectorDriver", "DriverSet", "LaserDriver", "PodDriver", "PoseDriver",
           "PodFeedback"]

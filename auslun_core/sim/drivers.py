"""Drivers over the simulated world (:class:`auslun_core.sim.world.World`).

Each driver reads the world's latest outputs and stamps them with ``world.t_s`` (simulated
time); the laser and datalink drivers return each arrival once.  Commands go to the world and
take effect from its next ``advance``.
"""

from __future__ import annotations

from auslun_core.interfaces import DriverSet
from auslun_core.observation import Detection, PodCommand, PodFeedback, UsvCommand
from auslun_core.sim.world import Arrival, World
from auslun_core.types import FloatArray


class SimPod:
    """Pod of the simulated world."""

    def __init__(self, world: World) -> None:
        self._world = world

    def command(self, cmd: PodCommand) -> None:
        self._world.command_pod(cmd)

    def feedback(self) -> tuple[float, PodFeedback]:
        return self._world.t_s, self._world.pod_feedback


class _OncePerArrival:
    """Returns the world's latest arrival if it has not been returned yet."""

    def __init__(self) -> None:
        self._seen = 0

    def take(self, arrival: Arrival | None) -> tuple[float, float] | None:
        if arrival is None or arrival.seq == self._seen:
            return None
        self._seen = arrival.seq
        return arrival.t_s, arrival.range_m


class SimLaser:
    """Laser rangefinder of the simulated world."""

    def __init__(self, world: World) -> None:
        self._world = world
        self._once = _OncePerArrival()

    def latest(self) -> tuple[float, float] | None:
        return self._once.take(self._world.laser_arrival)


class SimDatalink:
    """Datalink to the simulated USV."""

    def __init__(self, world: World) -> None:
        self._world = world
        self._once = _OncePerArrival()

    def range_to_usv(self) -> tuple[float, float] | None:
        return self._once.take(self._world.datalink_arrival)

    def send_navigation(self, cmd: UsvCommand) -> None:
        self._world.send_navigation(cmd)

    def lidar_acquired(self) -> bool:
        return self._world.usv_lidar_acquired


class SimDetector:
    """Detector on the simulated camera frames (one frame per world tick)."""

    def __init__(self, world: World) -> None:
        self._world = world

    def detections(self) -> tuple[float, tuple[Detection, ...]]:
        return self._world.t_s, self._world.detections


class SimPose:
    """VIO pose of the simulated UAV; the simulated link is always up."""

    def __init__(self, world: World) -> None:
        self._world = world

    def pose(self) -> tuple[float, FloatArray, tuple[float, float, float]]:
        w = self._world
        return w.t_s, w.uav_position_m, w.uav_attitude_rad

    def link_ok(self) -> bool:
        return True


def sim_driver_set(world: World) -> DriverSet:
    """The five drivers over one world."""
    return DriverSet(pod=SimPod(world), laser=SimLaser(world), datalink=SimDatalink(world),
                     detector=SimDetector(world), pose=SimPose(world))


__all__ = ["SimDatalink", "SimDetector", "SimLaser", "SimPod", "SimPose", "sim_driver_set"]

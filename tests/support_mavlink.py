"""A simulated vehicle on loopback and our MAVLink drivers connected to it, for the MAVLink tests."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np

from auslun_core.drivers.mavlink import LinkParams, MavlinkLink, mavlink_driver_set
from auslun_core.drivers.vehicle_sim import SimulatedVehicle
from auslun_core.estimation.model import NoiseParams
from auslun_core.interfaces import DriverSet
from auslun_core.lens import LensModel
from auslun_core.sim.scenario import load_scenario
from auslun_core.sim.world import World, WorldParams

SPEED = 10.0  # simulated seconds per wall second
QUIET = NoiseParams(range_sigma_m=1e-9, azimuth_sigma_rad=1e-9, elevation_sigma_rad=1e-9)
#: a world without noise, jitter, random faults or false alarms
STILL: dict[str, Any] = {"noise": QUIET, "uav_position_jitter_m": 0.0, "uav_attitude_jitter_rad": 0.0,
                         "random_faults": (), "false_alarm_prob": 0.0}


def sim_world(seed: int = 7, params: WorldParams | None = None, **scenario_changes: object) -> World:
    """The Yas scenario's world (``scenario_changes`` replace scenario fields)."""
    rng = np.random.default_rng(seed)
    sc = load_scenario("yas", rng)
    if scenario_changes:
        sc = dataclasses.replace(sc, **scenario_changes)  # type: ignore[arg-type]
    return World(sc, params if params is not None else WorldParams(), rng)


@contextmanager
def connected(world: World, link_params: LinkParams | None = None, speed: float = SPEED, lens: LensModel | None = None,
              **vehicle_kw: object) -> Iterator[tuple[MavlinkLink, SimulatedVehicle, DriverSet]]:
    """A simulated vehicle of ``world`` and our link and drivers, ready (pose, pod, USV heard)."""
    link = MavlinkLink("udpin:127.0.0.1:0", link_params)
    vehicle = None
    try:
        vehicle = SimulatedVehicle(world, f"udpout:127.0.0.1:{link.local_port}", speed=speed,
                                   **vehicle_kw)  # type: ignore[arg-type]
        vehicle.start()
        d = mavlink_driver_set(link, lens=lens)  # detections too over the wire (the camera's onboard detections)
        pod, pose = d.pod, d.pose
        ready = link.wait(lambda: (pose.has_pose and pod.has_feedback and pod.configured  # type: ignore[attr-defined]
                                   and link.usv is not None), 5.0)
        assert ready, f"vehicle not ready: components {sorted(link.components)}"
        yield link, vehicle, d
    finally:
        if vehicle is not None:
            vehicle.close()
        link.close()

"""A mission flown over real MAVLink: the simulated vehicle on one UDP endpoint, the MAVLink
driver set and the supervisor on the other, both on loopback (``auslun simulate --link
mavlink``).

The GCS side is a :class:`~auslun_core.link_mission.LinkMission`: the supervisor steps on every
new frame time the drivers report (the vehicle's clock), so the same supervisor runs here as in
the in-process simulator and the server.  Detections are the camera's onboard detections, sent
over MAVLink like everything else.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict

import numpy as np

from ..drivers.mavlink import MavlinkLink, mavlink_driver_set
from ..link_mission import LinkMission, counters
from .mavlink_vehicle import SimulatedVehicle
from .mission import MissionResult, supervisor_for
from .scenario import Scenario
from .world import World, WorldParams


def run_mavlink_mission(scenario: Scenario, seed: int, *, speed: float = 10.0, frame_rate_hz: float = 10.0,
                        wall_timeout_s: float | None = None) -> MissionResult:
    """Fly ``scenario`` over MAVLink/UDP on 127.0.0.1 until HANDOFF completes, an abort, the
    scenario's time limit, or ``wall_timeout_s`` of wall time."""
    world = World(scenario, WorldParams(), np.random.default_rng(seed))
    link = MavlinkLink("udpin:127.0.0.1:0")
    vehicle = SimulatedVehicle(world, f"udpout:127.0.0.1:{link.local_port}", speed=speed)
    min_dist = math.inf
    limit = wall_timeout_s if wall_timeout_s is not None else 2.0 * scenario.duration_s / speed + 30.0
    poll_s = 0.25 / (frame_rate_hz * speed)
    try:
        vehicle.start()
        drivers = mavlink_driver_set(link)  # detections: the camera's onboard detections, over the wire
        pose, pod = drivers.pose, drivers.pod
        if not link.wait(lambda: pose.has_pose and pod.has_feedback and pod.configured  # type: ignore[attr-defined]
                         and link.usv is not None, 10.0):
            raise RuntimeError("the simulated MAVLink vehicle did not come up")
        mission = LinkMission(drivers, supervisor_for(scenario), duration_s=scenario.duration_s)
        wall0 = time.monotonic()
        while time.monotonic() - wall0 < limit and not mission.done:
            time.sleep(poll_s)
            if mission.poll() is not None:
                min_dist = min(min_dist, world.distance_usv_target_m)
    finally:
        vehicle.close()
        link.close()
    sup = mission.supervisor
    outcome = mission.outcome
    tgt = sup.target_estimate
    err = None
    if tgt is not None and tgt.valid:
        err = float(np.hypot(*(tgt.x[:2] - np.asarray(world.target_position_m)[:2])))
    return MissionResult(
        scenario=scenario.name, seed=seed, outcome=outcome, time_to_handoff_s=mission.handoff_t, target_error_m=err,
        min_usv_target_distance_m=float(min_dist), modes=mission.modes,
        recoveries=[asdict(r) for r in sup.recoveries],
        estimator={"target": counters(sup.target.counters), "usv": counters(sup.usv.counters)},
        events=mission.events, sim_time_s=world.t_s,
    )

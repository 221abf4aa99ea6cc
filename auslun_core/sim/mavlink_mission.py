"""A mission flown over real MAVLink: the simulated vehicle on one UDP endpoint, the MAVLink
driver set and the supervisor on the other, both on loopback (``auslun simulate --link
mavlink``).

The GCS side steps the supervisor on every new frame time the drivers report (the vehicle's
clock), so the same supervisor runs here as in the in-process simulator and the server.
Detections come from the vehicle's detector hook (the OpenCV detector is a separate driver).
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from ..drivers.mavlink import MavlinkLink, mavlink_driver_set
from ..supervisor import TERMINAL_MODES, Mode, OperatorCommand
from .mavlink_vehicle import SimulatedVehicle
from .mission import MissionResult, _counters, supervisor_for
from .scenario import Scenario
from .world import World, WorldParams


def run_mavlink_mission(scenario: Scenario, seed: int, *, speed: float = 10.0, frame_rate_hz: float = 10.0,
                        wall_timeout_s: float | None = None) -> MissionResult:
    """Fly ``scenario`` over MAVLink/UDP on 127.0.0.1 until HANDOFF completes, an abort, the
    scenario's time limit, or ``wall_timeout_s`` of wall time."""
    world = World(scenario, WorldParams(), np.random.default_rng(seed))
    link = MavlinkLink("udpin:127.0.0.1:0")
    vehicle = SimulatedVehicle(world, f"udpout:127.0.0.1:{link.local_port}", speed=speed)
    sup = supervisor_for(scenario)
    events: list[dict[str, Any]] = []
    modes: list[dict[str, Any]] = [{"t": 0.0, "mode": sup.mode.value, "reason": "initial"}]
    handoff_t: float | None = None
    min_dist = math.inf
    limit = wall_timeout_s if wall_timeout_s is not None else 2.0 * scenario.duration_s / speed + 30.0
    poll_s = 0.25 / (frame_rate_hz * speed)
    try:
        vehicle.start()
        drivers = mavlink_driver_set(link, vehicle.detector())
        pose, pod = drivers.pose, drivers.pod
        if not link.wait(lambda: pose.has_pose and pod.has_feedback and pod.configured  # type: ignore[attr-defined]
                         and link.usv is not None, 10.0):
            raise RuntimeError("the simulated MAVLink vehicle did not come up")
        pending: tuple[OperatorCommand, ...] = (OperatorCommand("start"),)
        wall0 = time.monotonic()
        last_t = -math.inf
        while time.monotonic() - wall0 < limit:
            time.sleep(poll_s)
            obs = drivers.observe()
            if obs.t_s <= last_t:  # no new frame yet
                continue
            last_t = obs.t_s
            actions = sup.step(obs, pending)
            pending = ()
            drivers.apply(actions.pod, actions.usv)
            for ev in actions.events:
                events.append({"t": ev.t_s, "kind": ev.kind, "reason": ev.reason, **ev.data})
                if ev.kind == "mode":
                    modes.append({"t": ev.t_s, "mode": ev.data["to"], "reason": ev.reason})
                    if ev.data["to"] == Mode.HANDOFF.value and handoff_t is None:
                        handoff_t = ev.t_s
            min_dist = min(min_dist, world.distance_usv_target_m)
            if sup.mode in TERMINAL_MODES or obs.t_s >= scenario.duration_s:
                break
    finally:
        vehicle.close()
        link.close()
    outcome = "handoff" if sup.mode is Mode.DONE else "aborted" if sup.mode is Mode.ABORTED else "timeout"
    tgt = sup.target_estimate
    err = None
    if tgt is not None and tgt.valid:
        err = float(np.hypot(*(tgt.x[:2] - np.asarray(world.target_position_m)[:2])))
    return MissionResult(
        scenario=scenario.name, seed=seed, outcome=outcome, time_to_handoff_s=handoff_t, target_error_m=err,
        min_usv_target_distance_m=float(min_dist), modes=modes,
        recoveries=[{"t_start": r.t_start, "t_end": r.t_end, "kind": r.kind, "success": r.success}
                    for r in sup.recoveries],
        estimator={"target": _counters(sup.target.counters), "usv": _counters(sup.usv.counters)},
        events=events, sim_time_s=world.t_s,
    )

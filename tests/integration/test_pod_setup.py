"""The pod's set-up asks for the gimbal's and the camera's message rates until each is answered:
a lost request is sent again, a refusal is taken (once) and the camera's FOV is then polled."""

from __future__ import annotations

import math
from typing import Any

from support import until
from support_mavlink import STILL, sim_world

from auslun_core.drivers.mavlink import MavlinkLink, mavlink, mavlink_driver_set
from auslun_core.drivers.vehicle_sim import SimulatedVehicle
from auslun_core.sim.world import WorldParams


def _interval_requests(vehicle: SimulatedVehicle, seen: list[tuple[int, int]]) -> None:
    """Record every SET_MESSAGE_INTERVAL (message id, target component) the vehicle handles."""
    handle = vehicle.commands.handle

    def spy(msg: Any) -> None:
        if msg.get_type() == "COMMAND_LONG" and msg.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            seen.append((int(msg.param1), int(msg.target_component)))
            if seen.count((int(msg.param1), int(msg.target_component))) == 1 and \
                    int(msg.param1) == mavlink.MAVLINK_MSG_ID_CAMERA_SETTINGS:
                return  # the first request for CAMERA_SETTINGS is lost on the way
        handle(msg)

    vehicle.commands.handle = spy  # type: ignore[method-assign]


def test_a_lost_interval_request_is_sent_again_and_a_refused_one_is_not() -> None:
    world = sim_world(params=WorldParams(**STILL))
    link = MavlinkLink("udpin:127.0.0.1:0")
    vehicle = SimulatedVehicle(world, f"udpout:127.0.0.1:{link.local_port}", speed=5.0,
                               refused_intervals={"CAMERA_FOV_STATUS": int(mavlink.MAV_RESULT_DENIED)})
    seen: list[tuple[int, int]] = []
    _interval_requests(vehicle, seen)
    try:
        vehicle.start()
        d = mavlink_driver_set(link)
        pod: Any = d.pod
        assert until(lambda: pod.configured and pod._camera_intervals_done, 15.0), seen
        settings, fov = mavlink.MAVLINK_MSG_ID_CAMERA_SETTINGS, mavlink.MAVLINK_MSG_ID_CAMERA_FOV_STATUS
        assert seen.count((settings, 100)) == 2  # lost once, asked again, answered
        assert seen.count((fov, 100)) == 1  # refused: not asked again
        camera = link.component_of_type(mavlink.MAV_TYPE_CAMERA)
        assert camera is not None
        assert link.interval_answer(camera, fov)[0] != mavlink.MAV_RESULT_ACCEPTED  # type: ignore[index]
        assert link.interval_answer(camera, settings)[0] == mavlink.MAV_RESULT_ACCEPTED  # type: ignore[index]
        assert until(lambda: pod.has_feedback and math.isfinite(pod.feedback()[1].hfov_rad), 5.0)
    finally:
        vehicle.close()
        link.close()

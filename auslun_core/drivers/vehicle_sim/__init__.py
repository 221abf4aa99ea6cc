"""The simulated vehicle: the seeded world behind a real MAVLink endpoint, with rendered camera video.

A shell: the other end of the GCS's drivers, for tests, ``auslun sim-vehicle`` and the loopback
mission.  It owns a socket, a thread and the wall clock; the world it runs is the pure,
seeded :class:`~auslun_core.sim.world.World`.

====================  ======================================================================
module                role
====================  ======================================================================
``mavlink_vehicle``   :class:`SimulatedVehicle`: the world loop, heartbeats and telemetry
``vehicle_commands``  :class:`VehicleCommands`: what its components do with received messages;
                      the component ids
``sprites``           procedural, seeded vessel sprites (also the operator's templates)
``render``            :class:`FrameRenderer`: camera frames of the scene (pinhole projection)
``video_source``      :class:`VideoPublisher`: the world rendered at a frame rate and published
``stack``             the vehicle with its video, wired once
``loopback``          a mission flown over MAVLink on loopback against this vehicle
====================  ======================================================================

May import the core (``auslun_core`` outside ``cli``, including :mod:`auslun_core.sim`),
:mod:`auslun_core.drivers.mavlink` (the wire names, frames and the onboard-detection format),
:mod:`auslun_core.drivers.video`, pymavlink, cv2, threading and the clock; never ``gcs_server``
or ``auslun_core.cli``.  ``stack`` and ``loopback`` are imported by their module names.
"""

import importlib
from typing import Any

# name -> submodule: loaded on first use, so that importing the renderer alone does not load
# pymavlink (the vehicle's modules) and the other way round
_EXPORTS = {
    "AUTOPILOT_COMPID": "vehicle_commands",
    "CAMERA_COMPID": "vehicle_commands",
    "COMPONENT_IDS": "vehicle_commands",
    "DISTANCE_SENSOR_MAX_CM": "mavlink_vehicle",
    "FrameRenderer": "render",
    "GIMBAL_COMPID": "vehicle_commands",
    "PodPose": "render",
    "ProjectedVessel": "render",
    "RANGEFINDER_COMPID": "vehicle_commands",
    "ReceivedNavigation": "vehicle_commands",
    "RenderParams": "render",
    "RenderVessel": "render",
    "SPRITE_IDENTITIES": "sprites",
    "CameraScene": "video_source",
    "SimulatedVehicle": "mavlink_vehicle",
    "Sprite": "sprites",
    "TRAFFIC_SPRITES": "video_source",
    "UAV_SYSID": "vehicle_commands",
    "USV_COMPID": "vehicle_commands",
    "USV_SYSID": "vehicle_commands",
    "VehicleCommands": "vehicle_commands",
    "VideoPublisher": "video_source",
    "camera_pose": "video_source",
    "default_sprites": "sprites",
    "make_sprite": "sprites",
    "world_scene": "video_source",
    "world_vessels": "video_source",
}


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{module}"), name)


__all__ = [
    "AUTOPILOT_COMPID",
    "CAMERA_COMPID",
    "COMPONENT_IDS",
    "DISTANCE_SENSOR_MAX_CM",
    "GIMBAL_COMPID",
    "RANGEFINDER_COMPID",
    "SPRITE_IDENTITIES",
    "TRAFFIC_SPRITES",
    "UAV_SYSID",
    "USV_COMPID",
    "USV_SYSID",
    "FrameRenderer",
    "PodPose",
    "ProjectedVessel",
    "ReceivedNavigation",
    "RenderParams",
    "RenderVessel",
    "CameraScene",
    "SimulatedVehicle",
    "Sprite",
    "VehicleCommands",
    "VideoPublisher",
    "camera_pose",
    "default_sprites",
    "make_sprite",
    "world_scene",
    "world_vessels",
]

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

from auslun_core.drivers.vehicle_sim.mavlink_vehicle import DISTANCE_SENSOR_MAX_CM, SimulatedVehicle
from auslun_core.drivers.vehicle_sim.render import FrameRenderer, PodPose, ProjectedVessel, RenderParams, RenderVessel
from auslun_core.drivers.vehicle_sim.sprites import SPRITE_IDENTITIES, Sprite, default_sprites, make_sprite
from auslun_core.drivers.vehicle_sim.vehicle_commands import (
    AUTOPILOT_COMPID,
    CAMERA_COMPID,
    COMPONENT_IDS,
    GIMBAL_COMPID,
    RANGEFINDER_COMPID,
    UAV_SYSID,
    USV_COMPID,
    USV_SYSID,
    ReceivedNavigation,
    VehicleCommands,
)
from auslun_core.drivers.vehicle_sim.video_source import (
    TRAFFIC_SPRITES,
    Scene,
    VideoPublisher,
    camera_pose,
    world_scene,
    world_vessels,
)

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
    "Scene",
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

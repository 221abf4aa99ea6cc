"""The GCS's 3D scene (viser): the mission, its plan and the live state, and a read-only panel.

``geometry`` (pure: the pod frustum in viser's OpenCV convention with a vertical FOV, the one
conversion; ring footprints, sweep arcs, the pod footprint, line and mesh arrays),
``mission_scene`` (:class:`MissionScene`: the viser server and its nodes), ``panel`` (the
read-only GUI: mission, mode, legend; no actions, the console is the one control surface),
``runtime_wiring`` (the runtime's state callback and the mission shown while no run is active).

May import numpy, viser, the core (camera, frames, planning, types) and, for the wiring,
:mod:`gcs_server.runtime` and :mod:`gcs_server.store`; never the app, the API routes or the
drivers.
"""

from gcs_server.scene.geometry import frustum_pose
from gcs_server.scene.mission_scene import MissionScene
from gcs_server.scene.runtime_wiring import follow_runtime

__all__ = ["MissionScene", "follow_runtime", "frustum_pose"]

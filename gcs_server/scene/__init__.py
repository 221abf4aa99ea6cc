"""The GCS's 3D scene (viser): the mission, its plan and the live state, and a control panel.

``geometry`` (pure: the pod frustum in viser's OpenCV convention with a vertical FOV, the one
conversion; ring footprints, sweep arcs, the pod footprint, line and mesh arrays),
``mission_scene`` (:class:`MissionScene`: the viser server and its nodes), ``panel`` (the GUI
controls and their hand-over to the app's event loop), ``runtime_wiring`` (the panel's
callbacks on the runtime and the runtime's state callback).

May import numpy, viser, the core (camera, frames, planning, types) and, for the wiring,
:mod:`gcs_server.runtime` and :mod:`gcs_server.store`; never the app, the API routes or the
drivers.
"""

from gcs_server.scene.geometry import frustum_pose
from gcs_server.scene.mission_scene import MissionScene
from gcs_server.scene.runtime_wiring import follow_runtime, runtime_controls

__all__ = ["MissionScene", "follow_runtime", "frustum_pose", "runtime_controls"]

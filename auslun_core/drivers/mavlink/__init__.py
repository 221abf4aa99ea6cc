"""MAVLink 2 drivers (pymavlink): the pod, laser, datalink, detector and pose Protocols over a real link.

A shell: one :class:`MavlinkLink` owns the socket and a receive thread and keeps the UAV
autopilot's clock; the drivers read the state it keeps and send through it.  The wire contract
(messages, ids, units, signs, what is requested) is ``docs/mavlink.md``.

=================  =========================================================================
module             role
=================  =========================================================================
``link``           the connection: GCS heartbeats, discovery by HEARTBEAT type, the clock,
                   the names and masks AUSLUN adds to common MAVLink
``frames``         NED/FRD <-> ENU/FLU and the gimbal signs: the only module with NED
``pod``            :class:`MavlinkPod` (Gimbal Protocol v2, camera zoom, laser switch)
``zoom``           :class:`ZoomController`: the zoom type the camera accepts, closed on its feedback
``lens``           :class:`LensModel`: a zoom lens's HFOV per multiplier, the shipped lens records
``sensors``        :class:`MavlinkLaser`, :class:`MavlinkDatalink` (the USV), :class:`MavlinkPose`
``detections``     the onboard-detection message and :class:`MavlinkDetector`
``signing``        MAVLink 2 signing: the key file, what may pass unsigned, replay protection,
                   the timestamp we sign with, the counts of what was dropped
``driverset``      :func:`mavlink_driver_set`: the five drivers over one link
``tlog``           the link's record as a .tlog (both ways, MAVProxy's format) and the GCS's
                   step records in it (:class:`~auslun_core.drivers.mavlink.tlog.TlogRecorder`)
``replay``         a recorded run re-run offline on its tlog
                   (:func:`~auslun_core.drivers.mavlink.replay.replay_run`, ``auslun replay``)
=================  =========================================================================

May import the core (``auslun_core`` outside ``cli``), :mod:`auslun_core.interfaces`,
pymavlink, threading and the clock; never ``gcs_server`` or ``auslun_core.cli``.  The frame
conversions are imported from :mod:`auslun_core.drivers.mavlink.frames` by name.
"""

from auslun_core.drivers.mavlink.detections import (
    DETECTIONS_NAME,
    MAX_DETECTIONS_PER_MESSAGE,
    MavlinkDetector,
    decode_detections,
    encode_detections,
)
from auslun_core.drivers.mavlink.driverset import NoDetector, mavlink_driver_set
from auslun_core.drivers.mavlink.link import (
    DIALECT,
    GCS_COMPID,
    GCS_SYSID,
    LASER_ON_NAME,
    POD_CHI_NAME,
    USV_LIDAR_NAME,
    USV_NAV_TYPE_MASK,
    USV_RANGE_NAME,
    Component,
    LinkParams,
    MavlinkLink,
    MessageCounter,
    mavlink,
    mavutil,
    message_name,
)
from auslun_core.drivers.mavlink.pod import MavlinkPod, MavlinkPodParams
from auslun_core.drivers.mavlink.sensors import MavlinkDatalink, MavlinkLaser, MavlinkPose
from auslun_core.drivers.mavlink.signing import MavlinkSigning, SigningKey, load_key

__all__ = [
    "DETECTIONS_NAME",
    "DIALECT",
    "GCS_COMPID",
    "GCS_SYSID",
    "LASER_ON_NAME",
    "MAX_DETECTIONS_PER_MESSAGE",
    "POD_CHI_NAME",
    "USV_LIDAR_NAME",
    "USV_NAV_TYPE_MASK",
    "USV_RANGE_NAME",
    "Component",
    "LinkParams",
    "MavlinkDatalink",
    "MavlinkDetector",
    "MavlinkLaser",
    "MavlinkLink",
    "MessageCounter",
    "MavlinkPod",
    "MavlinkPose",
    "MavlinkSigning",
    "SigningKey",
    "NoDetector",
    "MavlinkPodParams",
    "decode_detections",
    "encode_detections",
    "load_key",
    "mavlink",
    "mavlink_driver_set",
    "mavutil",
    "message_name",
]

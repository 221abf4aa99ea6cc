"""The vehicle link of a server started with ``--link mavlink``: one MAVLink connection opened at
start-up and kept across runs, its driver set, and what the operator needs to know about it.

The link listens (``udpin``) or connects as pymavlink's connection string says; discovery,
heartbeats and the gimbal set-up run in the link's own threads, so the server is up (and
``/api/health`` says what has been heard) before any vehicle is.  A run starts only when the
UAV, its pod and the USV have been heard (otherwise HTTP 409 with what is missing).
"""

from __future__ import annotations

import logging
from typing import Any

from auslun_core.drivers.base import DetectorDriver, DriverSet
from auslun_core.drivers.mavlink import MavlinkLink, MavlinkPod, MavlinkPose, mavlink, mavlink_driver_set

log = logging.getLogger(__name__)

_TYPE_NAMES = {int(mavlink.MAV_TYPE_QUADROTOR): "quadrotor", int(mavlink.MAV_TYPE_GIMBAL): "gimbal",
               int(mavlink.MAV_TYPE_CAMERA): "camera", int(mavlink.MAV_TYPE_SURFACE_BOAT): "surface boat",
               int(mavlink.MAV_TYPE_GENERIC): "generic", int(mavlink.MAV_TYPE_GCS): "gcs"}


class VehicleLink:
    """A MAVLink connection and its drivers, for the server's lifetime.

    Args:
        device: pymavlink connection string (e.g. ``udpin:127.0.0.1:14550``).
        detector: the detector driver (None: the camera's onboard detections over MAVLink).
    """

    def __init__(self, device: str, detector: DetectorDriver | None = None) -> None:
        self.device = device
        self.link = MavlinkLink(device)
        self.drivers: DriverSet = mavlink_driver_set(self.link, detector)
        log.info("vehicle link on %s", device)

    def missing(self) -> list[str]:
        """What a run still needs from the vehicle (empty when ready)."""
        link, pose, pod = self.link, self.drivers.pose, self.drivers.pod
        out = []
        if not link.alive(link.uav):
            out.append("no UAV autopilot heartbeat")
        elif not (isinstance(pose, MavlinkPose) and pose.has_pose):
            out.append("no UAV pose (ODOMETRY or LOCAL_POSITION_NED + ATTITUDE)")
        if isinstance(pod, MavlinkPod) and not (pod.has_feedback and pod.configured):
            out.append("gimbal not configured or no gimbal attitude")
        if not link.alive(link.usv):
            out.append("no USV heartbeat")
        return out

    def status(self) -> dict[str, Any]:
        """For ``/api/health``: the device, readiness and the components heard."""
        link = self.link
        comps = [{"sysid": c.sysid, "compid": c.compid, "type": _TYPE_NAMES.get(c.mav_type, str(c.mav_type)),
                  "alive": link.alive(c)} for c in sorted(link.components.values(), key=lambda c: (c.sysid, c.compid))]
        missing = self.missing()
        return {"device": self.device, "ready": not missing, "missing": missing, "components": comps,
                "clock_s": link.clock_s}

    def close(self) -> None:
        self.link.close()


__all__ = ["VehicleLink"]

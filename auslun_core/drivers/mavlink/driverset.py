"""The MAVLink driver set: the five drivers of :class:`~auslun_core.interfaces.DriverSet` over
one :class:`~auslun_core.drivers.mavlink.link.MavlinkLink`.

The detections come from the detector passed in (e.g. the vision detector on the video stream,
:class:`~auslun_core.drivers.video.detector.VisionDetector`) or, without one, from the camera's
onboard detections (:class:`~auslun_core.drivers.mavlink.detections.MavlinkDetector`).
"""

from __future__ import annotations

from auslun_core.drivers.mavlink.detections import MavlinkDetector
from auslun_core.drivers.mavlink.link import LinkClock, MavlinkLink
from auslun_core.drivers.mavlink.pod import MavlinkPod, MavlinkPodParams
from auslun_core.drivers.mavlink.sensors import MavlinkDatalink, MavlinkLaser, MavlinkPose
from auslun_core.interfaces import DetectorDriver, DriverSet
from auslun_core.lens import LensModel
from auslun_core.observation import Detection


class NoDetector:
    """A detector that never sees anything (when no vision detector is attached)."""

    def __init__(self, link: MavlinkLink) -> None:
        self._clock = LinkClock(link)

    def detections(self) -> tuple[float, tuple[Detection, ...]]:
        return self._clock.stamp(), ()


def mavlink_driver_set(link: MavlinkLink, detector: DetectorDriver | None = None,
                       pod_params: MavlinkPodParams | None = None, lens: LensModel | None = None) -> DriverSet:
    """The five drivers over one link; detections from ``detector`` (e.g. a vision detector on
    the video stream) or, when None, the camera's onboard detections (:class:`MavlinkDetector`);
    ``lens`` lets the pod zoom by RANGE or CONTINUOUS where the camera refuses an HFOV."""
    pose = MavlinkPose(link)
    return DriverSet(pod=MavlinkPod(link, pose, pod_params, lens), laser=MavlinkLaser(link),
                     datalink=MavlinkDatalink(link),
                     detector=detector if detector is not None else MavlinkDetector(link), pose=pose)


__all__ = ["NoDetector", "mavlink_driver_set"]

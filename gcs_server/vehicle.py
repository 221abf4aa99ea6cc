"""The vehicle link of a server started with ``--link mavlink``: one MAVLink connection opened at
start-up and kept across runs, its driver set, and what the operator needs to know about it.

The link listens (``udpin``) or connects as pymavlink's connection string says; discovery,
heartbeats and the gimbal set-up run in the link's own threads, so the server is up (and
``/api/health`` says what has been heard) before any vehicle is.  A run starts only when the
UAV, its pod and the USV have been heard (otherwise HTTP 409 with what is missing).

With a video stream (``--video URI``: ``udp://`` MPEG-TS, ``rtp://``, an ``.sdp`` file or
``rtsp://``; or ``auto``: the URI from the camera's VIDEO_STREAM_INFORMATION, asked for every
few seconds until it answers) the detections are the GCS's own: the frames are received from
the start, and each run's mission templates (target and USV, uploaded by the operator) are
loaded into the template detector when the run starts.  Without one, the
camera's onboard detections (DEBUG_FLOAT_ARRAY ``auslun_det``) are used and the templates are
not needed.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from auslun_core.drivers.mavlink import (
    LinkParams,
    MavlinkLink,
    MavlinkPod,
    MavlinkPose,
    MavlinkSigning,
    mavlink,
    mavlink_driver_set,
)
from auslun_core.drivers.mavlink.tlog import RecordedDriverSet, TlogRecorder
from auslun_core.drivers.video import StreamSource, VisionDetector, request_video_stream
from auslun_core.drivers.video.recording import TsRecorder
from auslun_core.interfaces import DriverSet
from auslun_core.lens import LensModel, named_lens
from auslun_core.observation import Detection, Identity

log = logging.getLogger(__name__)

_TYPE_NAMES = {int(mavlink.MAV_TYPE_QUADROTOR): "quadrotor", int(mavlink.MAV_TYPE_GIMBAL): "gimbal",
               int(mavlink.MAV_TYPE_CAMERA): "camera", int(mavlink.MAV_TYPE_SURFACE_BOAT): "surface boat",
               int(mavlink.MAV_TYPE_GENERIC): "generic", int(mavlink.MAV_TYPE_GCS): "gcs"}


class RunRecording:
    """A run's records of the link (module :mod:`auslun_core.drivers.mavlink.tlog`): the .tlog of
    every packet both ways with a step record per observation the run stepped on
    (:class:`~auslun_core.drivers.mavlink.tlog.RecordedDriverSet`), and, where a video stream is
    received, its packets remuxed into an MPEG-TS file up to a size cap
    (:class:`~auslun_core.drivers.video.recording.TsRecorder`)."""

    def __init__(self, link: MavlinkLink) -> None:
        self.tlog = TlogRecorder(link)
        self._source: StreamSource | None = None
        self.ts: TsRecorder | None = None

    def start(self, tlog: Path, source: StreamSource | None, video: Path | None, video_max_bytes: int) -> float:
        """Record into ``tlog`` (and ``video`` from ``source``, if both and a cap > 0) from now on;
        the wall time (s since 1970) of the start."""
        self.stop()
        if source is not None and video is not None and video_max_bytes > 0:
            self.ts, self._source = TsRecorder(video, video_max_bytes), source
            source.record(self.ts)
        return self.tlog.start(tlog)

    def stop(self) -> dict[str, Path | None]:
        """Close the files being written; their paths (None: no file, e.g. no video came)."""
        tlog = self.tlog.stop()
        video = None
        if self._source is not None:
            self._source.record(None)
            self._source = None
        if self.ts is not None:
            video, self.ts = self.ts.close(), None
        return {"tlog": tlog, "video": video}


class VideoDetection:
    """The detector driver of a video link: empty frames (stamped with the newest frame's time)
    until the templates are loaded, then a :class:`VisionDetector` on the stream.  The stream
    may come later (``auto``: when the camera has said where it is, :meth:`attach`)."""

    def __init__(self, source: StreamSource | None, *, wanted: str) -> None:
        self.wanted = wanted
        self._lock = threading.Lock()
        self._source = source
        self._vision: VisionDetector | None = None
        self._templates: dict[Identity, Any] | None = None

    @property
    def source(self) -> StreamSource | None:
        with self._lock:
            return self._source

    @property
    def video_state(self) -> str:
        """The stream's state for the run loop (``waiting`` until ``auto`` has found it)."""
        source = self.source
        return "waiting" if source is None else source.state

    def attach(self, source: StreamSource) -> None:
        """Use this (started) stream; a detector waiting for templates starts on it."""
        with self._lock:
            self._source = source
            templates = self._templates
        if templates is not None:
            self.load_templates(templates)

    def detections(self) -> tuple[float, tuple[Detection, ...]]:
        with self._lock:
            vision, source = self._vision, self._source
        if vision is not None:
            return vision.detections()
        newest = source.latest() if source is not None else None
        return (newest[0] if newest is not None else 0.0), ()

    def load_templates(self, templates: Mapping[Identity, Sequence[NDArray[np.uint8]]]) -> None:
        """Use these templates from now on (starts the detector on the first call with a stream).

        Raises:
            ValueError: unusable templates (the previous ones stay).
        """
        with self._lock:
            vision, source = self._vision, self._source
        if vision is None:
            if source is None:
                with self._lock:
                    self._templates = dict(templates)
                return
            vision = VisionDetector(source, dict(templates)).start()
            with self._lock:
                self._vision = vision
        else:
            vision.set_templates(dict(templates))

    def status(self) -> dict[str, Any]:
        source = self.source
        if source is None:
            return {"uri": None, "wanted": self.wanted, "state": "waiting for VIDEO_STREAM_INFORMATION",
                    "frames": 0, "detector": None}
        out: dict[str, Any] = dict(source.status(), wanted=self.wanted, detector=None)
        if self._vision is not None:
            st = self._vision.stats()
            out["detector"] = {"frames_processed": st.frames_processed, "fps": round(st.fps, 2),
                               "dropped_frames": st.dropped_frames}
        return out

    def close(self) -> None:
        if self._vision is not None:
            self._vision.close()
        source = self.source
        if source is not None:
            source.close()


def _lens(name: str) -> LensModel:
    return named_lens(name)


class VehicleLink:
    """A MAVLink connection and its drivers, for the server's lifetime.

    Args:
        device: pymavlink connection string (e.g. ``udpin:127.0.0.1:14550``).
        video: the camera's video stream: a URI, ``auto`` (from VIDEO_STREAM_INFORMATION), or
            None (the camera's onboard detections).
        lens: the zoom lens the pod uses where the camera refuses an HFOV (``pod``: the paper's
            pod, a pinhole zoom between its HFOV limits; else a shipped record's name).
        mavlink_ids: our (sysid, compid) on the link (None: the link's default, 250/190).
        signing: MAVLink 2 signing (``--mavlink-key``; None: unsigned): what arrives unsigned,
            badly signed or replayed is dropped and counted (``status()["signing"]``).
    """

    def __init__(self, device: str, video: str | None = None, lens: str = "pod",
                 mavlink_ids: tuple[int, int] | None = None, signing: MavlinkSigning | None = None) -> None:
        self.device = device
        ids = {} if mavlink_ids is None else {"sysid": mavlink_ids[0], "compid": mavlink_ids[1]}
        self.link = MavlinkLink(device, LinkParams(**ids), signing=signing)
        self.video: VideoDetection | None = None
        self._stop = threading.Event()
        if video == "auto":
            self.video = VideoDetection(None, wanted="auto")
            threading.Thread(target=self._discover_video, name="video-discovery", daemon=True).start()
        elif video is not None:
            self.video = VideoDetection(StreamSource(video, clock=self._vehicle_clock).start(), wanted=video)
        self.lens = _lens(lens)
        self._records = RunRecording(self.link)
        self.drivers: DriverSet = RecordedDriverSet.of(mavlink_driver_set(self.link, self.video, lens=self.lens),
                                                       self.link, self._records.tlog)
        log.info("vehicle link on %s%s, %s", device, f", video {video}" if video else "",
                 "signed" if signing is not None else "UNSIGNED (no --mavlink-key: anyone on the link may command)")

    @property
    def records(self) -> RunRecording:
        """The runs' records of this link: its .tlog, and the video where it is received."""
        return self._records

    def start_records(self, tlog: Path, video: Path | None, video_max_bytes: int) -> float:
        """Record a run from now on (:class:`RunRecording`); the wall time it started at."""
        return self._records.start(tlog, self.video.source if self.video is not None else None, video,
                                   video_max_bytes)

    @property
    def pod(self) -> MavlinkPod | None:
        """The MAVLink pod (who holds the gimbal, the contests, taking it back)."""
        pod = self.drivers.pod
        return pod if isinstance(pod, MavlinkPod) else None

    def use_lens(self, lens: LensModel | None) -> None:
        """The zoom lens of the next run: the mission's ``pod.lens`` where it names one, else the
        server's ``--lens``."""
        pod = self.drivers.pod
        if isinstance(pod, MavlinkPod):
            pod.use_lens(lens if lens is not None else self.lens)

    def _vehicle_clock(self) -> float:
        return self.link.clock_s

    def _discover_video(self) -> None:
        """``auto``: ask the camera where its stream is until it says, then open it."""
        assert self.video is not None
        while not self._stop.is_set():
            info = request_video_stream(self.link, timeout_s=3.0)
            if info is not None:
                try:
                    uri = info.receiver_uri()
                except ValueError as exc:
                    log.warning("the camera advertises a stream this GCS cannot open: %s", exc)
                else:
                    codec = info.encoding if info.encoding in ("h264", "h265") else "h264"
                    log.info("video from VIDEO_STREAM_INFORMATION: %s (%s)", uri, codec)
                    self.video.attach(StreamSource(uri, codec=codec, clock=self._vehicle_clock).start())
                    return
            self._stop.wait(2.0)

    @property
    def needs_templates(self) -> bool:
        """Runs need the mission's target and USV templates (the GCS detects on the video)."""
        return self.video is not None

    def load_templates(self, templates: Mapping[Identity, Sequence[NDArray[np.uint8]]]) -> None:
        if self.video is None:
            raise ValueError("no video stream: the camera's onboard detector does not take templates")
        self.video.load_templates(templates)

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
        if self.video is not None:
            source = self.video.source
            if source is None:
                out.append("no video stream advertised yet (VIDEO_STREAM_INFORMATION)")
            elif source.latest() is None:
                out.append(f"no video frame from {source.address} ({source.state})")
        return out

    def status(self) -> dict[str, Any]:
        """For ``/api/health``: the device, readiness, the components heard and signing (``on``;
        with a key also what it dropped: ``dropped`` per kind, ``dropped_by_message``)."""
        link = self.link
        comps = [{"sysid": c.sysid, "compid": c.compid, "type": _TYPE_NAMES.get(c.mav_type, str(c.mav_type)),
                  "alive": link.alive(c)} for c in sorted(link.components.values(), key=lambda c: (c.sysid, c.compid))]
        missing = self.missing()
        return {"device": self.device, "mavlink_id": [link.sysid, link.compid], "foreign_acks": link.foreign_acks,
                "ready": not missing, "missing": missing, "components": comps,
                "clock_s": link.clock_s, "video": self.video.status() if self.video is not None else None,
                "signing": link.signing.status() if link.signing is not None else {"on": False},
                "pod": None if self.pod is None else self.pod.status()}

    def close(self) -> None:
        self._stop.set()
        self._records.stop()
        if self.video is not None:
            self.video.close()
        self.link.close()


__all__ = ["VehicleLink", "VideoDetection"]

"""The camera's MAVLink advert of its video stream: VIDEO_STREAM_INFORMATION.

The camera answers MAV_CMD_REQUEST_MESSAGE(269) with VIDEO_STREAM_INFORMATION: the stream type
(RTSP, RTPUDP or MPEG_TS), its URI field (the RTSP URI, or the port for the UDP types, as
:mod:`auslun_core.drivers.video.uri` says), the encoding (H.264/H.265), frame rate, resolution
and HFOV (``docs/mavlink.md``, "Camera video stream").  :meth:`VideoStreamInfo.receiver_uri` is
what a GCS opens for it, QGroundControl's way.  :class:`VideoStreamInfo` is
that advert (the simulated vehicle sends it, see
:mod:`auslun_core.drivers.vehicle_sim.mavlink_vehicle`); :func:`request_video_stream` asks for it
on a GCS link.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from auslun_core.drivers.video.uri import MAVLINK_ENCODINGS, uri_from_advert

if TYPE_CHECKING:
    from auslun_core.drivers.mavlink.link import MavlinkLink


@dataclass(frozen=True)
class VideoStreamInfo:
    """What the camera says about its stream (VIDEO_STREAM_INFORMATION).

    Attributes:
        uri: the URI field: the RTSP URI, or the port number for RTPUDP and MPEG_TS.
        frame_rate_hz: frames per second of vehicle time (0: unknown).
        width_px, height_px: image size (0: unknown).
        hfov_deg: horizontal field of view when advertised (0: unknown).
        name: the stream name.
        stream_type: MAVLink VIDEO_STREAM_TYPE (0 RTSP, 1 RTPUDP, 3 MPEG_TS).
        encoding: ``h264``, ``h265`` or ``unknown`` (VIDEO_STREAM_ENCODING).
        bitrate_bps: the stream's bit rate (0: unknown).
    """

    uri: str
    frame_rate_hz: float = 0.0
    width_px: int = 0
    height_px: int = 0
    hfov_deg: float = 0.0
    name: str = "auslun camera"
    stream_type: int = 3
    encoding: str = "h264"
    bitrate_bps: int = 0

    @property
    def mavlink_encoding(self) -> int:
        return MAVLINK_ENCODINGS.get(self.encoding, 0)

    def receiver_uri(self, listen_host: str = "127.0.0.1") -> str:
        """The address a GCS opens for this stream (:func:`~auslun_core.drivers.video.uri.uri_from_advert`).

        Raises:
            ValueError: a stream type or URI field a GCS cannot use.
        """
        return uri_from_advert(self.stream_type, self.uri, listen_host=listen_host)


def request_video_stream(link: MavlinkLink, timeout_s: float = 3.0) -> VideoStreamInfo | None:
    """Ask the UAV's camera for VIDEO_STREAM_INFORMATION (MAV_CMD_REQUEST_MESSAGE 269), repeated
    each second, and wait up to ``timeout_s``; None without a camera or an answer."""
    from auslun_core.drivers.mavlink.link import mavlink  # here: the video package loads without pymavlink

    deadline = time.monotonic() + timeout_s
    msg: Any = None
    while msg is None and time.monotonic() < deadline:
        camera = link.component_of_type(int(mavlink.MAV_TYPE_CAMERA))
        if camera is not None:
            link.command_long(camera, int(mavlink.MAV_CMD_REQUEST_MESSAGE),
                              float(mavlink.MAVLINK_MSG_ID_VIDEO_STREAM_INFORMATION), 0, 0, 0, 0, 0, 0)
        link.wait(lambda: link.last_message("VIDEO_STREAM_INFORMATION") is not None,
                  max(0.0, min(1.0, deadline - time.monotonic())))
        msg = link.last_message("VIDEO_STREAM_INFORMATION")
    if msg is None:
        return None

    def text(v: Any) -> str:
        s = v.decode("utf-8", "replace") if isinstance(v, bytes) else str(v)
        return s.rstrip("\x00")

    encoding = {v: k for k, v in MAVLINK_ENCODINGS.items()}.get(int(getattr(msg, "encoding", 0) or 0), "unknown")
    return VideoStreamInfo(uri=text(msg.uri), frame_rate_hz=float(msg.framerate), width_px=int(msg.resolution_h),
                           height_px=int(msg.resolution_v), hfov_deg=float(msg.hfov), name=text(msg.name),
                           stream_type=int(msg.type), encoding=encoding, bitrate_bps=int(msg.bitrate))


__all__ = ["VideoStreamInfo", "request_video_stream"]

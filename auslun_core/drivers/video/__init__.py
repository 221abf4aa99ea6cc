"""Camera video: JPEG frames over TCP from the vehicle to the GCS, and the vision detector on them.

A shell: the only code with the video's sockets, threads and OpenCV.

=============  =============================================================================
module         role
=============  =============================================================================
``wire``       the wire format: ``tcp:HOST:PORT`` addresses, the 32-byte frame header, JPEG
               encode and decode (the format table is its docstring)
``server``     :class:`FrameStreamServer`, the vehicle side: newest frame to every client
``client``     :class:`FrameStreamClient`, the GCS side: reconnects, keeps the newest frame
``advert``     :class:`VideoStreamInfo` and :func:`request_video_stream`: the stream's
               MAVLink advert (VIDEO_STREAM_INFORMATION)
``matching``   :class:`TemplateDetector`: multi-scale template matching (cv2) on one frame
``detector``   :class:`VisionDetector`: the template detector on the stream as a
               :class:`~auslun_core.interfaces.DetectorDriver`, with ROI tracking
=============  =============================================================================

May import the core (``auslun_core`` outside ``cli``), :mod:`auslun_core.interfaces`,
:mod:`auslun_core.drivers.mavlink` (the advert only, when asked), cv2, sockets, threading and
the clock; never ``gcs_server`` or ``auslun_core.cli``.
"""

from auslun_core.drivers.video.advert import VideoStreamInfo, request_video_stream
from auslun_core.drivers.video.client import FrameStreamClient
from auslun_core.drivers.video.detector import FrameSource, TemplateImages, TrackingParams, VisionDetector, VisionStats
from auslun_core.drivers.video.matching import DetectorParams, Roi, TemplateDetector
from auslun_core.drivers.video.server import FrameStreamServer
from auslun_core.drivers.video.wire import (
    DEFAULT_ADDRESS,
    STREAM_NAME,
    FrameHeader,
    Image,
    decode_payload,
    encode_frame,
    parse_address,
)

__all__ = [
    "DEFAULT_ADDRESS",
    "STREAM_NAME",
    "DetectorParams",
    "FrameHeader",
    "FrameSource",
    "FrameStreamClient",
    "FrameStreamServer",
    "Image",
    "Roi",
    "TemplateDetector",
    "TemplateImages",
    "TrackingParams",
    "VideoStreamInfo",
    "VisionDetector",
    "VisionStats",
    "decode_payload",
    "encode_frame",
    "parse_address",
    "request_video_stream",
]

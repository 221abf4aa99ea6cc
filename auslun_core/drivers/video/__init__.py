"""Camera video: H.264/H.265 streams as cameras send them (MPEG-TS over UDP, RTP with SDP, RTSP),
their frame stamps, and the vision detector on the decoded frames.

A shell: the only code with the video's sockets, threads, PyAV and OpenCV.

===============  =============================================================================
module           role
===============  =============================================================================
``uri``          stream addresses (``udp://``, ``rtp://``, ``rtsp://``, ``.sdp``), the SDP of an
                 RTP stream, the mapping onto VIDEO_STREAM_INFORMATION (the table is its docstring)
``codec``        :class:`VideoEncoder` / :class:`VideoDecoder` (PyAV, libx264/libx265) and the
                 :class:`FrameStamp` SEI the simulated camera writes (the format table is its
                 docstring)
``sender``       :class:`StreamSender`, the camera side: encodes and sends the newest frame
``rtsp_relay``   the gst-rtsp-server relay the sender runs for ``rtsp://`` (system Python)
``source``       :class:`StreamSource`, the GCS side: reads, reconnects, keeps the newest frame,
                 stamps it with its capture time (SEI, else arrival minus latency)
``recording``    :class:`~auslun_core.drivers.video.recording.TsRecorder`: the received packets
                 remuxed into an MPEG-TS file, up to a size cap
``advert``       :class:`VideoStreamInfo` and :func:`request_video_stream`: the stream's
                 MAVLink advert (VIDEO_STREAM_INFORMATION)
``matching``     :class:`TemplateDetector`: multi-scale template matching (cv2) on one frame
``detector``     :class:`VisionDetector`: the template detector on the stream as a
                 :class:`~auslun_core.interfaces.DetectorDriver`, with ROI tracking
===============  =============================================================================

May import the core (``auslun_core`` outside ``cli``), :mod:`auslun_core.interfaces`,
:mod:`auslun_core.drivers.mavlink` (the advert only, when asked), av, cv2, sockets, threading,
subprocesses (the RTSP relay) and the clock; never ``gcs_server`` or ``auslun_core.cli``.
"""

from auslun_core.drivers.video.advert import VideoStreamInfo, request_video_stream
from auslun_core.drivers.video.codec import FrameStamp, VideoDecoder, VideoEncoder, compress_roundtrip
from auslun_core.drivers.video.detector import FrameSource, TemplateImages, TrackingParams, VisionDetector, VisionStats
from auslun_core.drivers.video.image import Image
from auslun_core.drivers.video.matching import DetectorParams, Roi, TemplateDetector
from auslun_core.drivers.video.sender import StreamSender, rtsp_available
from auslun_core.drivers.video.source import StreamSource
from auslun_core.drivers.video.uri import StreamUri, parse_stream_uri, sdp_text, uri_from_advert

__all__ = [
    "DetectorParams",
    "FrameSource",
    "FrameStamp",
    "Image",
    "Roi",
    "StreamSender",
    "StreamSource",
    "StreamUri",
    "TemplateDetector",
    "TemplateImages",
    "TrackingParams",
    "VideoDecoder",
    "VideoEncoder",
    "VideoStreamInfo",
    "VisionDetector",
    "VisionStats",
    "compress_roundtrip",
    "parse_stream_uri",
    "request_video_stream",
    "rtsp_available",
    "sdp_text",
    "uri_from_advert",
]

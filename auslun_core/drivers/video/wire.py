"""The wire format of the camera video: ``tcp:HOST:PORT`` addresses and one header + JPEG per frame.

Shared by the vehicle-side :class:`~auslun_core.drivers.video.server.FrameStreamServer` and the
GCS-side :class:`~auslun_core.drivers.video.client.FrameStreamClient`.  An address is written
``tcp:HOST:PORT`` (default :data:`DEFAULT_ADDRESS`, ``tcp:127.0.0.1:5600``; port 0 on a server:
any free port).  The camera advertises the stream over MAVLink under the name
:data:`STREAM_NAME` (:mod:`auslun_core.drivers.video.advert`).

Wire format (version 1), per frame, all integers big-endian (network order)::

    offset size  field
    0      4     magic          b"AUVF"
    4      2     version        uint16, 1
    6      2     flags          uint16, 0 (reserved)
    8      8     counter        uint64, the server's publish counter (0, 1, 2, ... per server
                                run; gaps are frames this client skipped)
    16     8     t_us           int64, frame time in microseconds on the vehicle clock (the
                                time MAVLink carries: the simulated time in the simulator)
    24     2     width          uint16, image width (px)
    26     2     height         uint16, image height (px)
    28     4     payload_len    uint32, bytes of JPEG that follow (<= 16 MiB)
    32     n     payload        the JPEG file (``cv2.imencode('.jpg', frame_bgr)``), 8-bit BGR

A header that does not parse (wrong magic or version, zero size, oversized payload) means the
stream is out of step; a payload that does not decode to a ``height`` x ``width`` x 3 image is
one bad frame (the stream stays in step).  :meth:`FrameHeader.unpack` and :func:`decode_payload`
raise :class:`ValueError` naming the field; what the client does then is in
:mod:`auslun_core.drivers.video.client`.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

Image = NDArray[Any]  # uint8 BGR frames (OpenCV's stubs type them loosely)

MAGIC = b"AUVF"
VERSION = 1
HEADER = struct.Struct(">4sHHQqHHI")
HEADER_BYTES = HEADER.size  # 32
MAX_PAYLOAD_BYTES = 16 * 1024 * 1024
DEFAULT_ADDRESS = "tcp:127.0.0.1:5600"
#: The name the camera gives the stream in VIDEO_STREAM_INFORMATION.
STREAM_NAME = "auslun-jpeg-tcp-v1"


def parse_address(address: str, *, allow_any_port: bool = False) -> tuple[str, int]:
    """``tcp:HOST:PORT`` -> (host, port).

    Args:
        address: the connection string.
        allow_any_port: accept port 0 (a server binding any free port).

    Raises:
        ValueError: naming the field (scheme, host or port) that is wrong.
    """
    if not isinstance(address, str):
        raise ValueError(f"address: expected a string 'tcp:HOST:PORT', got {address!r}")
    scheme, sep, rest = address.partition(":")
    if not sep or scheme != "tcp":
        raise ValueError(f"scheme: expected 'tcp' in 'tcp:HOST:PORT', got {address!r}")
    host, sep, port_s = rest.rpartition(":")
    if not sep or not host or any(c.isspace() for c in host) or ":" in host:
        raise ValueError(f"host: expected 'tcp:HOST:PORT' with a host name or IPv4 address, got {address!r}")
    lo = 0 if allow_any_port else 1
    if not port_s.isdigit() or not lo <= int(port_s) <= 65535:
        raise ValueError(f"port: expected an integer {lo}-65535 in 'tcp:HOST:PORT', got {address!r}")
    return host, int(port_s)


@dataclass(frozen=True)
class FrameHeader:
    """The fixed 32-byte header in front of each JPEG (the table in the module docstring)."""

    counter: int
    t_us: int
    width: int
    height: int
    payload_len: int
    version: int = VERSION
    flags: int = 0

    @property
    def t_s(self) -> float:
        """Frame time on the vehicle clock (s)."""
        return self.t_us / 1e6

    def pack(self) -> bytes:
        return HEADER.pack(MAGIC, self.version, self.flags, self.counter, self.t_us, self.width, self.height,
                           self.payload_len)

    @classmethod
    def unpack(cls, data: bytes, *, max_payload_bytes: int = MAX_PAYLOAD_BYTES) -> FrameHeader:
        """Parse and check a header.

        Raises:
            ValueError: naming the field that is wrong (length, magic, version, width, height,
                payload_len).
        """
        if len(data) != HEADER_BYTES:
            raise ValueError(f"length: a header is {HEADER_BYTES} bytes, got {len(data)}")
        magic, version, flags, counter, t_us, width, height, n = HEADER.unpack(data)
        if magic != MAGIC:
            raise ValueError(f"magic: expected {MAGIC!r}, got {magic!r}")
        if version != VERSION:
            raise ValueError(f"version: expected {VERSION}, got {version}")
        if width < 1:
            raise ValueError(f"width: must be >= 1 px, got {width}")
        if height < 1:
            raise ValueError(f"height: must be >= 1 px, got {height}")
        if not 0 < n <= max_payload_bytes:
            raise ValueError(f"payload_len: must be 1-{max_payload_bytes} bytes, got {n}")
        return cls(counter=counter, t_us=t_us, width=width, height=height, payload_len=n, version=version,
                   flags=flags)


def encode_frame(counter: int, t_s: float, frame_bgr: Image, jpeg_quality: int = 85) -> bytes:
    """One frame on the wire: header + JPEG.

    Raises:
        ValueError: a frame that is not an 8-bit BGR (or grayscale) image, or a time that is
            not finite.
    """
    if not math.isfinite(t_s):
        raise ValueError(f"t_s: must be finite, got {t_s!r}")
    if frame_bgr.dtype != np.uint8 or frame_bgr.ndim not in (2, 3) or (frame_bgr.ndim == 3
                                                                        and frame_bgr.shape[2] != 3):
        raise ValueError(f"frame_bgr: expected uint8 HxWx3 (or HxW), got {frame_bgr.dtype} {frame_bgr.shape}")
    h, w = frame_bgr.shape[:2]
    if not (0 < w <= 0xFFFF and 0 < h <= 0xFFFF):
        raise ValueError(f"frame_bgr: size must be 1-65535 px per side, got {w}x{h}")
    ok, buf = cv2.imencode(".jpg", frame_bgr, [int(cv2.IMWRITE_JPEG_QUALITY), int(jpeg_quality)])
    if not ok:
        raise ValueError("frame_bgr: JPEG encoding failed")
    payload = buf.tobytes()
    header = FrameHeader(counter=counter & 0xFFFFFFFFFFFFFFFF, t_us=int(round(t_s * 1e6)), width=w, height=h,
                         payload_len=len(payload))
    return header.pack() + payload


def decode_payload(header: FrameHeader, payload: bytes) -> Image:
    """The BGR image of one frame.

    Raises:
        ValueError: the payload is not a JPEG of the header's size.
    """
    img = cv2.imdecode(np.frombuffer(payload, dtype=np.uint8), cv2.IMREAD_COLOR)
    if img is None:
        raise ValueError("payload: not a decodable JPEG")
    if img.shape[:2] != (header.height, header.width):
        raise ValueError(f"payload: image is {img.shape[1]}x{img.shape[0]}, header says "
                         f"{header.width}x{header.height}")
    return img


__all__ = [
    "DEFAULT_ADDRESS",
    "HEADER",
    "HEADER_BYTES",
    "MAGIC",
    "MAX_PAYLOAD_BYTES",
    "STREAM_NAME",
    "VERSION",
    "FrameHeader",
    "Image",
    "decode_payload",
    "encode_frame",
    "parse_address",
]

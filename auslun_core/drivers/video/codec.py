"""H.264 / H.265 encoding and decoding (PyAV, FFmpeg's libx264 / libx265), and the frame stamp the
simulated camera writes into the stream as SEI user data.

The encoder is tuned for a live camera link: ``preset=ultrafast``, ``tune=zerolatency``, no
B-frames (one packet in, one frame out, in order), a key frame every ``keyint`` frames with its
parameter sets in-band (a receiver that joins late decodes from the next key frame), and a target
bit rate.  Packets are Annex B byte streams, as MPEG-TS and RTP carry them.

Frame stamp (SEI)
=================
The simulated camera puts a :class:`FrameStamp` in each access unit as one SEI message of type 5
(``user_data_unregistered``, ITU-T H.264 D.1.6 / H.265 D.2.6), right before the first slice:
an H.264 NAL unit of type 6 or an H.265 prefix SEI (type 39).  A receiver that knows the UUID reads
the capture time from it; any other decoder skips it.  Payload, little-endian, after the 16-byte
:data:`STAMP_UUID`::

    offset size  field
    0      1     version        uint8, 1
    1      4     counter        uint32, frame counter of the camera (wraps)
    5      8     t_us           int64, capture time in microseconds on the vehicle clock (the
                                time MAVLink carries; the simulated time in the simulator)
    13     4     pitch_rad      float32, pod pitch down from the horizon at capture (rad)
    17     4     yaw_rad        float32, pod yaw left of the UAV's nose at capture (rad)
    21     4     hfov_rad       float32, horizontal field of view at capture (rad)

Emulation prevention bytes are added on writing and removed on reading (:func:`escape_rbsp`,
:func:`unescape_rbsp`).  A stamp with another UUID, another version or a short payload is
ignored (:func:`find_stamp` returns None), never an error: the stream is third-party data.
"""

from __future__ import annotations

import fractions
import logging
import math
import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import Any

import av
import numpy as np

from auslun_core.drivers.video.image import Image

log = logging.getLogger(__name__)

#: The UUID of the AUSLUN frame stamp (``user_data_unregistered``).
STAMP_UUID = bytes.fromhex("a05c1b2e7d4f4c8e9b6a3f21d0c8e571")
STAMP_VERSION = 1
_STAMP = struct.Struct("<BIqfff")
#: The codecs, by the names the command line and the adverts use.
CODECS = {"h264": ("libx264", "h264"), "h265": ("libx265", "hevc")}


@dataclass(frozen=True)
class FrameStamp:
    """What the camera knew when it took a frame (the SEI table in the module docstring)."""

    counter: int
    t_s: float
    pitch_rad: float = math.nan
    yaw_rad: float = math.nan
    hfov_rad: float = math.nan

    def pack(self) -> bytes:
        return STAMP_UUID + _STAMP.pack(STAMP_VERSION, self.counter & 0xFFFFFFFF, int(round(self.t_s * 1e6)),
                                        self.pitch_rad, self.yaw_rad, self.hfov_rad)

    @classmethod
    def unpack(cls, payload: bytes) -> FrameStamp | None:
        """The stamp in a user_data_unregistered payload (UUID first); None if it is not one."""
        if len(payload) < 16 + _STAMP.size or payload[:16] != STAMP_UUID:
            return None
        version, counter, t_us, pitch, yaw, hfov = _STAMP.unpack_from(payload, 16)
        if version != STAMP_VERSION:
            return None
        return cls(counter, t_us / 1e6, pitch, yaw, hfov)


def escape_rbsp(rbsp: bytes) -> bytes:
    """Insert emulation prevention bytes: 00 00 0x (x <= 3) becomes 00 00 03 0x."""
    out = bytearray()
    zeros = 0
    for b in rbsp:
        if zeros >= 2 and b <= 3:
            out.append(3)
            zeros = 0
        out.append(b)
        zeros = zeros + 1 if b == 0 else 0
    return bytes(out)


def unescape_rbsp(ebsp: bytes) -> bytes:
    """Remove emulation prevention bytes (00 00 03 -> 00 00)."""
    if b"\x00\x00\x03" not in ebsp:
        return ebsp
    out = bytearray()
    zeros = 0
    for b in ebsp:
        if zeros >= 2 and b == 3:
            zeros = 0
            continue
        out.append(b)
        zeros = zeros + 1 if b == 0 else 0
    return bytes(out)


def split_nal_units(data: bytes) -> list[tuple[int, int]]:
    """(start, end) of each NAL unit's bytes (header included, start code excluded) in an
    Annex B byte stream."""
    starts: list[int] = []
    i = data.find(b"\x00\x00\x01")
    while i >= 0:
        starts.append(i + 3)
        i = data.find(b"\x00\x00\x01", i + 3)
    out = []
    for k, s in enumerate(starts):
        e = starts[k + 1] - 3 if k + 1 < len(starts) else len(data)
        if k + 1 < len(starts) and e > s and data[e - 1] == 0:  # a 4-byte start code's leading zero
            e -= 1
        out.append((s, e))
    return out


def _nal_type(codec: str, first: int) -> int:
    return first & 0x1F if codec == "h264" else (first >> 1) & 0x3F


def _is_vcl(codec: str, nal_type: int) -> bool:
    return 1 <= nal_type <= 5 if codec == "h264" else nal_type <= 31


def _is_sei(codec: str, nal_type: int) -> bool:
    return nal_type == 6 if codec == "h264" else nal_type in (39, 40)


#: An access unit delimiter (any picture type) per codec, with its start code.
AUD = {"h264": b"\x00\x00\x00\x01\x09\xf0", "h265": b"\x00\x00\x00\x01\x46\x01\x50"}


def _sei_value(n: int) -> bytes:
    return b"\xff" * (n // 255) + bytes([n % 255])


def sei_nal(payload: bytes, codec: str = "h264") -> bytes:
    """One user_data_unregistered SEI NAL unit with its 4-byte start code."""
    header = b"\x06" if codec == "h264" else bytes([39 << 1, 1])
    rbsp = _sei_value(5) + _sei_value(len(payload)) + payload + b"\x80"
    return b"\x00\x00\x00\x01" + header + escape_rbsp(rbsp)


def _sei_value_at(rbsp: bytes, i: int) -> tuple[int, int] | None:
    """An SEI payload type or size (0xFF bytes add 255 each, the next ends it) read at ``i``:
    (value, index after it), or None past the end."""
    value = 0
    while i < len(rbsp) and rbsp[i] == 0xFF:
        value += 255
        i += 1
    if i >= len(rbsp):
        return None
    return value + rbsp[i], i + 1


def _sei_messages(rbsp: bytes) -> Iterator[tuple[int, bytes]]:
    i = 0
    while i < len(rbsp) and not (rbsp[i] == 0x80 and i == len(rbsp) - 1):
        ptype = _sei_value_at(rbsp, i)
        if ptype is None:
            return
        size = _sei_value_at(rbsp, ptype[1])
        if size is None or size[1] + size[0] > len(rbsp):
            return
        yield ptype[0], rbsp[size[1]:size[1] + size[0]]
        i = size[1] + size[0]


def find_stamp(data: bytes, codec: str = "h264") -> FrameStamp | None:
    """The :class:`FrameStamp` of an access unit (Annex B), None when it carries none."""
    header_len = 1 if codec == "h264" else 2
    for s, e in split_nal_units(data):
        if e - s <= header_len or not _is_sei(codec, _nal_type(codec, data[s])):
            continue
        for ptype, payload in _sei_messages(unescape_rbsp(data[s + header_len:e])):
            if ptype == 5:
                stamp = FrameStamp.unpack(payload)
                if stamp is not None:
                    return stamp
    return None


def insert_sei(data: bytes, payload: bytes, codec: str = "h264") -> bytes:
    """The access unit with a user_data_unregistered SEI inserted before its first slice."""
    for s, _e in split_nal_units(data):
        if _is_vcl(codec, _nal_type(codec, data[s])):
            cut = s - 3
            if cut > 0 and data[cut - 1] == 0:
                cut -= 1
            return data[:cut] + sei_nal(payload, codec) + data[cut:]
    return data + sei_nal(payload, codec)


def _codec_names(codec: str) -> tuple[str, str]:
    try:
        return CODECS[codec]
    except KeyError:
        raise ValueError(f"codec: expected one of {sorted(CODECS)}, got {codec!r}") from None


class VideoEncoder:
    """Frames (BGR) in, Annex B access units out, with a :class:`FrameStamp` SEI in each.

    Args:
        width_px, height_px: frame size (even, as 4:2:0 needs).
        codec: ``h264`` or ``h265``.
        rate_hz: nominal frame rate (the stream's time base is 1/90000 s, as RTP and MPEG-TS use).
        bitrate_bps: target bit rate.
        keyint: frames between key frames (a late receiver waits at most this many).
        threads: encoder threads (1: one core).
        trailing_aud: end each access unit with an access unit delimiter.  A demuxer that
            splits the byte stream with FFmpeg's H.264/H.265 parser (MPEG-TS, RTP) knows a frame
            is complete only when the next one starts; the delimiter starts it at once, which
            saves a whole frame period of latency (the delimiter then leads the next frame, as
            the standards allow).
    """

    def __init__(self, width_px: int, height_px: int, *, codec: str = "h264", rate_hz: float = 10.0,
                 bitrate_bps: int = 2_000_000, keyint: int = 10, threads: int = 1,
                 trailing_aud: bool = True) -> None:
        encoder_name, _ = _codec_names(codec)
        for name, v in (("width_px", width_px), ("height_px", height_px)):
            if not (isinstance(v, int) and 16 <= v <= 8192 and v % 2 == 0):
                raise ValueError(f"{name}: must be an even integer 16-8192, got {v!r}")
        if not (math.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"rate_hz: must be > 0, got {rate_hz!r}")
        if not (isinstance(bitrate_bps, int) and 10_000 <= bitrate_bps <= 200_000_000):
            raise ValueError(f"bitrate_bps: must be an integer 10000-200000000, got {bitrate_bps!r}")
        if not (isinstance(keyint, int) and keyint >= 1):
            raise ValueError(f"keyint: must be an integer >= 1, got {keyint!r}")
        self.codec = codec
        self.trailing_aud = trailing_aud
        self.width_px, self.height_px = width_px, height_px
        self.rate_hz = float(rate_hz)
        self.bitrate_bps = bitrate_bps
        ctx: Any = av.CodecContext.create(encoder_name, "w")
        ctx.width, ctx.height, ctx.pix_fmt = width_px, height_px, "yuv420p"
        ctx.time_base = fractions.Fraction(1, 90000)
        ctx.framerate = fractions.Fraction(rate_hz).limit_denominator(1000)
        ctx.bit_rate = bitrate_bps
        ctx.thread_count = threads
        ctx.gop_size = keyint
        ctx.max_b_frames = 0
        if codec == "h264":
            ctx.options = {"preset": "ultrafast", "tune": "zerolatency", "bf": "0", "g": str(keyint),
                           "x264-params": f"keyint={keyint}:min-keyint={keyint}:scenecut=0:repeat-headers=1"}
        else:
            ctx.options = {"preset": "ultrafast", "tune": "zerolatency",
                           "x265-params": f"keyint={keyint}:min-keyint={keyint}:scenecut=0:bframes=0:"
                                          f"repeat-headers=1:log-level=error:pools={threads}:frame-threads=1"}
        ctx.open()
        self._ctx = ctx
        self.frames = 0

    @property
    def time_base(self) -> fractions.Fraction:
        return fractions.Fraction(1, 90000)

    def encode(self, frame_bgr: Image, stamp: FrameStamp | None = None,
               pts: int | None = None) -> list[tuple[int, bool, bytes]]:
        """Encode one frame; (pts, key frame, access unit) of each packet that comes out (one,
        with no B-frames).  ``pts`` in 1/90000 s (default: the frame count at ``rate_hz``)."""
        if frame_bgr.shape[:2] != (self.height_px, self.width_px) or frame_bgr.dtype != np.uint8:
            raise ValueError(f"frame_bgr: expected uint8 {self.width_px}x{self.height_px}, got "
                             f"{frame_bgr.dtype} {frame_bgr.shape[1]}x{frame_bgr.shape[0]}")
        frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(frame_bgr), format="bgr24")
        frame.pts = pts if pts is not None else round(self.frames * 90000 / self.rate_hz)
        frame.time_base = self.time_base
        self.frames += 1
        out = []
        for packet in self._ctx.encode(frame):
            data = bytes(packet)
            if stamp is not None:
                data = insert_sei(data, stamp.pack(), self.codec)
            if self.trailing_aud:
                data += AUD[self.codec]
            out.append((int(packet.pts), bool(packet.is_keyframe), data))
        return out

    def close(self) -> None:
        try:
            self._ctx.encode(None)
        except (av.error.EOFError, ValueError):  # already flushed
            pass


class VideoDecoder:
    """Annex B access units in, BGR frames out (one thread by default: a one-core figure)."""

    def __init__(self, codec: str = "h264", *, threads: int = 1) -> None:
        _, decoder_name = _codec_names(codec)
        self.codec = codec
        ctx: Any = av.CodecContext.create(decoder_name, "r")
        ctx.thread_count = threads
        ctx.thread_type = "SLICE" if threads > 1 else "NONE"
        self._ctx = ctx
        self.errors = 0

    def decode(self, data: bytes) -> list[Image]:
        """The frames one access unit completes (none before the first key frame)."""
        try:
            frames = self._ctx.decode(av.Packet(data))
        except av.error.InvalidDataError as exc:
            self.errors += 1
            log.debug("undecodable access unit: %s", exc)
            return []
        return [f.to_ndarray(format="bgr24") for f in frames]


def compress_roundtrip(frames: Iterable[Image], *, bitrate_bps: int = 2_000_000, rate_hz: float = 10.0,
                       codec: str = "h264", keyint: int = 10) -> list[Image]:
    """Encode ``frames`` (all of one even size) as one stream and decode it again: what a receiver
    sees of them at that bit rate (blocking, blur), in order, one output per input."""
    frames = list(frames)
    if not frames:
        return []
    h, w = frames[0].shape[:2]
    enc = VideoEncoder(w, h, codec=codec, rate_hz=rate_hz, bitrate_bps=bitrate_bps, keyint=keyint)
    dec = VideoDecoder(codec)
    out: list[Image] = []
    for f in frames:
        for _pts, _key, au in enc.encode(f):
            out.extend(dec.decode(au))
    enc.close()
    if len(out) != len(frames):
        raise RuntimeError(f"compress_roundtrip: {len(frames)} frames in, {len(out)} out")
    return out


__all__ = [
    "AUD",
    "CODECS",
    "STAMP_UUID",
    "STAMP_VERSION",
    "FrameStamp",
    "VideoDecoder",
    "VideoEncoder",
    "compress_roundtrip",
    "escape_rbsp",
    "find_stamp",
    "insert_sei",
    "sei_nal",
    "split_nal_units",
    "unescape_rbsp",
]

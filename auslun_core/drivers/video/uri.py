"""Video stream addresses: the URIs of ``--video``, the SDP of an RTP stream, and how a stream
maps onto MAVLink's VIDEO_STREAM_INFORMATION.

=====================  ==========================================================  ===============
URI                    what it is                                                  MAVLink type
=====================  ==========================================================  ===============
``udp://HOST:PORT``    MPEG-TS over UDP (the sender sends to HOST:PORT; the        MPEG_TS (3),
                       receiver listens on HOST:PORT)                              uri = the port
``rtp://HOST:PORT``    RTP (RFC 6184 H.264 / RFC 7798 H.265, payload type 96)      RTPUDP (1),
                       over UDP, described by an SDP file                          uri = the port
``rtsp://HOST:PORT/P`` RTSP: the stream is asked for (DESCRIBE/SETUP/PLAY); RTP     RTSP (0),
                       over TCP (interleaved) by default, over UDP on request      uri = the URI
``FILE.sdp``           an SDP file (what ``rtp://`` writes or a camera gives)      --
=====================  ==========================================================  ===============

As QGroundControl does, a receiver that takes the stream from VIDEO_STREAM_INFORMATION
(:func:`uri_from_advert`) listens on the advertised port for RTPUDP and MPEG_TS and opens the
URI for RTSP; it listens on 127.0.0.1 unless told another host (the project never reaches for
another address by default).  The codec (H.264 or H.265) comes from the advert's ``encoding``.
"""

from __future__ import annotations

import ipaddress
from dataclasses import dataclass
from urllib.parse import urlsplit

SCHEMES = ("udp", "rtp", "rtsp")
#: The RTP payload type of the stream (dynamic), as FFmpeg's RTP muxer uses by default.
RTP_PAYLOAD_TYPE = 96
#: MAVLink VIDEO_STREAM_TYPE by scheme.
MAVLINK_STREAM_TYPES = {"rtsp": 0, "rtp": 1, "udp": 3}
#: MAVLink VIDEO_STREAM_ENCODING by codec.
MAVLINK_ENCODINGS = {"h264": 1, "h265": 2}


@dataclass(frozen=True)
class StreamUri:
    """A parsed stream address (the table in the module docstring)."""

    scheme: str
    host: str
    port: int
    path: str = ""
    sdp_path: str | None = None

    @property
    def text(self) -> str:
        if self.sdp_path is not None and self.scheme == "sdp":
            return self.sdp_path
        return f"{self.scheme}://{self.host}:{self.port}{self.path}"

    @property
    def is_loopback(self) -> bool:
        if self.host == "localhost":
            return True
        try:
            return ipaddress.ip_address(self.host).is_loopback
        except ValueError:
            return False


def parse_stream_uri(uri: str, *, allow_any_port: bool = False) -> StreamUri:
    """Parse ``udp://``, ``rtp://`` or ``rtsp://`` addresses, or an ``.sdp`` file path.

    Args:
        uri: the address.
        allow_any_port: accept port 0 (a sender or server that binds any free port).

    Raises:
        ValueError: naming the part (scheme, host, port, path) that is wrong.
    """
    if not isinstance(uri, str) or not uri.strip():
        raise ValueError(f"uri: expected a stream address such as udp://127.0.0.1:5600, got {uri!r}")
    uri = uri.strip()
    if "://" not in uri:
        if uri.endswith(".sdp"):
            return StreamUri("sdp", "", 0, sdp_path=uri)
        raise ValueError(f"scheme: expected one of {', '.join(s + '://' for s in SCHEMES)} or an .sdp file, "
                         f"got {uri!r}")
    parts = urlsplit(uri)
    if parts.scheme not in SCHEMES:
        raise ValueError(f"scheme: expected one of {', '.join(s + '://' for s in SCHEMES)}, got {parts.scheme!r} "
                         f"in {uri!r} (the old tcp: JPEG transport is retired)")
    host = parts.hostname or ""
    if not host or any(c.isspace() for c in host):
        raise ValueError(f"host: expected {parts.scheme}://HOST:PORT with a host name or IPv4 address, got {uri!r}")
    try:
        port = parts.port
    except ValueError:
        port = None
    if port is None:
        if parts.scheme == "rtsp":
            port = 554
        else:
            raise ValueError(f"port: expected {parts.scheme}://HOST:PORT with a port 1-65535, got {uri!r}")
    if not (0 if allow_any_port else 1) <= port <= 65535:
        raise ValueError(f"port: must be {0 if allow_any_port else 1}-65535, got {port} in {uri!r}")
    path = parts.path
    if parts.scheme == "rtsp":
        if not path or path == "/":
            raise ValueError(f"path: an RTSP address needs a stream path (e.g. /main.264), got {uri!r}")
    elif path not in ("", "/"):
        raise ValueError(f"path: {parts.scheme}:// takes no path, got {path!r} in {uri!r}")
    return StreamUri(parts.scheme, host, port, path if parts.scheme == "rtsp" else "")


def sdp_text(host: str, port: int, codec: str = "h264", *, name: str = "AUSLUN camera") -> str:
    """The SDP of an RTP stream sent to ``host:port`` (parameter sets in-band, so none here)."""
    if codec not in MAVLINK_ENCODINGS:
        raise ValueError(f"codec: expected one of {sorted(MAVLINK_ENCODINGS)}, got {codec!r}")
    rtpmap = "H264/90000" if codec == "h264" else "H265/90000"
    lines = ["v=0", f"o=- 0 0 IN IP4 {host}", f"s={name}", f"c=IN IP4 {host}", "t=0 0",
             f"m=video {port} RTP/AVP {RTP_PAYLOAD_TYPE}", f"a=rtpmap:{RTP_PAYLOAD_TYPE} {rtpmap}"]
    if codec == "h264":
        lines.append(f"a=fmtp:{RTP_PAYLOAD_TYPE} packetization-mode=1")
    return "\r\n".join(lines) + "\r\n"


def advert_uri(uri: StreamUri) -> str:
    """What VIDEO_STREAM_INFORMATION.uri carries: the port for RTPUDP and MPEG_TS, the URI for RTSP."""
    return uri.text if uri.scheme == "rtsp" else str(uri.port)


def uri_from_advert(stream_type: int, uri: str, *, listen_host: str = "127.0.0.1") -> str:
    """The address a receiver opens for an advertised stream (QGroundControl's mapping).

    Raises:
        ValueError: a stream type this receiver does not take, or a URI field that is not a port
            where a port is meant.
    """
    text = uri.strip()
    if stream_type == MAVLINK_STREAM_TYPES["rtsp"]:
        return parse_stream_uri(text).text
    scheme = {MAVLINK_STREAM_TYPES["rtp"]: "rtp", MAVLINK_STREAM_TYPES["udp"]: "udp"}.get(stream_type)
    if scheme is None:
        raise ValueError(f"type: stream type {stream_type} is not RTSP (0), RTPUDP (1) or MPEG_TS (3)")
    if "://" in text:  # some cameras put a whole URI here: take its port
        port = parse_stream_uri(text).port
    elif text.isdigit() and 1 <= int(text) <= 65535:
        port = int(text)
    else:
        raise ValueError(f"uri: expected the port number for stream type {stream_type}, got {uri!r}")
    return f"{scheme}://{listen_host}:{port}"


__all__ = [
    "MAVLINK_ENCODINGS",
    "MAVLINK_STREAM_TYPES",
    "RTP_PAYLOAD_TYPE",
    "SCHEMES",
    "StreamUri",
    "advert_uri",
    "parse_stream_uri",
    "sdp_text",
    "uri_from_advert",
]

"""The camera side of the video: frames encoded as H.264/H.265 with their stamps and sent as a
camera sends them (MPEG-TS over UDP, RTP with an SDP, or RTSP).

:meth:`StreamSender.publish` never blocks the caller: the frame and its
:class:`~auslun_core.drivers.video.codec.FrameStamp` go into a one-frame slot; an encoder thread
encodes the newest frame (a frame replaced before it was encoded is counted in
``frames_replaced``) and writes the access unit to the output:

- ``udp://HOST:PORT``: PyAV's MPEG-TS muxer on FFmpeg's UDP protocol (1316-byte datagrams,
  seven TS packets each), sent to HOST:PORT;
- ``rtp://HOST:PORT``: PyAV's RTP muxer (payload type 96, 1200-byte packets), and the SDP written
  to ``sdp_path`` (default: a temporary file; see :attr:`StreamSender.sdp_path`);
- ``rtsp://HOST:PORT/PATH``: RTP as above to a loopback port, re-served as RTSP by a small
  gst-rtsp-server relay (:mod:`auslun_core.drivers.video.rtsp_relay`, run by the system Python
  with GStreamer's introspection bindings).  :func:`rtsp_available` says whether this machine
  has them (Debian: ``gir1.2-gst-rtsp-server-1.0 python3-gi gstreamer1.0-plugins-good``).

Timestamps: pts = the sender's own wall clock at hand-over (:meth:`StreamSender.publish`) in
1/90000 s, strictly increasing, as a camera's RTP clock runs; the capture time on the vehicle
clock travels in the SEI frame stamp.  (With pts on the vehicle clock, a simulated vehicle at x2
made the RTP timestamps run at twice the wall rate, and GStreamer's RTSP relay, which paces its
output on them, delayed frames by 430 ms median, up to 1 s; on wall time it adds ~30 ms.)
"""

from __future__ import annotations

import fractions
import logging
import math
import os
import socket
import subprocess
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import av

from auslun_core.drivers.video.advert import VideoStreamInfo
from auslun_core.drivers.video.codec import FrameStamp, VideoEncoder
from auslun_core.drivers.video.image import Image
from auslun_core.drivers.video.uri import MAVLINK_STREAM_TYPES, advert_uri, parse_stream_uri, sdp_text

log = logging.getLogger(__name__)

#: The Python that runs the RTSP relay (GStreamer's bindings are Debian packages of it).
SYSTEM_PYTHON = "/usr/bin/python3"
_RELAY = Path(__file__).with_name("rtsp_relay.py")


def rtsp_available() -> tuple[bool, str]:
    """(True, "") when the RTSP relay can run here, else (False, the reason)."""
    if not os.path.exists(SYSTEM_PYTHON):
        return False, f"{SYSTEM_PYTHON} is missing"
    probe = ("import gi; gi.require_version('Gst', '1.0'); gi.require_version('GstRtspServer', '1.0'); "
             "from gi.repository import Gst, GstRtspServer; Gst.init(None); "
             "assert Gst.ElementFactory.find('rtph264pay') and Gst.ElementFactory.find('udpsrc')")
    try:
        res = subprocess.run([SYSTEM_PYTHON, "-c", probe], capture_output=True, timeout=20, check=False)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return False, f"{SYSTEM_PYTHON} cannot be run: {exc}"
    if res.returncode != 0:
        tail = res.stderr.decode(errors="replace").strip().splitlines()[-1:] or ["?"]
        return False, ("gst-rtsp-server is not installed (Debian: apt-get install gir1.2-gst-rtsp-server-1.0 "
                       f"python3-gi gstreamer1.0-plugins-good): {tail[0]}")
    return True, ""


def _free_udp_port(host: str = "127.0.0.1") -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


class StreamSender:
    """Encodes published frames and sends them to ``uri`` (the module docstring).

    Args:
        uri: ``udp://``, ``rtp://`` or ``rtsp://`` address (port 0 for RTSP: any free port).
        width_px, height_px: the frame size.
        codec: ``h264`` or ``h265``.
        rate_hz: nominal frame rate (the advert's).
        bitrate_bps: the encoder's target bit rate.
        keyint: frames between key frames (default: one second of frames, at least 2).
        sdp_path: where ``rtp://`` writes its SDP (default: a temporary file, removed on close).
        stamp_frames: write the frame stamps (SEI); False: a stream as a third-party camera sends it.

    The output is opened in the constructor (:class:`OSError` if it cannot be, :class:`ValueError`
    on a bad address); :meth:`start` starts the encoder thread.
    """

    def __init__(self, uri: str, width_px: int, height_px: int, *, codec: str = "h264", rate_hz: float = 5.0,
                 bitrate_bps: int = 2_000_000, keyint: int | None = None, sdp_path: str | None = None,
                 stamp_frames: bool = True) -> None:
        self.uri = parse_stream_uri(uri, allow_any_port=True)
        if self.uri.scheme == "sdp":
            raise ValueError("uri: a sender takes udp://, rtp:// or rtsp://, not an SDP file")
        if self.uri.scheme != "rtsp" and self.uri.port == 0:
            raise ValueError(f"port: {self.uri.scheme}:// sends to a port, 0 is not one")
        self.codec = codec
        self.stamp_frames = stamp_frames
        self.rate_hz = float(rate_hz)
        keyint = keyint if keyint is not None else max(2, round(rate_hz))
        self._encoder = VideoEncoder(width_px, height_px, codec=codec, rate_hz=rate_hz, bitrate_bps=bitrate_bps,
                                     keyint=keyint)
        self.width_px, self.height_px = width_px, height_px
        self._relay: subprocess.Popen[bytes] | None = None
        self._tmp_sdp: str | None = None
        self.sdp_path: str | None = None
        self.frames_published = self.frames_encoded = self.frames_replaced = self.send_errors = 0
        self.bytes_sent = 0
        self.encode_s_total = 0.0
        self._last_pts = -1
        self._t0: float | None = None
        self._cond = threading.Condition()
        self._raw: tuple[float, Image, FrameStamp | None, float] | None = None  # ..., wall time of hand-over
        self._stop = False
        self._out: Any = None
        self._stream: Any = None
        self._open_output(sdp_path)
        self._thread = threading.Thread(target=self._run, name=f"video-send {self.uri.text}", daemon=True)
        self._started = False

    # ------------------------------------------------------------------ output
    def _open_output(self, sdp_path: str | None) -> None:
        u = self.uri
        if u.scheme == "udp":
            self._mux_open(f"udp://{u.host}:{u.port}?pkt_size=1316", "mpegts",
                           {"mpegts_flags": "resend_headers", "omit_video_pes_length": "0", "max_delay": "0",
                            "flush_packets": "1"})
            return
        rtp_host, rtp_port = u.host, u.port
        if u.scheme == "rtsp":
            ok, why = rtsp_available()
            if not ok:
                raise OSError(f"rtsp: cannot serve RTSP here: {why}")
            rtp_host, rtp_port = "127.0.0.1", _free_udp_port()
        self._mux_open(f"rtp://{rtp_host}:{rtp_port}?pkt_size=1200", "rtp", {})
        text = sdp_text(rtp_host, rtp_port, self.codec)
        if u.scheme == "rtp":
            if sdp_path is None:
                fd, sdp_path = tempfile.mkstemp(prefix="auslun-", suffix=".sdp")
                os.close(fd)
                self._tmp_sdp = sdp_path
            Path(sdp_path).write_text(text)
            self.sdp_path = sdp_path
            return
        self._start_relay(rtp_port)

    def _mux_open(self, url: str, fmt: str, options: dict[str, str]) -> None:
        try:
            out: Any = av.open(url, "w", format=fmt, options=options)
        except av.error.FFmpegError as exc:
            raise OSError(f"{self.uri.text}: cannot open the output: {exc}") from exc
        # a stream for packets encoded already (no second encoder behind it)
        stream = out.add_mux_stream("h264" if self.codec == "h264" else "hevc",
                                    rate=fractions.Fraction(self.rate_hz).limit_denominator(1000),
                                    width=self.width_px, height=self.height_px,
                                    time_base=fractions.Fraction(1, 90000))
        self._out, self._stream = out, stream

    def _start_relay(self, rtp_port: int) -> None:
        u = self.uri
        cmd = [SYSTEM_PYTHON, str(_RELAY), "--host", u.host, "--port", str(u.port), "--path", u.path,
               "--rtp-port", str(rtp_port), "--codec", self.codec]
        self._relay = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        assert self._relay.stdout is not None
        line = self._relay.stdout.readline().decode(errors="replace").strip()  # "ready rtsp://..." or nothing
        if not line.startswith("ready "):
            self._relay.kill()
            err = self._relay.stderr.read().decode(errors="replace") if self._relay.stderr else ""
            raise OSError(f"rtsp: the relay did not start: {line or err.strip()[-300:]}")
        self.uri = parse_stream_uri(line.split(" ", 1)[1])
        log.info("RTSP relay serving %s (RTP from 127.0.0.1:%d)", self.uri.text, rtp_port)

    @property
    def address(self) -> str:
        """The address a receiver opens (the real port for RTSP when 0 was asked; the SDP file
        for RTP)."""
        if self.uri.scheme == "rtp" and self.sdp_path is not None:
            return self.sdp_path
        return self.uri.text

    def advert(self, hfov_deg: float = 0.0) -> VideoStreamInfo:
        """What the camera says about this stream in VIDEO_STREAM_INFORMATION."""
        return VideoStreamInfo(uri=advert_uri(self.uri), frame_rate_hz=self.rate_hz, width_px=self.width_px,
                               height_px=self.height_px, hfov_deg=hfov_deg,
                               stream_type=MAVLINK_STREAM_TYPES[self.uri.scheme], encoding=self.codec,
                               bitrate_bps=self._encoder.bitrate_bps)

    @property
    def encode_ms_mean(self) -> float:
        return 1e3 * self.encode_s_total / self.frames_encoded if self.frames_encoded else 0.0

    # ------------------------------------------------------------------ frames
    def start(self) -> StreamSender:
        if not self._started:
            self._started = True
            self._thread.start()
        return self

    def publish(self, t_s: float, frame_bgr: Image, stamp: FrameStamp | None = None) -> None:
        """Hand over the frame taken at ``t_s`` (vehicle clock, s); never blocks.  ``stamp``
        defaults to one with the time alone."""
        if not math.isfinite(t_s):
            raise ValueError(f"t_s: must be finite, got {t_s!r}")
        with self._cond:
            if self._raw is not None:
                self.frames_replaced += 1
            self._raw = (float(t_s), frame_bgr, stamp, time.monotonic())
            self.frames_published += 1
            self._cond.notify()

    def _run(self) -> None:
        while True:
            with self._cond:
                while self._raw is None and not self._stop:
                    self._cond.wait(0.5)
                if self._stop:
                    return
                assert self._raw is not None
                (t_s, frame, stamp, wall_s), self._raw = self._raw, None
            try:
                self._send(t_s, frame, stamp or FrameStamp(self.frames_encoded, t_s), wall_s)
            except Exception:  # a bad frame or a send error: count it, keep serving
                self.send_errors += 1
                log.exception("video frame at t=%.3f s not sent", t_s)

    def _send(self, t_s: float, frame: Image, stamp: FrameStamp, wall_s: float) -> None:
        if self._t0 is None:
            self._t0 = wall_s
        pts = max(self._last_pts + 1, round((wall_s - self._t0) * 90000))
        self._last_pts = pts
        t0 = time.perf_counter()
        units = self._encoder.encode(frame, stamp if self.stamp_frames else None, pts)
        self.encode_s_total += time.perf_counter() - t0
        for p_pts, key, data in units:
            packet: Any = av.Packet(data)
            packet.pts = packet.dts = p_pts
            packet.time_base = fractions.Fraction(1, 90000)
            packet.stream = self._stream
            packet.is_keyframe = key
            try:
                self._out.mux(packet)
            except av.error.FFmpegError as exc:  # e.g. ECONNREFUSED from a UDP peer not listening yet
                self.send_errors += 1
                log.debug("video send: %s", exc)
                continue
            self.bytes_sent += len(data)
        self.frames_encoded += 1

    def close(self) -> None:
        with self._cond:
            self._stop = True
            self._cond.notify()
        if self._thread.is_alive():
            self._thread.join(timeout=3.0)
        self._encoder.close()
        if self._out is not None:
            try:
                self._out.close()
            except av.error.FFmpegError as exc:
                log.debug("video output close: %s", exc)
            self._out = None
        if self._relay is not None:
            self._relay.terminate()
            try:
                self._relay.wait(timeout=3.0)
            except subprocess.TimeoutExpired:
                self._relay.kill()
            for pipe in (self._relay.stdout, self._relay.stderr):
                if pipe is not None:
                    pipe.close()
            self._relay = None
        if self._tmp_sdp is not None:
            Path(self._tmp_sdp).unlink(missing_ok=True)
            self._tmp_sdp = None

    def __enter__(self) -> StreamSender:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()


__all__ = ["SYSTEM_PYTHON", "StreamSender", "rtsp_available"]

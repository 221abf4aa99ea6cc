"""The GCS side of the video: a PyAV reader of RTSP, RTP (SDP) or MPEG-TS/UDP, H.264 or H.265,
that keeps the newest decoded frame and stamps it with its capture time.

:class:`StreamSource` is the :class:`~auslun_core.drivers.video.detector.FrameSource` of the
vision detector.  Its thread opens the stream with low-latency options (``fflags=nobuffer``,
``flags=low_delay``, a small probe, no RTP reordering queue; RTSP over TCP unless
``rtsp_transport="udp"``), demuxes and decodes packet by packet, and keeps only the newest frame:

- ``frames_dropped``: decoded frames replaced before anyone took them (the detector was busy);
- ``frames_lost``: frames the camera stamped but that never decoded here (gaps in the stamp
  counter: datagrams lost, or the wait for a key frame after joining);
- ``join_discards``: packets that could not decode before the first frame of a connection (a
  receiver that joins a live stream mid-GOP has no parameter sets or reference yet: normal, and
  not a fault); ``decode_errors``: undecodable packets after that first frame (loss or corruption);
- ``corrupt_frames``: frames the decoder made from damaged data and flagged corrupt (FFmpeg
  conceals the damage; they are passed on like the others, since a frame with a lost slice is
  mostly sound and the estimators gate what is off, and counted);
- ``read_errors``: anything else that broke a connection's reading (the stream is closed and
  opened again, as after a stream error; never the end of the thread);
- while errors go on, one log line every ``ERROR_LOG_EVERY_S`` sums them up;
- a stream that fails to open, errors, or stays silent for ``read_timeout_s`` is closed and opened
  again after a back-off that doubles from ``backoff_min_s`` to ``backoff_max_s`` (reset by a
  decoded frame).  :attr:`StreamSource.state` is ``connecting``, ``streaming``, ``stalled`` (open
  but no frame for ``stall_s``), ``backoff`` or ``closed``.

Capture time
============
Each frame's time, on the vehicle clock, comes from the best means the stream offers
(:attr:`StreamSource.timing`):

1. ``sei``: the camera's :class:`~auslun_core.drivers.video.codec.FrameStamp` in the access unit
   (the simulated camera writes one).  The transport latency is then measured as the vehicle clock
   at arrival minus the stamp, and kept (median of the last 50) for the fallback.
2. ``arrival``: the vehicle clock at arrival minus the latency: the measured one when stamps were
   seen earlier, else ``latency_s`` (configured; 0.1 s by default, a typical camera-to-GCS
   figure for zero-latency H.264 on a local link).

The vehicle clock is ``clock()`` (e.g. the MAVLink link's autopilot time); without one, the
monotonic clock of this process.  RTCP sender reports would give a third means between these two
(RTP timestamp to NTP wall time), but FFmpeg keeps them inside its RTP demuxer and PyAV does not
expose them, so they are not used (the README says so).  MISB ST 0601 KLV is not read either:
the cameras this project targets do not send it.
"""

from __future__ import annotations

import logging
import math
import os
import statistics
import tempfile
import threading
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol

import av

from auslun_core.drivers.video.codec import FrameStamp, find_stamp
from auslun_core.drivers.video.image import Image
from auslun_core.drivers.video.uri import StreamUri, parse_stream_uri, sdp_text

log = logging.getLogger(__name__)

#: FFmpeg options for a live, low-latency input.
LOW_LATENCY_OPTIONS = {"fflags": "nobuffer+discardcorrupt", "flags": "low_delay", "probesize": "262144",
                       "analyzeduration": "1000000", "max_delay": "0", "reorder_queue_size": "0"}
STATES = ("connecting", "streaming", "stalled", "backoff", "closed")
ERROR_LOG_EVERY_S = 10.0


class PacketSink(Protocol):
    """What takes the stream's packets as they are demuxed (:meth:`StreamSource.record`)."""

    def packet(self, stream: Any, packet: Any) -> None: ...


class _StreamEnd(Exception):
    """The stream ended or carries no video: close and open again."""


class StreamSource:
    """Reads a camera stream, keeps the newest frame (the module docstring).

    Args:
        uri: ``udp://HOST:PORT`` (MPEG-TS; listened on at HOST:PORT), ``rtp://HOST:PORT`` (an SDP
            for it is written here), an ``.sdp`` file, or ``rtsp://HOST:PORT/PATH``.
        codec: ``h264`` or ``h265`` (what an ``rtp://`` SDP says; others find it in the stream).
        clock: the vehicle clock now (s); None: this process's monotonic clock.
        rtsp_transport: ``tcp`` (interleaved, default) or ``udp``.
        open_timeout_s, read_timeout_s: FFmpeg's open and read time-outs.
        backoff_min_s, backoff_max_s: the reconnect back-off range.
        stall_s: no frame for this long while open: state ``stalled``.
        latency_s: transport latency assumed before any stamp was seen.
    """

    def __init__(self, uri: str, *, codec: str = "h264", clock: Callable[[], float] | None = None,
                 rtsp_transport: str = "tcp", open_timeout_s: float = 5.0, read_timeout_s: float = 3.0,
                 backoff_min_s: float = 0.25, backoff_max_s: float = 5.0, stall_s: float = 2.0,
                 latency_s: float = 0.1) -> None:
        self.uri: StreamUri = parse_stream_uri(uri)
        if codec not in ("h264", "h265"):
            raise ValueError(f"codec: expected h264 or h265, got {codec!r}")
        if rtsp_transport not in ("tcp", "udp"):
            raise ValueError(f"rtsp_transport: expected tcp or udp, got {rtsp_transport!r}")
        for name, value in (("open_timeout_s", open_timeout_s), ("read_timeout_s", read_timeout_s),
                            ("backoff_min_s", backoff_min_s), ("backoff_max_s", backoff_max_s),
                            ("stall_s", stall_s)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name}: must be > 0, got {value!r}")
        if backoff_max_s < backoff_min_s:
            raise ValueError(f"backoff_max_s: must be >= backoff_min_s ({backoff_min_s}), got {backoff_max_s}")
        if not (math.isfinite(latency_s) and 0 <= latency_s < 10):
            raise ValueError(f"latency_s: must be in [0, 10) s, got {latency_s!r}")
        self.codec = codec
        self.address = self.uri.text
        self.rtsp_transport = rtsp_transport
        self.open_timeout_s, self.read_timeout_s = open_timeout_s, read_timeout_s
        self.backoff_min_s, self.backoff_max_s = backoff_min_s, backoff_max_s
        self.stall_s = stall_s
        self.default_latency_s = latency_s
        self._clock = clock if clock is not None else time.monotonic
        self._cond = threading.Condition()
        self._latest: tuple[float, Image, int] | None = None
        self._taken = True
        self._stop = threading.Event()
        self._container: Any = None
        self._sdp_tmp: str | None = None
        self._state = "connecting"
        self._last_frame_wall: float | None = None
        self._rx_times: deque[float] = deque(maxlen=30)
        self._latencies: deque[float] = deque(maxlen=50)
        self._last_stamp_counter: int | None = None
        self.frames = self.frames_dropped = self.frames_lost = self.decode_errors = self.join_discards = 0
        self.corrupt_frames = self.read_errors = 0
        self._errors_logged: tuple[float, int] = (time.monotonic(), 0)  # (when, error total then)
        self._logged_decode = self._logged_corrupt = 0
        self.connects = self.connect_failures = self.stream_errors = 0
        self.stamped_frames = 0
        self.timing = "none"
        self.width_px = self.height_px = 0
        self.last_error = ""
        self._thread = threading.Thread(target=self._run, name=f"video-source {self.address}", daemon=True)
        self._started = False
        self._recorder: PacketSink | None = None

    # ------------------------------------------------------------------ FrameSource
    def start(self) -> StreamSource:
        if not self._started:
            self._started = True
            self._thread.start()
        return self

    def latest(self) -> tuple[float, Image, int] | None:
        """(capture time s on the vehicle clock, BGR frame, frame number) of the newest frame."""
        with self._cond:
            self._taken = True
            return self._latest

    def wait_newer(self, seen: int, timeout_s: float) -> tuple[int, float, Image, int] | None:
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while self.frames <= seen or self._latest is None:
                left = deadline - time.monotonic()
                if left <= 0 or self._stop.is_set():
                    return None
                self._cond.wait(left)
            self._taken = True
            t_s, frame, counter = self._latest
            return self.frames, t_s, frame, counter

    def record(self, sink: PacketSink | None) -> None:
        """Give every packet received from now on, still compressed, to ``sink`` (e.g. a
        :class:`~auslun_core.drivers.video.recording.TsRecorder`); None: stop."""
        self._recorder = sink

    # ------------------------------------------------------------------ status
    @property
    def state(self) -> str:
        st = self._state
        if st == "streaming" and (self._last_frame_wall is None
                                  or time.monotonic() - self._last_frame_wall > self.stall_s):
            return "stalled"
        return st

    @property
    def connected(self) -> bool:
        return self.state == "streaming"

    @property
    def fps(self) -> float:
        """Frames decoded per wall second over the last 30."""
        with self._cond:
            times = list(self._rx_times)
        if len(times) < 2 or times[-1] <= times[0]:
            return 0.0
        return (len(times) - 1) / (times[-1] - times[0])

    @property
    def latency_s(self) -> float:
        """The transport latency in use: the median of the measured ones, else the default."""
        with self._cond:
            lat = list(self._latencies)
        return statistics.median(lat) if lat else self.default_latency_s

    @property
    def latency_measured(self) -> bool:
        with self._cond:
            return bool(self._latencies)

    def status(self) -> dict[str, Any]:
        """For ``/api/health`` and the console: link state, timing means and counters."""
        age = None if self._last_frame_wall is None else round(time.monotonic() - self._last_frame_wall, 3)
        return {"uri": self.address, "state": self.state, "codec": self.codec,
                "size": [self.width_px, self.height_px], "frames": self.frames, "fps": round(self.fps, 2),
                "frames_dropped": self.frames_dropped, "frames_lost": self.frames_lost,
                "decode_errors": self.decode_errors, "corrupt_frames": self.corrupt_frames,
                "read_errors": self.read_errors, "join_discards": self.join_discards, "connects": self.connects,
                "connect_failures": self.connect_failures, "stream_errors": self.stream_errors,
                "timing": self.timing, "latency_ms": round(1e3 * self.latency_s, 1),
                "latency_measured": self.latency_measured, "last_frame_age_s": age, "last_error": self.last_error}

    def close(self) -> None:
        self._stop.set()
        with self._cond:
            self._cond.notify_all()
        if self._thread.is_alive():
            self._thread.join(timeout=self.read_timeout_s + 3.0)
        self._state = "closed"
        if self._sdp_tmp is not None:
            Path(self._sdp_tmp).unlink(missing_ok=True)
            self._sdp_tmp = None

    def __enter__(self) -> StreamSource:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ thread
    def _open_args(self) -> tuple[str, str | None, dict[str, str]]:
        u = self.uri
        opts = dict(LOW_LATENCY_OPTIONS)
        if u.scheme == "udp":
            return (f"udp://{u.host}:{u.port}?localaddr={u.host}&overrun_nonfatal=1&fifo_size=100000"
                    f"&buffer_size=4194304&timeout={int(self.read_timeout_s * 1e6)}", "mpegts", opts)
        if u.scheme == "rtsp":
            opts.update(rtsp_transport=self.rtsp_transport, timeout=str(int(self.open_timeout_s * 1e6)))
            return u.text, "rtsp", opts
        if u.scheme == "rtp":
            if self._sdp_tmp is None:
                fd, path = tempfile.mkstemp(prefix="auslun-rx-", suffix=".sdp")
                os.close(fd)
                Path(path).write_text(sdp_text(u.host, u.port, self.codec))
                self._sdp_tmp = path
            path = self._sdp_tmp
        else:
            assert u.sdp_path is not None
            path = u.sdp_path
        opts.update(protocol_whitelist="file,udp,rtp")
        return path, "sdp", opts

    def _run(self) -> None:
        backoff = self.backoff_min_s
        while not self._stop.is_set():
            self._state = "connecting"
            url, fmt, opts = self._open_args()
            try:
                container: Any = av.open(url, format=fmt, options=opts,
                                         timeout=(self.open_timeout_s, self.read_timeout_s))
            except (av.error.FFmpegError, OSError) as exc:
                self.connect_failures += 1
                self.last_error = f"open: {exc}"
                log.info("video %s: cannot open (%s); retry in %.2g s", self.address, exc, backoff)
                self._state = "backoff"
                self._stop.wait(backoff)
                backoff = min(self.backoff_max_s, 2 * backoff)
                continue
            self.connects += 1
            self._state = "streaming"
            self._last_frame_wall = time.monotonic()  # "stalled" counts from the open
            log.info("video %s opened", self.address)
            got_frame = False
            try:
                got_frame = self._read(container)
            except (av.error.FFmpegError, OSError, _StreamEnd) as exc:
                self.stream_errors += 1
                self.last_error = f"read: {exc}"
                log.info("video %s lost: %s", self.address, exc)
            except Exception as exc:  # damaged data that broke the reader: open the stream again
                self.read_errors += 1
                self.last_error = f"read: {type(exc).__name__}: {exc}"
                log.exception("video %s: reading failed; the stream is opened again", self.address)
            finally:
                try:
                    container.close()
                except (av.error.FFmpegError, OSError):
                    pass
            if got_frame:
                backoff = self.backoff_min_s
            if self._stop.is_set():
                break
            self._state = "backoff"
            self._stop.wait(backoff)
            backoff = min(self.backoff_max_s, 2 * backoff)

    def _read(self, container: Any) -> bool:
        if not container.streams.video:
            raise _StreamEnd("the stream has no video")
        stream = container.streams.video[0]
        stream.thread_type = "NONE"  # frame threads would hold frames back
        stream.codec_context.flags |= int(av.codec.context.Flags.low_delay)  # output each frame at once
        codec_name = stream.codec_context.name
        codec = "h265" if codec_name in ("hevc", "h265") else "h264"
        self.codec = codec  # what the stream says wins over what was configured
        got = False
        stamps: dict[int, FrameStamp] = {}
        for packet in container.demux(stream):
            if self._stop.is_set():
                return got
            if packet.size == 0:
                continue
            sink = self._recorder
            if sink is not None:
                sink.packet(stream, packet)
            stamp = find_stamp(bytes(packet), codec)
            if stamp is not None and packet.pts is not None:
                stamps[int(packet.pts)] = stamp
                if len(stamps) > 64:
                    stamps.pop(next(iter(stamps)))
            try:
                frames = packet.decode()
            except av.error.InvalidDataError as exc:
                if got:
                    self.decode_errors += 1
                    self._log_errors()
                else:  # joined mid-stream: no parameter sets or reference frame yet
                    self.join_discards += 1
                log.debug("video %s: undecodable packet: %s", self.address, exc)
                continue
            for frame in frames:
                if frame.is_corrupt:
                    self.corrupt_frames += 1
                    self._log_errors()
                st = stamps.pop(int(frame.pts), None) if frame.pts is not None else None
                self._publish(frame.to_ndarray(format="bgr24"), st)
                got = True
        raise _StreamEnd("end of stream")

    def _log_errors(self) -> None:
        """One warning for the first damaged packet or frame, then one every ``ERROR_LOG_EVERY_S``."""
        total = self.decode_errors + self.corrupt_frames
        when, then = self._errors_logged
        now = time.monotonic()
        if then == 0 or now - when >= ERROR_LOG_EVERY_S:
            self._errors_logged = (now, total)
            log.warning("video %s: damaged data: %d undecodable packets and %d corrupt frames since the last report "
                        "(%d and %d in all; %d frames lost)", self.address, self.decode_errors - self._logged_decode,
                        self.corrupt_frames - self._logged_corrupt, self.decode_errors, self.corrupt_frames,
                        self.frames_lost)
            self._logged_decode, self._logged_corrupt = self.decode_errors, self.corrupt_frames

    def _publish(self, img: Image, stamp: FrameStamp | None) -> None:
        now_v = self._clock()
        if stamp is not None:
            t_s = stamp.t_s
            self.timing = "sei"
            self.stamped_frames += 1
            if self._last_stamp_counter is not None:
                gap = (stamp.counter - self._last_stamp_counter - 1) & 0xFFFFFFFF
                if gap < 1 << 20:
                    self.frames_lost += gap
            self._last_stamp_counter = stamp.counter
            lat = now_v - t_s
            with self._cond:
                if 0 <= lat < 10:
                    self._latencies.append(lat)
        else:
            t_s = now_v - self.latency_s
            self.timing = "arrival"
        self.height_px, self.width_px = img.shape[:2]
        with self._cond:
            if not self._taken:
                self.frames_dropped += 1
            self.frames += 1
            self._latest = (t_s, img, self.frames)
            self._taken = False
            wall = time.monotonic()
            self._last_frame_wall = wall
            self._rx_times.append(wall)
            self._cond.notify_all()


__all__ = ["LOW_LATENCY_OPTIONS", "STATES", "PacketSink", "StreamSource"]

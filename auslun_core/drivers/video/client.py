"""The GCS side of the camera video: a TCP client that keeps the newest decoded frame.

A :class:`FrameStreamClient` connects to the vehicle's
:class:`~auslun_core.drivers.video.server.FrameStreamServer` (and reconnects every
``reconnect_s`` after a failure or a lost connection), decodes each frame of the
:mod:`~auslun_core.drivers.video.wire` format in its own thread and keeps the newest:
:meth:`FrameStreamClient.latest` gives ``(t_s, frame_bgr, counter)``, the frame time on the
vehicle clock.  It is the :class:`~auslun_core.drivers.video.detector.FrameSource` of the vision
detector.

A header that does not parse means the stream is out of step: the client counts it in
``header_errors`` and reconnects.  A payload that does not decode to the header's image is
counted in ``decode_errors`` and skipped (the stream stays in step).
"""

from __future__ import annotations

import logging
import math
import socket
import threading
import time
from collections import deque

from auslun_core.drivers.video.wire import (
    DEFAULT_ADDRESS,
    HEADER_BYTES,
    MAX_PAYLOAD_BYTES,
    FrameHeader,
    Image,
    decode_payload,
    parse_address,
)

log = logging.getLogger(__name__)


class _StreamError(Exception):
    """The stream is out of step (bad header): reconnect."""


class FrameStreamClient:
    """GCS side of the video transport: connects, reconnects, decodes, keeps the newest frame.

    Args:
        address: ``tcp:HOST:PORT`` of the vehicle's :class:`FrameStreamServer`.
        reconnect_s: wait between connection attempts.
        connect_timeout_s: time-out of one connection attempt.
        idle_timeout_s: a connection without a byte for this long is dropped and re-made.
        max_payload_bytes: larger frames are a header error.

    Counters: ``frames`` (decoded), ``decode_errors``, ``header_errors``, ``connects``,
    ``connect_failures``, ``frames_skipped`` (counter gaps: frames the server skipped for us).
    """

    def __init__(self, address: str = DEFAULT_ADDRESS, *, reconnect_s: float = 0.5, connect_timeout_s: float = 1.0,
                 idle_timeout_s: float = 5.0, max_payload_bytes: int = MAX_PAYLOAD_BYTES) -> None:
        self.host, self.port = parse_address(address)
        for name, value in (("reconnect_s", reconnect_s), ("connect_timeout_s", connect_timeout_s),
                            ("idle_timeout_s", idle_timeout_s)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name}: must be > 0, got {value!r}")
        self.address = f"tcp:{self.host}:{self.port}"
        self.reconnect_s = reconnect_s
        self.connect_timeout_s = connect_timeout_s
        self.idle_timeout_s = idle_timeout_s
        self.max_payload_bytes = max_payload_bytes
        self._cond = threading.Condition()
        self._latest: tuple[float, Image, int] | None = None
        self._stop = threading.Event()
        self._sock: socket.socket | None = None
        self.frames = 0
        self.decode_errors = 0
        self.header_errors = 0
        self.connects = 0
        self.connect_failures = 0
        self.frames_skipped = 0
        self.connected = False
        self._last_counter: int | None = None
        self._rx_times: deque[float] = deque(maxlen=30)
        self._thread = threading.Thread(target=self._run, name=f"video-client {self.address}", daemon=True)
        self._started = False

    def start(self) -> FrameStreamClient:
        if not self._started:
            self._started = True
            self._thread.start()
        return self

    def latest(self) -> tuple[float, Image, int] | None:
        with self._cond:
            return self._latest

    def wait_newer(self, seen: int, timeout_s: float) -> tuple[int, float, Image, int] | None:
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while self.frames <= seen or self._latest is None:
                left = deadline - time.monotonic()
                if left <= 0 or self._stop.is_set():
                    return None
                self._cond.wait(left)
            t_s, frame, counter = self._latest
            return self.frames, t_s, frame, counter

    @property
    def fps(self) -> float:
        """Frames received per wall second over the last 30 frames."""
        with self._cond:
            times = list(self._rx_times)
        if len(times) < 2 or times[-1] <= times[0]:
            return 0.0
        return (len(times) - 1) / (times[-1] - times[0])

    def close(self) -> None:
        self._stop.set()
        with self._cond:
            self._cond.notify_all()
            sock = self._sock
        if sock is not None:
            try:
                sock.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
        if self._thread.is_alive():
            self._thread.join(timeout=3.0)

    def __enter__(self) -> FrameStreamClient:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ thread
    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                sock = socket.create_connection((self.host, self.port), timeout=self.connect_timeout_s)
            except OSError as exc:
                self.connect_failures += 1
                log.debug("video connect to %s failed: %s", self.address, exc)
                self._stop.wait(self.reconnect_s)
                continue
            with self._cond:
                self._sock = sock
            self.connects += 1
            self.connected = True
            self._last_counter = None
            log.info("video stream %s connected", self.address)
            try:
                sock.settimeout(0.2)
                self._receive(sock)
            except _StreamError as exc:
                self.header_errors += 1
                log.warning("video stream %s out of step, reconnecting: %s", self.address, exc)
            except OSError as exc:
                log.info("video stream %s lost: %s", self.address, exc)
            finally:
                self.connected = False
                with self._cond:
                    self._sock = None
                sock.close()
            self._stop.wait(self.reconnect_s)

    def _recv_exact(self, sock: socket.socket, n: int) -> bytes:
        buf = bytearray()
        idle_since = time.monotonic()
        while len(buf) < n:
            if self._stop.is_set():
                raise ConnectionAbortedError("client closed")
            try:
                chunk = sock.recv(min(n - len(buf), 1 << 20))
            except TimeoutError:
                if time.monotonic() - idle_since > self.idle_timeout_s:
                    raise TimeoutError(f"no data for {self.idle_timeout_s:g} s") from None
                continue
            if not chunk:
                raise ConnectionResetError("server closed the connection")
            buf += chunk
            idle_since = time.monotonic()
        return bytes(buf)

    def _receive(self, sock: socket.socket) -> None:
        while not self._stop.is_set():
            raw = self._recv_exact(sock, HEADER_BYTES)
            try:
                header = FrameHeader.unpack(raw, max_payload_bytes=self.max_payload_bytes)
            except ValueError as exc:
                raise _StreamError(str(exc)) from None
            payload = self._recv_exact(sock, header.payload_len)
            try:
                img = decode_payload(header, payload)
            except ValueError as exc:
                self.decode_errors += 1
                log.warning("video frame %d dropped: %s", header.counter, exc)
                continue
            if self._last_counter is not None and header.counter > self._last_counter + 1:
                self.frames_skipped += header.counter - self._last_counter - 1
            self._last_counter = header.counter
            with self._cond:
                self._latest = (header.t_s, img, header.counter)
                self.frames += 1
                self._rx_times.append(time.monotonic())
                self._cond.notify_all()


__all__ = ["FrameStreamClient"]

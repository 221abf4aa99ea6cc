"""Camera video from the vehicle to the GCS over TCP (the detector on it: :mod:`auslun_core.drivers.video.detector`).

Transport
  A vehicle-side :class:`FrameStreamServer` listens on a TCP address written
  ``tcp:HOST:PORT`` (default ``tcp:127.0.0.1:5600``; port 0 on the server: any free port) and
  sends every connected client a stream of JPEG frames.  :meth:`FrameStreamServer.publish`
  never blocks the caller: it drops the raw frame into a one-frame slot; an encoder thread
  compresses the newest frame once (``cv2.imencode('.jpg')``) and hands the packet to one
  sender thread per client, whose slot again holds only the newest packet, so a slow client
  skips frames instead of queueing them (the kernel's send buffer is kept small for the same
  reason).  A client that does not take a frame within ``send_timeout_s`` is disconnected.

  The GCS-side :class:`FrameStreamClient` connects (and reconnects every ``reconnect_s`` after
  a failure or a lost connection), decodes each frame in its own thread and keeps the newest:
  :meth:`FrameStreamClient.latest` gives ``(t_s, frame_bgr, counter)``.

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

  A header that does not parse (wrong magic or version, zero size, oversized payload) means
  the stream is out of step: the client counts it in ``header_errors`` and reconnects.  A
  payload that does not decode to a ``height`` x ``width`` x 3 image is counted in
  ``decode_errors`` and skipped (the stream stays in step).

The camera advertises the stream over MAVLink as VIDEO_STREAM_INFORMATION (answer to
MAV_CMD_REQUEST_MESSAGE 269, see :mod:`auslun_core.drivers.vehicle_sim.mavlink_vehicle`);
:func:`request_video_stream` asks for it on a GCS link.
"""

from __future__ import annotations

import logging
import math
import socket
import struct
import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

log = logging.getLogger(__name__)

Image = NDArray[Any]  # uint8 BGR frames (OpenCV's stubs type them loosely)

MAGIC = b"AUVF"
VERSION = 1
HEADER = struct.Struct(">4sHHQqHHI")
HEADER_BYTES = HEADER.size  # 32
MAX_PAYLOAD_BYTES = 16 * 1024 * 1024
DEFAULT_ADDRESS = "tcp:127.0.0.1:5600"
#: The name the camera gives the stream in VIDEO_STREAM_INFORMATION.
STREAM_NAME = "auslun-jpeg-tcp-v1"


# --------------------------------------------------------------------------- wire format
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
    """The fixed 32-byte header in front of each JPEG (module docstring)."""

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


# --------------------------------------------------------------------------- vehicle side
class _ClientConn:
    """One connected client: a one-packet slot and its sender thread."""

    def __init__(self, sock: socket.socket, peer: str, send_timeout_s: float) -> None:
        self.sock = sock
        self.peer = peer
        self.sent = 0
        self.dropped = 0
        self.alive = True
        self._pending: bytes | None = None
        self._cond = threading.Condition()
        sock.settimeout(send_timeout_s)
        self.thread = threading.Thread(target=self._run, name=f"video-send {peer}", daemon=True)

    def offer(self, packet: bytes) -> None:
        with self._cond:
            if self._pending is not None:
                self.dropped += 1
            self._pending = packet
            self._cond.notify()

    def stop(self) -> None:
        with self._cond:
            self.alive = False
            self._cond.notify()
        try:
            self.sock.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass

    def _run(self) -> None:
        try:
            while True:
                with self._cond:
                    while self.alive and self._pending is None:
                        self._cond.wait(0.5)
                    if not self.alive:
                        return
                    packet, self._pending = self._pending, None
                assert packet is not None
                try:
                    self.sock.sendall(packet)
                except OSError as exc:  # timeout (a client that stopped reading), reset, closed
                    log.info("video client %s dropped: %s", self.peer, exc)
                    return
                self.sent += 1
        finally:
            self.alive = False
            self.sock.close()


class FrameStreamServer:
    """Vehicle side of the video transport (module docstring).

    Args:
        address: ``tcp:HOST:PORT`` to listen on (port 0: any free port, see :attr:`address`).
        jpeg_quality: JPEG quality 1-100.
        send_buffer_bytes: kernel send buffer per client (small: little stale video queued).
        send_timeout_s: a client that takes no data for this long is disconnected.
        max_clients: further connections are refused (closed at once).

    The socket is bound in the constructor (:class:`OSError` if the address is taken);
    :meth:`start` starts the threads; :meth:`close` (or the context manager) stops them and
    closes every socket.
    """

    def __init__(self, address: str = DEFAULT_ADDRESS, *, jpeg_quality: int = 85, send_buffer_bytes: int = 256 * 1024,
                 send_timeout_s: float = 5.0, max_clients: int = 8) -> None:
        host, port = parse_address(address, allow_any_port=True)
        if not (isinstance(jpeg_quality, int) and 1 <= jpeg_quality <= 100):
            raise ValueError(f"jpeg_quality: must be an integer 1-100, got {jpeg_quality!r}")
        if not (math.isfinite(send_timeout_s) and send_timeout_s > 0):
            raise ValueError(f"send_timeout_s: must be > 0, got {send_timeout_s!r}")
        self.jpeg_quality = jpeg_quality
        self.send_buffer_bytes = int(send_buffer_bytes)
        self.send_timeout_s = float(send_timeout_s)
        self.max_clients = int(max_clients)
        self._listen = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        try:
            self._listen.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            self._listen.bind((host, port))
            self._listen.listen(4)
            self._listen.settimeout(0.2)
        except OSError:
            self._listen.close()
            raise
        self.host = host
        self.port = int(self._listen.getsockname()[1])
        self._lock = threading.Condition()
        self._raw: tuple[int, float, Image] | None = None
        self._clients: list[_ClientConn] = []
        self._counter = 0
        self._stop = threading.Event()
        self.frames_published = 0
        self.frames_encoded = 0
        self.frames_replaced = 0  # published frames the encoder never saw (publish faster than encoding)
        self.encode_errors = 0
        self.clients_accepted = 0
        self.bytes_last_frame = 0
        self._threads = [threading.Thread(target=self._accept_loop, name="video-accept", daemon=True),
                         threading.Thread(target=self._encode_loop, name="video-encode", daemon=True)]
        self._started = False

    @property
    def address(self) -> str:
        """The bound address as a connection string (the real port when 0 was asked for)."""
        return f"tcp:{self.host}:{self.port}"

    @property
    def clients(self) -> int:
        """Currently connected clients."""
        with self._lock:
            return sum(c.alive for c in self._clients)

    @property
    def frames_sent(self) -> int:
        """Frames sent, summed over the clients connected now."""
        with self._lock:
            return sum(c.sent for c in self._clients)

    @property
    def frames_dropped(self) -> int:
        """Frames skipped for slow clients (an unsent packet replaced by a newer one), over the
        clients connected now."""
        with self._lock:
            return sum(c.dropped for c in self._clients)

    def start(self) -> FrameStreamServer:
        if not self._started:
            self._started = True
            for t in self._threads:
                t.start()
        return self

    def publish(self, t_s: float, frame_bgr: Image) -> int:
        """Hand over the frame taken at ``t_s`` (vehicle clock, s); returns its counter.

        Never blocks: the frame replaces any frame not yet encoded.  The array is kept by
        reference until encoded: do not modify it afterwards.
        """
        if not math.isfinite(t_s):
            raise ValueError(f"t_s: must be finite, got {t_s!r}")
        with self._lock:
            counter = self._counter
            self._counter += 1
            if self._raw is not None:
                self.frames_replaced += 1
            self._raw = (counter, float(t_s), frame_bgr)
            self.frames_published += 1
            self._lock.notify_all()
        return counter

    def close(self) -> None:
        self._stop.set()
        try:
            self._listen.shutdown(socket.SHUT_RDWR)  # stop taking connections now (Linux: wakes accept)
        except OSError:
            pass
        with self._lock:
            self._lock.notify_all()
            clients = list(self._clients)
        for c in clients:
            c.stop()
        for t in self._threads:
            if t.is_alive():
                t.join(timeout=2.0)
        for c in clients:
            if c.thread.is_alive():
                c.thread.join(timeout=2.0)
        self._listen.close()

    def __enter__(self) -> FrameStreamServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ threads
    def _accept_loop(self) -> None:
        while not self._stop.is_set():
            try:
                sock, peer = self._listen.accept()
            except TimeoutError:
                continue
            except OSError as exc:
                if not self._stop.is_set():
                    log.warning("video server accept failed: %s", exc)
                    time.sleep(0.1)
                continue
            name = f"{peer[0]}:{peer[1]}"
            try:
                sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, self.send_buffer_bytes)
            except OSError as exc:
                log.debug("socket options: %s", exc)
            with self._lock:  # close() sets the stop flag before it takes the client list under this lock
                self._clients = [c for c in self._clients if c.alive or c.thread.is_alive()]
                refused = self._stop.is_set() or sum(c.alive for c in self._clients) >= self.max_clients
                if not refused:
                    conn = _ClientConn(sock, name, self.send_timeout_s)
                    self._clients.append(conn)
                    self.clients_accepted += 1
                    conn.thread.start()
            if refused:
                log.warning("video client %s refused (%d clients or closing)", name, self.max_clients)
                sock.close()
            else:
                log.info("video client %s connected", name)

    def _encode_loop(self) -> None:
        while True:
            with self._lock:
                while self._raw is None and not self._stop.is_set():
                    self._lock.wait(0.5)
                if self._stop.is_set():
                    return
                assert self._raw is not None
                (counter, t_s, frame), self._raw = self._raw, None
                clients = [c for c in self._clients if c.alive]
            if not clients:
                continue
            try:
                packet = encode_frame(counter, t_s, frame, self.jpeg_quality)
            except ValueError as exc:
                self.encode_errors += 1
                log.warning("video frame %d not sent: %s", counter, exc)
                continue
            self.frames_encoded += 1
            self.bytes_last_frame = len(packet)
            for c in clients:
                c.offer(packet)


# --------------------------------------------------------------------------- GCS side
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


__all__ = [
    "DEFAULT_ADDRESS",
    "HEADER_BYTES",
    "MAGIC",
    "STREAM_NAME",
    "VERSION",
    "FrameHeader",
    "FrameStreamClient",
    "FrameStreamServer",
    "decode_payload",
    "encode_frame",
    "parse_address",
]

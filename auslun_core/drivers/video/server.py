"""The vehicle side of the camera video: a TCP server that sends every client the newest JPEG frames.

A :class:`FrameStreamServer` listens on a ``tcp:HOST:PORT`` address (port 0: any free port) and
sends every connected client a stream of frames in the format of
:mod:`auslun_core.drivers.video.wire`.  :meth:`FrameStreamServer.publish` never blocks the
caller: it drops the raw frame into a one-frame slot; an encoder thread compresses the newest
frame once (``cv2.imencode('.jpg')``) and hands the packet to one sender thread per client,
whose slot again holds only the newest packet, so a slow client skips frames instead of
queueing them (the kernel's send buffer is kept small for the same reason).  A client that
does not take a frame within ``send_timeout_s`` is disconnected.
"""

from __future__ import annotations

import logging
import math
import socket
import threading
import time

from auslun_core.drivers.video.wire import DEFAULT_ADDRESS, Image, encode_frame, parse_address

log = logging.getLogger(__name__)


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
    """Vehicle side of the video transport (the module docstring).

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


__all__ = ["FrameStreamServer"]

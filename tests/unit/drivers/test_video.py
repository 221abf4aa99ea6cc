"""The JPEG-over-TCP video transport of ``auslun_core.drivers.video`` (wire format, server, client) on 127.0.0.1.

Every wait is bounded, every socket and thread is closed.  Servers bind port 0 (a free port).
"""

from __future__ import annotations

import socket
import struct
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import pytest
from support import until as _until

from auslun_core.drivers.video import FrameHeader, FrameStreamClient, FrameStreamServer, encode_frame, parse_address
from auslun_core.drivers.video.wire import HEADER, HEADER_BYTES, MAGIC


def _frame(rng: np.random.Generator, w: int = 160, h: int = 90) -> np.ndarray:
    """A smooth test image (JPEG keeps it close) with a random offset."""
    x = np.linspace(0, 255, w)[None, :, None]
    y = np.linspace(0, 255, h)[:, None, None]
    base = (x * np.array([1.0, 0.5, 0.2]) + y * np.array([0.0, 0.4, 0.7])) * 0.6
    return np.clip(base + rng.uniform(0, 60), 0, 255).astype(np.uint8)


def _recv_exact(sock: socket.socket, n: int) -> bytes:
    buf = b""
    while len(buf) < n:
        chunk = sock.recv(n - len(buf))
        assert chunk, "server closed the connection"
        buf += chunk
    return buf


@contextmanager
def _server(**kw: object) -> Iterator[FrameStreamServer]:
    server = FrameStreamServer("tcp:127.0.0.1:0", **kw)  # type: ignore[arg-type]
    try:
        yield server.start()
    finally:
        server.close()


# --------------------------------------------------------------------------- wire format
def test_connection_strings_are_parsed_and_malformed_ones_name_the_field() -> None:
    assert parse_address("tcp:127.0.0.1:5600") == ("127.0.0.1", 5600)
    assert parse_address("tcp:localhost:0", allow_any_port=True) == ("localhost", 0)
    for bad, field in [("udp:127.0.0.1:5600", "scheme"), ("127.0.0.1:5600", "scheme"), ("tcp::5600", "host"),
                       ("tcp:5600", "host"), ("tcp:127.0.0.1:", "port"), ("tcp:127.0.0.1:70000", "port"),
                       ("tcp:127.0.0.1:x", "port"), ("tcp:127.0.0.1:0", "port")]:
        with pytest.raises(ValueError, match=f"^{field}:"):
            parse_address(bad)
    with pytest.raises(ValueError, match="^port:"):
        FrameStreamClient("tcp:127.0.0.1:0")
    with pytest.raises(ValueError, match="^scheme:"):
        FrameStreamServer("http://127.0.0.1:5600")


def test_header_round_trip_and_malformed_headers() -> None:
    h = FrameHeader(counter=7, t_us=12_345_678, width=640, height=360, payload_len=1000)
    raw = h.pack()
    assert len(raw) == HEADER_BYTES == 32 and raw[:4] == MAGIC
    back = FrameHeader.unpack(raw)
    assert back == h and back.t_s == pytest.approx(12.345678)

    def field(name: str, **changes: object) -> bytes:
        vals = {"magic": MAGIC, "version": 1, "flags": 0, "counter": 1, "t_us": 0, "width": 4, "height": 4,
                "payload_len": 10}
        vals.update(changes)
        return HEADER.pack(*vals.values())

    for raw_bad, name in [(field("magic", magic=b"JUNK"), "magic"), (field("version", version=2), "version"),
                          (field("width", width=0), "width"), (field("height", height=0), "height"),
                          (field("payload_len", payload_len=0), "payload_len"),
                          (field("payload_len", payload_len=1 << 30), "payload_len"), (raw[:31], "length")]:
        with pytest.raises(ValueError, match=f"^{name}:"):
            FrameHeader.unpack(raw_bad)
    with pytest.raises(ValueError, match="^frame_bgr:"):
        encode_frame(0, 0.0, np.zeros((10, 10, 3), dtype=np.float32))
    with pytest.raises(ValueError, match="^t_s:"):
        encode_frame(0, float("nan"), np.zeros((10, 10, 3), dtype=np.uint8))


# --------------------------------------------------------------------------- over TCP
def test_round_trip_carries_frame_time_counter_and_pixels() -> None:
    rng = np.random.default_rng(1)
    with _server() as server, FrameStreamClient(server.address, reconnect_s=0.05).start() as client:
        assert client.latest() is None
        assert _until(lambda: server.clients == 1, 5.0)
        frames = [_frame(rng) for _ in range(3)]
        for k, f in enumerate(frames):
            t_s = 100.0 + 0.2 * k + 1e-6  # microsecond resolution on the wire
            counter = server.publish(t_s, f)
            assert counter == k
            assert _until(lambda c=counter: (client.latest() or (0, 0, -1))[2] == c, 5.0)
            got = client.latest()
            assert got is not None
            t_got, img, c_got = got
            assert c_got == k and t_got == pytest.approx(t_s, abs=1e-9)
            assert img.shape == f.shape and img.dtype == np.uint8
            assert float(np.abs(img.astype(float) - f).mean()) < 4.0  # JPEG, quality 85
        assert client.frames == 3 and client.decode_errors == 0 and client.header_errors == 0
        assert server.frames_sent == 3
        newest = client.wait_newer(2, 0.05)
        assert newest is not None and newest[0] == 3 and newest[3] == 2
        assert client.wait_newer(3, 0.05) is None  # nothing newer: bounded wait


def test_a_slow_client_only_gets_the_latest_frame() -> None:
    rng = np.random.default_rng(2)
    noise = [rng.integers(0, 256, size=(240, 320, 3), dtype=np.uint8) for _ in range(4)]  # ~100 kB JPEGs
    with _server(send_buffer_bytes=32 * 1024) as server:
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        try:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 32 * 1024)
            sock.settimeout(5.0)
            sock.connect(("127.0.0.1", server.port))
            assert _until(lambda: server.clients == 1, 5.0)
            n = 60
            worst = 0.0
            for k in range(n):  # the client reads nothing meanwhile
                t0 = time.perf_counter()
                server.publish(0.1 * k, noise[k % len(noise)])
                worst = max(worst, time.perf_counter() - t0)
                time.sleep(0.01)
            assert worst < 0.05, f"publish blocked for {worst * 1e3:.1f} ms"
            assert _until(lambda: server.frames_dropped > 0, 5.0)
            counters = []
            while not counters or counters[-1] != n - 1:
                header = FrameHeader.unpack(_recv_exact(sock, HEADER_BYTES))
                _recv_exact(sock, header.payload_len)
                counters.append(header.counter)
            assert counters == sorted(counters)
            assert len(counters) < n / 2, counters  # the stale frames were skipped, not queued
            assert counters[-1] == n - 1  # ... and the newest one arrived
        finally:
            sock.close()


class _ScriptedServer:
    """A raw TCP server that sends each accepted connection one scripted byte string, then closes it."""

    def __init__(self, scripts: list[bytes]) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(2)
        self.sock.settimeout(0.1)
        self.port = int(self.sock.getsockname()[1])
        self.scripts = list(scripts)
        self.accepted = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                conn, _ = self.sock.accept()
            except TimeoutError:
                continue
            with conn:
                self.accepted += 1
                if self.scripts:
                    conn.sendall(self.scripts.pop(0))
                    time.sleep(0.3)  # let the client read before the close

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.sock.close()


def test_malformed_stream_is_counted_and_the_client_reconnects() -> None:
    rng = np.random.default_rng(3)
    good = encode_frame(5, 2.5, _frame(rng))
    bad_jpeg = FrameHeader(counter=4, t_us=2_400_000, width=160, height=90, payload_len=16).pack() + b"\x00" * 16
    garbage = b"NOT A VIDEO STREAM, SORRY" + b"\x00" * 40
    fake = _ScriptedServer([garbage, bad_jpeg + good])
    try:
        with FrameStreamClient(f"tcp:127.0.0.1:{fake.port}", reconnect_s=0.05).start() as client:
            assert _until(lambda: client.frames >= 1, 5.0)
            assert client.header_errors == 1  # the garbage: out of step, reconnected
            assert client.decode_errors == 1  # a header with a payload that is no JPEG: skipped
            assert client.connects >= 2
            got = client.latest()
            assert got is not None and got[0] == pytest.approx(2.5) and got[2] == 5
    finally:
        fake.close()


def test_client_connects_late_and_reconnects_to_a_restarted_server() -> None:
    rng = np.random.default_rng(4)
    probe = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    probe.bind(("127.0.0.1", 0))
    port = int(probe.getsockname()[1])
    probe.close()
    with FrameStreamClient(f"tcp:127.0.0.1:{port}", reconnect_s=0.05, connect_timeout_s=0.5).start() as client:
        assert _until(lambda: client.connect_failures >= 2, 5.0)  # nobody listening yet
        for run in range(2):
            server = FrameStreamServer(f"tcp:127.0.0.1:{port}").start()
            try:
                assert _until(lambda s=server: s.clients == 1, 5.0)
                server.publish(10.0 * (run + 1), _frame(rng))
                assert _until(lambda r=run: client.frames == r + 1, 5.0)
                got = client.latest()
                assert got is not None and got[0] == pytest.approx(10.0 * (run + 1)) and got[2] == 0
            finally:
                server.close()
            assert _until(lambda: not client.connected, 5.0)
        assert client.connects >= 2


def test_header_layout_is_big_endian_and_fixed() -> None:
    raw = FrameHeader(counter=1, t_us=-2, width=3, height=4, payload_len=5).pack()
    assert raw == MAGIC + struct.pack(">HHQqHHI", 1, 0, 1, -2, 3, 4, 5)

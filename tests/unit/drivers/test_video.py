"""The video transport: stream addresses, the SEI frame stamp, the H.264/H.265 codec, and the
sender and source over MPEG-TS/UDP, RTP + SDP and RTSP on loopback, checked against third-party
tools (Debian's ffprobe and ffmpeg).  Every wait is bounded; every socket, thread and subprocess
is closed.  RTSP needs gst-rtsp-server (installed by ``make test``); where it is missing the RTSP
tests are skipped with the reason."""

from __future__ import annotations

import json
import shutil
import socket
import subprocess
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from support import until as _until

from auslun_core.drivers.video import (
    FrameStamp,
    StreamSender,
    StreamSource,
    VideoDecoder,
    VideoEncoder,
    VideoStreamInfo,
    compress_roundtrip,
    parse_stream_uri,
    rtsp_available,
    sdp_text,
    uri_from_advert,
)
from auslun_core.drivers.video.codec import escape_rbsp, find_stamp, insert_sei, unescape_rbsp

W, H = 640, 360
RTSP_OK, RTSP_WHY = rtsp_available()
needs_rtsp = pytest.mark.skipif(not RTSP_OK, reason=f"RTSP NOT TESTED: {RTSP_WHY}")
needs_ffprobe = pytest.mark.skipif(shutil.which("ffprobe") is None,
                                   reason="THIRD-PARTY CHECK NOT RUN: Debian's ffprobe is missing (make test installs)")


def _frame(k: int) -> np.ndarray:
    img = np.full((H, W, 3), (120, 90, 60), np.uint8)
    cv2.circle(img, (40 + (12 * k) % (W - 80), H // 2), 30, (255, 255, 255), -1)
    return img


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1]) & ~1


class _Feeder:
    """Publishes numbered frames at ``rate_hz`` of wall time in a thread (the camera)."""

    def __init__(self, sender: StreamSender, rate_hz: float = 20.0, speed: float = 1.0) -> None:
        self.sender = sender
        self.period = 1.0 / rate_hz
        self.speed = speed  # vehicle seconds per wall second (a simulated vehicle at xN)
        self.sent: dict[int, float] = {}  # frame -> capture time on the vehicle clock
        self.sent_wall: dict[float, float] = {}  # capture time -> wall time it was handed over
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        k = 0
        wall0 = time.monotonic()
        while not self._stop.is_set():
            wall = time.monotonic()
            t = wall0 + self.speed * (wall - wall0)
            self.sent[k] = t
            self.sent_wall[round(t, 6)] = wall
            self.sender.publish(t, _frame(k), FrameStamp(k, t, 0.1, -0.2, 0.5))
            k += 1
            self._stop.wait(self.period)

    def __enter__(self) -> _Feeder:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)


@pytest.fixture
def udp_uri() -> Iterator[str]:
    yield f"udp://127.0.0.1:{_free_udp_port()}"


# --------------------------------------------------------------------------- addresses
def test_stream_addresses_are_parsed_and_malformed_ones_name_the_part() -> None:
    u = parse_stream_uri("udp://127.0.0.1:5600")
    assert (u.scheme, u.host, u.port, u.is_loopback) == ("udp", "127.0.0.1", 5600, True)
    r = parse_stream_uri("rtsp://127.0.0.1/main.264")
    assert (r.port, r.path, r.text) == (554, "/main.264", "rtsp://127.0.0.1:554/main.264")
    assert parse_stream_uri("cam.sdp").scheme == "sdp"
    assert parse_stream_uri("rtsp://127.0.0.1:0/x", allow_any_port=True).port == 0
    for bad, part in [("tcp:127.0.0.1:5600", "scheme"), ("http://127.0.0.1:80", "scheme"), ("udp://:5600", "host"),
                      ("udp://127.0.0.1", "port"), ("udp://127.0.0.1:70000", "port"), ("udp://127.0.0.1:0", "port"),
                      ("rtsp://127.0.0.1:8554", "path"), ("udp://127.0.0.1:5600/x", "path"), ("", "uri")]:
        with pytest.raises(ValueError, match=part):
            parse_stream_uri(bad)
    with pytest.raises(ValueError, match="retired"):
        parse_stream_uri("tcp://127.0.0.1:5600")


def test_the_advert_maps_onto_a_receiver_address_as_qgroundcontrol_does() -> None:
    assert uri_from_advert(3, "5600") == "udp://127.0.0.1:5600"  # MPEG_TS: the port
    assert uri_from_advert(1, "5600") == "rtp://127.0.0.1:5600"  # RTPUDP: the port
    assert uri_from_advert(0, "rtsp://127.0.0.1:8554/main.264") == "rtsp://127.0.0.1:8554/main.264"
    assert uri_from_advert(1, "udp://0.0.0.0:5601") == "rtp://127.0.0.1:5601"  # a whole URI: its port
    for stype, uri, part in [(2, "5600", "type"), (3, "video", "uri"), (0, "5600", "scheme")]:
        with pytest.raises(ValueError, match=part):
            uri_from_advert(stype, uri)
    info = VideoStreamInfo("5602", stream_type=1, encoding="h265")
    assert info.receiver_uri() == "rtp://127.0.0.1:5602" and info.mavlink_encoding == 2


def test_sdp_describes_h264_and_h265_at_payload_type_96() -> None:
    h264 = sdp_text("127.0.0.1", 5600)
    assert "m=video 5600 RTP/AVP 96" in h264 and "a=rtpmap:96 H264/90000" in h264 and "c=IN IP4 127.0.0.1" in h264
    assert "a=rtpmap:96 H265/90000" in sdp_text("127.0.0.1", 5600, "h265")
    with pytest.raises(ValueError, match="codec"):
        sdp_text("127.0.0.1", 5600, "vp8")


# --------------------------------------------------------------------------- SEI and codec
@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=200))
def test_emulation_prevention_round_trips_and_leaves_no_start_code(data: bytes) -> None:
    esc = escape_rbsp(data)
    assert unescape_rbsp(esc) == data
    for i in range(len(esc) - 2):
        assert not (esc[i] == 0 and esc[i + 1] == 0 and esc[i + 2] <= 2), esc.hex()


@pytest.mark.parametrize("codec", ["h264", "h265"])
def test_the_frame_stamp_survives_encoding_and_a_foreign_sei_is_ignored(codec: str) -> None:
    enc = VideoEncoder(W, H, codec=codec, rate_hz=10.0, keyint=5)
    dec = VideoDecoder(codec)
    decoded = 0
    for k in range(8):
        stamp = FrameStamp(k, 100.0 + 0.1 * k + 1e-6 * 256, 0.05 * k, -0.25, 0.6)  # bytes with 00 00 01 in them
        units = enc.encode(_frame(k), stamp)
        assert len(units) == 1  # no B-frames: one access unit per frame, at once
        got = find_stamp(units[0][2], codec)
        assert got is not None and got.counter == k and got.t_s == pytest.approx(stamp.t_s, abs=1e-6)
        assert got.pitch_rad == pytest.approx(stamp.pitch_rad, abs=1e-6) and got.hfov_rad == pytest.approx(0.6)
        assert units[0][1] == (k % 5 == 0)  # a key frame every keyint frames
        decoded += len(dec.decode(units[0][2]))
    assert decoded == 8 and dec.errors == 0
    plain = enc.encode(_frame(9))[0][2]
    assert find_stamp(plain, codec) is None
    foreign = insert_sei(plain, bytes(16) + bytes(30), codec)  # another UUID
    assert find_stamp(foreign, codec) is None and len(dec.decode(foreign)) == 1


def test_compress_roundtrip_keeps_the_picture_at_two_megabits() -> None:
    frames = [_frame(k) for k in range(6)]
    out = compress_roundtrip(frames, bitrate_bps=2_000_000)
    assert len(out) == 6 and out[0].shape == frames[0].shape
    assert max(float(np.abs(a.astype(int) - b.astype(int)).mean()) for a, b in zip(out, frames, strict=True)) < 4.0
    with pytest.raises(ValueError, match="width_px"):
        VideoEncoder(641, 360)
    with pytest.raises(ValueError, match="codec"):
        VideoEncoder(W, H, codec="vp9")


# --------------------------------------------------------------------------- transports
def _stream_once(sender: StreamSender, receive: str, codec: str = "h264") -> tuple[dict, list[float]]:
    """Feed ``sender`` at 20 Hz; read ``receive``; (source status, per-frame latencies in ms)."""
    lat: list[float] = []
    with StreamSource(receive, codec=codec, backoff_min_s=0.05).start() as src, _Feeder(sender) as feeder:
        seen = 0
        deadline = time.monotonic() + 15.0
        while len(lat) < 15 and time.monotonic() < deadline:
            got = src.wait_newer(seen, 1.0)
            if got is None:
                continue
            seen, t_s, img, _ = got
            assert img.shape == (H, W, 3)
            k = min(feeder.sent, key=lambda j: abs(feeder.sent[j] - t_s))
            assert feeder.sent[k] == pytest.approx(t_s, abs=1e-5)  # the camera's own capture time
            lat.append(1e3 * (time.monotonic() - t_s))
        status = src.status()
    return status, lat


def test_mpegts_over_udp_delivers_stamped_frames_with_low_latency(udp_uri: str) -> None:
    with StreamSender(udp_uri, W, H, rate_hz=20.0).start() as sender:
        status, lat = _stream_once(sender, udp_uri)
        adv = sender.advert()
    assert len(lat) >= 15, status
    assert status["timing"] == "sei" and status["latency_measured"] and status["decode_errors"] == 0
    assert float(np.median(lat)) < 100.0, lat  # loopback, 640x360: a few ms (generous bound for a busy CI)
    assert (adv.stream_type, adv.uri, adv.encoding) == (3, udp_uri.rsplit(":", 1)[1], "h264")


def test_the_udp_receiver_listens_on_loopback_only(udp_uri: str) -> None:
    port = int(udp_uri.rsplit(":", 1)[1])
    with StreamSource(udp_uri).start() as src:
        assert _until(lambda: src.state in ("streaming", "stalled", "connecting"), 2.0)
        time.sleep(0.5)
        rows = Path("/proc/net/udp").read_text().splitlines()[1:]
        local = [r.split()[1] for r in rows if int(r.split()[1].split(":")[1], 16) == port]
    assert local and all(addr.split(":")[0] == "0100007F" for addr in local), local  # 127.0.0.1, never 0.0.0.0


@pytest.mark.parametrize("codec", ["h264", "h265"])
def test_rtp_with_its_sdp_delivers_stamped_frames(codec: str, tmp_path: Path) -> None:
    port = _free_udp_port()
    sdp = tmp_path / "cam.sdp"
    with StreamSender(f"rtp://127.0.0.1:{port}", W, H, codec=codec, rate_hz=20.0, sdp_path=str(sdp)).start() as s:
        assert s.address == str(sdp) and f"m=video {port}" in sdp.read_text()
        status, lat = _stream_once(s, str(sdp), codec)  # the written SDP file, as a camera gives one
        assert s.advert().stream_type == 1
    assert len(lat) >= 15 and status["timing"] == "sei" and status["codec"] == codec, status


@needs_rtsp
def test_rtsp_through_gst_rtsp_server_delivers_stamped_frames() -> None:
    with StreamSender("rtsp://127.0.0.1:0/main.264", W, H, rate_hz=20.0).start() as sender:
        assert sender.address.startswith("rtsp://127.0.0.1:") and sender.address.endswith("/main.264")
        assert sender.uri.port != 0 and sender.advert().stream_type == 0
        status, lat = _stream_once(sender, sender.address)
    assert len(lat) >= 15 and status["timing"] == "sei", status


@needs_rtsp
def test_rtsp_stays_fast_when_the_vehicle_clock_runs_faster_than_the_wall() -> None:
    """A simulated vehicle at x2 stamps its frames with its own clock; the RTP clock still runs at
    the wall rate (the sender's pts), so GStreamer's relay, which paces on it, adds no delay (with
    pts on the vehicle clock: 430 ms median, up to 1 s)."""
    wall_lat: list[float] = []
    with StreamSender("rtsp://127.0.0.1:0/main.264", W, H, rate_hz=10.0).start() as sender, \
            StreamSource(sender.address, backoff_min_s=0.05).start() as src, _Feeder(sender, 10.0, 2.0) as feeder:
        seen, deadline = 0, time.monotonic() + 15.0
        while len(wall_lat) < 40 and time.monotonic() < deadline:
            got = src.wait_newer(seen, 1.0)
            if got is None:
                continue
            seen, t_s, _, _ = got
            sent = feeder.sent_wall.get(round(t_s, 6))
            if sent is not None:
                wall_lat.append(1e3 * (time.monotonic() - sent))
    assert len(wall_lat) >= 40, src.status()
    assert float(np.median(wall_lat[10:])) < 200.0, wall_lat  # ~30 ms on loopback


# --------------------------------------------------------------------------- third-party tools
def _ffprobe(args: list[str], feed: StreamSender) -> dict:
    with _Feeder(feed):
        res = subprocess.run(["ffprobe", "-v", "error", "-show_streams", "-select_streams", "v", "-of", "json",
                              *args], capture_output=True, text=True, timeout=40, check=False)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout)["streams"][0]


@needs_ffprobe
def test_ffprobe_opens_the_mpegts_and_rtp_streams(tmp_path: Path) -> None:
    uri = f"udp://127.0.0.1:{_free_udp_port()}"
    with StreamSender(uri, W, H, rate_hz=20.0).start() as s:
        v = _ffprobe([f"{uri}?timeout=10000000&localaddr=127.0.0.1"], s)
    assert (v["codec_name"], v["width"], v["height"]) == ("h264", W, H)
    sdp = tmp_path / "s.sdp"
    with StreamSender(f"rtp://127.0.0.1:{_free_udp_port()}", W, H, codec="h265", rate_hz=20.0,
                      sdp_path=str(sdp)).start() as s:
        v = _ffprobe(["-protocol_whitelist", "file,udp,rtp", str(sdp)], s)
    assert (v["codec_name"], v["width"], v["height"]) == ("hevc", W, H)


@needs_ffprobe
@needs_rtsp
def test_ffprobe_opens_the_rtsp_stream() -> None:
    with StreamSender("rtsp://127.0.0.1:0/video1", W, H, rate_hz=20.0).start() as s:
        v = _ffprobe(["-rtsp_transport", "tcp", s.address], s)
    assert (v["codec_name"], v["width"], v["height"]) == ("h264", W, H)


@pytest.mark.skipif(shutil.which("ffmpeg") is None, reason="THIRD-PARTY CHECK NOT RUN: Debian's ffmpeg is missing")
def test_a_third_party_camera_without_stamps_is_timed_by_arrival_minus_latency(udp_uri: str) -> None:
    """ffmpeg as the camera: H.265 in MPEG-TS, no AUSLUN stamp; the source falls back to arrival time."""
    cam = subprocess.Popen(["ffmpeg", "-v", "error", "-re", "-f", "lavfi", "-i", f"testsrc=size={W}x{H}:rate=15",
                            "-c:v", "libx265", "-preset", "ultrafast", "-tune", "zerolatency", "-x265-params",
                            "log-level=error", "-t", "30", "-f", "mpegts", f"{udp_uri}?pkt_size=1316"],
                           stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    clock = [1000.0]
    try:
        with StreamSource(udp_uri, clock=lambda: clock[0], latency_s=0.25).start() as src:
            assert _until(lambda: src.frames >= 5, 20.0), src.status()
            clock[0] = 1234.5
            seen = src.frames
            got = src.wait_newer(seen, 5.0)
            status = src.status()
    finally:
        cam.kill()
        cam.wait(timeout=5)
        assert cam.stderr is not None
        cam.stderr.close()
    assert got is not None and got[1] == pytest.approx(1234.5 - 0.25)  # vehicle clock at arrival - latency
    assert status["timing"] == "arrival" and not status["latency_measured"] and status["codec"] == "h265"


# --------------------------------------------------------------------------- link behaviour
def test_the_source_reconnects_with_back_off_and_counts_drops(udp_uri: str) -> None:
    src = StreamSource(udp_uri, read_timeout_s=0.5, backoff_min_s=0.1, backoff_max_s=0.4, stall_s=0.3).start()
    try:
        with StreamSender(udp_uri, W, H, rate_hz=20.0).start() as sender, _Feeder(sender):
            assert _until(lambda: src.frames >= 10, 15.0), src.status()
            assert src.state == "streaming" and src.frames_dropped >= 5  # nobody takes frames: replaced, counted
        assert _until(lambda: src.state in ("stalled", "backoff", "connecting"), 5.0)
        errors = src.stream_errors
        assert _until(lambda: src.stream_errors > errors, 5.0)  # silence: closed, to be opened again
        frames = src.frames
        with StreamSender(udp_uri, W, H, rate_hz=20.0).start() as sender, _Feeder(sender):  # the camera restarts
            assert _until(lambda: src.frames >= frames + 5, 20.0), src.status()
        assert src.connects >= 2
        assert src.status()["state"] in STATES_SEEN
    finally:
        src.close()
    assert src.state == "closed"


STATES_SEEN = ("streaming", "stalled", "backoff", "connecting")


@needs_rtsp
def test_an_unreachable_rtsp_server_backs_off_exponentially() -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # closed when the block ends: nothing listens there
    with StreamSource(f"rtsp://127.0.0.1:{port}/main.264", open_timeout_s=0.5, backoff_min_s=0.1,
                      backoff_max_s=0.8).start() as src:
        time.sleep(2.5)
        failures, status = src.connect_failures, src.status()
    # back-off 0.1, 0.2, 0.4, 0.8, 0.8 ...: about 5 attempts in 2.5 s, not 25
    assert 2 <= failures <= 8, status
    assert status["state"] in ("backoff", "connecting") and status["last_error"].startswith("open")


def test_joining_a_live_stream_mid_gop_is_not_counted_as_decode_errors(udp_uri: str) -> None:
    """The camera streams before the GCS listens (as ``serve --video auto`` does after the
    advert): each join starts mid-GOP, without parameter sets or a reference frame.  FFmpeg's
    probe waits for them; whatever still fails before the first frame is a ``join_discard``,
    never a ``decode_error`` (which stays for loss after the first frame)."""
    with StreamSender(udp_uri, W, H, rate_hz=20.0).start() as sender, _Feeder(sender):
        for _ in range(4):  # four joins at arbitrary points in the 10-frame GOP
            time.sleep(0.13)
            with StreamSource(udp_uri, backoff_min_s=0.05).start() as src:
                assert _until(lambda: src.frames >= 5, 10.0), src.status()
                status = src.status()
            assert status["decode_errors"] == 0 and status["timing"] == "sei", status

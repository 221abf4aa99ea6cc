"""``auslun bench fuzz``: bad input at a real server's doors, all on 127.0.0.1.  Each part checks
that the errors are counted (``/api/health``) and logged, that the server does not crash, and
that the link or run works again afterwards, or stops safely with a clear event.

``mavlink``
    ``auslun serve --link mavlink`` and ``auslun sim-vehicle`` fly a run; mid-run ``--packets``
    datagrams go at the GCS's port from another socket (``--rate`` a second), of six kinds:
    ``random`` bytes; ``mutated`` frames of the messages the vehicle sends (bit flips, cuts,
    tails, a wrong length; the CRC left as it is, so mostly wrong); ``forged`` MAVLink 2 frames
    with a right CRC and random payload from strangers' ids; ``spoofed``, the same from the
    vehicle's own ids (which only MAVLink 2 signing can tell apart); ``v1`` MAVLink 1 frames;
    ``multi``, several in one datagram.  After the last one: the time until the link works
    again (the vehicle ready, a new message from the UAV, and the run stepping on a new camera
    frame; the vehicle at x10, x4 for a fuzz longer than 5 s, so that the run outlasts it), then
    the run's outcome.  The kernel's drops on the GCS's socket are read from
    ``/proc/net/udp``.
``video``
    ``auslun serve --link mavlink --video udp://...`` and an H.264 MPEG-TS stream sent to it
    from here (640x360, 10 frames/s, a key frame each second): 5 s clean; then
    ``--video-packets`` corrupted access units (bytes flipped, cut, overwritten, garbage NAL
    units) muxed and sent at 50 a second, a sixth of their datagrams mutated again and a tenth
    more of garbage datagrams between them; then clean again from a key frame.  The time until
    the first clean frame is decoded, and the source's error counters.
``disk``
    ``auslun serve`` on a data directory that fills up during a run.  The first way that works
    here is used: ``tmpfs``, a 1 MiB tmpfs mounted over the data directory in a private mount
    namespace (``unshare --user --map-root-user --mount``; a real ENOSPC, "database or disk is
    full", and freed afterwards through ``/proc/PID/root`` to show the store recovers) or
    ``rlimit``, a 1 MiB RLIMIT_FSIZE on the server process (a write past it fails with EFBIG,
    SQLite's "disk I/O error"; nothing to free).  The run must end ABORTED with a ``storage``
    event, ``/api/health`` must say ``degraded`` with the error, a save must answer 503 naming
    the storage, and reads must go on.
"""

from __future__ import annotations

import argparse
import fractions
import io
import json
import random
import shutil
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from auslun_core.cli.bench.server_proc import ServerProcess, free_port
from auslun_core.cli.common import CliError, emit, machine_description
from auslun_core.mission import load_mission

PARTS = ("mavlink", "video", "disk")
KINDS = {"random": 0.20, "mutated": 0.30, "forged": 0.25, "spoofed": 0.15, "v1": 0.05, "multi": 0.05}
#: the message ids the vehicle sends (and the GCS's drivers read): mutated and forged most often
VEHICLE_MESSAGES = ("HEARTBEAT", "ATTITUDE", "LOCAL_POSITION_NED", "ODOMETRY", "GIMBAL_DEVICE_ATTITUDE_STATUS",
                    "GIMBAL_MANAGER_STATUS", "DEBUG_FLOAT_ARRAY", "NAMED_VALUE_FLOAT", "NAMED_VALUE_INT",
                    "DISTANCE_SENSOR", "COMMAND_ACK", "CAMERA_INFORMATION", "CAMERA_SETTINGS",
                    "VIDEO_STREAM_INFORMATION", "SYSTEM_TIME", "GIMBAL_DEVICE_INFORMATION")
LINK_WORKS_POLL_S = 0.02
CLEAN_BEFORE, CLEAN_AFTER = 50, 30  # clean video frames before and after the corrupted ones (10 a second)


# ============================================================================ MAVLink packets
class MavlinkFuzzer:
    """Random and mutated MAVLink datagrams (the module docstring's kinds), seeded.

    Args:
        rng: the randomness.
        own_ids: the (sysid, compid) of the vehicle's components (``spoofed`` uses them).
    """

    def __init__(self, rng: random.Random, own_ids: list[tuple[int, int]]) -> None:
        from auslun_core.drivers.mavlink import mavlink

        self.rng = rng
        self.own_ids = own_ids or [(1, 1)]
        self._map = mavlink.mavlink_map
        by_name = {cls.msgname: mid for mid, cls in self._map.items()}
        self.vehicle_ids = [by_name[n] for n in VEHICLE_MESSAGES if n in by_name]
        self.all_ids = sorted(self._map)
        self._seq = 0
        self.corpus = [self.frame(mid, *self.rng.choice(self.own_ids)) for mid in self.vehicle_ids for _ in range(4)]

    def _payload(self, msgid: int) -> bytes:
        size = int(self._map[msgid].unpacker.size)
        n = size if self.rng.random() < 0.7 else self.rng.randint(1, size)  # MAVLink 2 trims trailing zeros
        return bytes(self.rng.getrandbits(8) for _ in range(n))

    def frame(self, msgid: int, sysid: int, compid: int, payload: bytes | None = None) -> bytes:
        """A MAVLink 2 frame with the right CRC."""
        from pymavlink.generator import mavcrc

        payload = self._payload(msgid) if payload is None else payload
        self._seq = (self._seq + 1) % 256
        hdr = struct.pack("<BBBBBBBHB", 0xFD, len(payload), 0, 0, self._seq, sysid, compid, msgid & 0xFFFF,
                          msgid >> 16)
        crc = mavcrc.x25crc(hdr[1:] + payload)
        crc.accumulate(bytes([self._map[msgid].crc_extra]))
        return hdr + payload + struct.pack("<H", crc.crc)

    def frame_v1(self, sysid: int, compid: int) -> bytes:
        from pymavlink.generator import mavcrc

        msgid = self.rng.choice([m for m in self.all_ids if m < 256])
        payload = bytes(self.rng.getrandbits(8) for _ in range(int(self._map[msgid].unpacker.size)))[:255]
        self._seq = (self._seq + 1) % 256
        hdr = struct.pack("<BBBBBB", 0xFE, len(payload), self._seq, sysid, compid, msgid)
        crc = mavcrc.x25crc(hdr[1:] + payload)
        crc.accumulate(bytes([self._map[msgid].crc_extra]))
        return hdr + payload + struct.pack("<H", crc.crc)

    def mutate(self, data: bytes) -> bytes:
        r, b = self.rng, bytearray(data)
        k = r.randrange(5)
        if k == 0:
            for _ in range(r.randint(1, 6)):
                i = r.randrange(len(b))
                b[i] ^= 1 << r.randrange(8)
        elif k == 1:
            b = b[:r.randrange(1, len(b))]
        elif k == 2:
            b += bytes(r.getrandbits(8) for _ in range(r.randint(1, 64)))
        elif k == 3:
            b[1] = r.randrange(256)  # the length byte
        else:
            i = r.randrange(len(b))
            b[i:i + 8] = bytes(r.getrandbits(8) for _ in range(8))
        return bytes(b)

    def _msgid(self) -> int:
        return self.rng.choice(self.vehicle_ids) if self.rng.random() < 0.7 else self.rng.choice(self.all_ids)

    def packet(self, kind: str | None = None) -> tuple[str, bytes]:
        """One datagram: (kind, bytes)."""
        r = self.rng
        kind = kind or r.choices(list(KINDS), weights=list(KINDS.values()))[0]
        if kind == "random":
            return kind, bytes(r.getrandbits(8) for _ in range(r.randint(1, 280)))
        if kind == "mutated":
            return kind, self.mutate(r.choice(self.corpus))
        if kind == "forged":
            return kind, self.frame(self._msgid(), r.randint(100, 249), r.randint(0, 255))
        if kind == "spoofed":
            return kind, self.frame(self._msgid(), *r.choice(self.own_ids))
        if kind == "v1":
            return kind, self.frame_v1(r.randint(1, 255), r.randint(0, 255))
        parts = [self.packet(r.choice(["random", "mutated", "forged", "spoofed"]))[1] for _ in range(r.randint(2, 5))]
        return "multi", b"".join(parts)[:1400]


def udp_drops(port: int) -> int | None:
    """The kernel's drops on the UDP socket bound to 127.0.0.1:``port`` (``/proc/net/udp``)."""
    want = f"0100007F:{port:04X}"
    try:
        with open("/proc/net/udp") as fh:
            for line in fh.readlines()[1:]:
                f = line.split()
                if len(f) > 12 and f[1] == want:
                    return int(f[12])
    except OSError:
        return None
    return None


def _get(base: str, path: str) -> Any:
    import httpx

    try:
        r = httpx.get(f"{base}{path}", timeout=2.0)
        return r.json() if r.status_code == 200 else None
    except (httpx.HTTPError, ValueError):
        return None


def _wait(pred: Callable[[], Any], timeout_s: float, step_s: float = 0.1) -> Any:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        v = pred()
        if v:
            return v
        time.sleep(step_s)
    return None


def fuzz_mavlink(work: Path, packets: int = 100_000, rate_hz: float = 5000.0, seed: int = 1,
                 progress: Callable[[int], None] | None = None) -> dict[str, Any]:
    """The ``mavlink`` part (module docstring); its figures.  The vehicle runs at x10, slower
    for a long fuzz (x4 past 5 s of it), so that the run outlasts the fuzz: the link check
    wants a new frame stepped after it."""
    import httpx

    vehicle_speed = 10.0 if packets / rate_hz <= 5.0 else 4.0

    udp = free_port(socket.SOCK_DGRAM)
    server = ServerProcess(work / "var-mavlink", work / "serve-mavlink.log",
                           extra=["--link", "mavlink", "--mavlink", f"udpin:127.0.0.1:{udp}"])
    server.start()
    vlog = open(work / "sim-vehicle.log", "wb")  # noqa: SIM115
    vehicle = subprocess.Popen([sys.executable, "-m", "auslun_core.cli", "sim-vehicle", "--scenario", "corridor",
                                "--seed", "3", "--udp", f"127.0.0.1:{udp}", "--speed", f"{vehicle_speed:g}",
                                "--duration", "900"],
                               stdout=vlog, stderr=subprocess.STDOUT)
    base = server.base
    out: dict[str, Any] = {"packets": packets, "rate_hz": rate_hz, "vehicle_speed": vehicle_speed}
    try:
        h = _wait(lambda: (lambda j: j if j and j["vehicle"]["ready"] else None)(_get(base, "/api/health")), 60.0)
        if h is None:
            raise RuntimeError(f"the vehicle never got ready: {server.log_tail()}")
        own = [(c["sysid"], c["compid"]) for c in h["vehicle"]["components"] if c["type"] != "gcs"]
        auth = server.auth()
        mid = httpx.post(f"{base}/api/missions", json={"mission": load_mission("corridor").to_dict()},
                         headers=auth).json()["id"]
        r = httpx.post(f"{base}/api/runs", json={"mission_id": mid}, headers=auth)
        r.raise_for_status()
        rid = r.json()["id"]
        _wait(lambda: ((_get(base, "/api/state") or {}).get("link") or {}).get("frames", 0) > 30, 30.0)
        before = _get(base, "/api/state") or {}
        drops0 = udp_drops(udp)
        fz = MavlinkFuzzer(random.Random(seed), own)
        kinds = dict.fromkeys(KINDS, 0)
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        t0 = time.monotonic()
        batch = max(1, int(rate_hz / 100))
        for i in range(packets):
            kind, data = fz.packet()
            kinds[kind] += 1
            try:
                sock.sendto(data, ("127.0.0.1", udp))
            except OSError:
                pass
            if (i + 1) % batch == 0:
                lag = t0 + (i + 1) / rate_hz - time.monotonic()
                if lag > 0:
                    time.sleep(lag)
                if progress is not None:
                    progress(batch)
        t_end = time.monotonic()
        sock.close()
        out["kinds"], out["fuzz_s"] = kinds, round(t_end - t0, 2)
        out["server_alive_after_fuzz"] = server.alive
        at_end = _get(base, "/api/state") or {}
        h_end = _get(base, "/api/health") or {}
        clock_end = (h_end.get("vehicle") or {}).get("clock_s", 0.0)
        frames_end = (at_end.get("link") or {}).get("frames", 0)
        out["frames_during_fuzz"] = frames_end - (before.get("link") or {}).get("frames", 0)
        recovered = None
        last: dict[str, Any] = {}
        while time.monotonic() - t_end < 30.0:
            h = _get(base, "/api/health")
            st = _get(base, "/api/state")
            if h and st:
                last = {"ready": h["vehicle"]["ready"], "missing": h["vehicle"]["missing"],
                        "clock_s": h["vehicle"]["clock_s"], "clock_at_end_s": clock_end,
                        "frames": (st.get("link") or {}).get("frames", 0), "frames_at_end": frames_end}
                if last["ready"] and last["clock_s"] > clock_end and last["frames"] > frames_end:
                    recovered = time.monotonic() - t_end
                    break
            time.sleep(LINK_WORKS_POLL_S)
        out["link_works_after_s"] = None if recovered is None else round(recovered, 3)
        out["link_check"] = last  # what the check saw last (why, if it never held)
        out["run_running_after_fuzz"] = (_get(base, f"/api/runs/{rid}") or {}).get("status") == "running"
        drops1 = udp_drops(udp)
        out["kernel_drops"] = None if drops0 is None or drops1 is None else drops1 - drops0
        run = _wait(lambda: (lambda j: j if j and j["status"] != "running" else None)(_get(base, f"/api/runs/{rid}")),
                    240.0, 0.5)
        out["run_status"] = None if run is None else run["status"]
        out["run_outcome"] = None if run is None else run["outcome"]
        out["run_modes"] = [] if run is None else [m["mode"] for m in run["modes"]]
        h = _get(base, "/api/health") or {}
        out["link_errors"] = (h.get("vehicle") or {}).get("link_errors")
        out["components_kept"] = len((h.get("vehicle") or {}).get("components") or [])
        out["server_alive"] = server.alive
    finally:
        vehicle.terminate()
        try:
            vehicle.wait(timeout=15)
        except subprocess.TimeoutExpired:
            vehicle.kill()
        vlog.close()
        out["server_exit_code"] = server.stop()
    log = server.log_tail(10**7)
    out["log_tracebacks"] = log.count("Traceback")
    out["log_link_warnings"] = log.count("mavlink udpin:")
    return out


# ============================================================================ video
def _video_units(frames: int, width_px: int, height_px: int) -> list[tuple[int, bool, bytes]]:
    """``frames`` encoded access units of a moving test picture, 10 frames/s, a key frame each 10."""
    import numpy as np

    from auslun_core.drivers.video.codec import FrameStamp, VideoEncoder

    enc = VideoEncoder(width_px, height_px, rate_hz=10.0, keyint=10, bitrate_bps=800_000)
    xs = np.arange(width_px, dtype=np.int32)[None, :]
    ys = np.arange(height_px, dtype=np.int32)[:, None]
    units = []
    for i in range(frames):
        img = np.zeros((height_px, width_px, 3), np.uint8)
        img[:, :, 0] = ((xs + 4 * i) % 256).astype(np.uint8)
        img[:, :, 1] = ((ys * 2 + 3 * i) % 256).astype(np.uint8)
        y = (5 * i) % (height_px - 40)
        img[y:y + 40, 100:180, 2] = 255
        units += enc.encode(img, FrameStamp(i, i / 10.0))
    enc.close()
    return units


def _mpegts(units: list[tuple[int, bool, bytes]], width_px: int, height_px: int) -> list[list[bytes]]:
    """The units muxed into MPEG-TS as the camera sends it: each unit's 1316-byte datagrams."""
    import av

    buf = io.BytesIO()
    out: Any = av.open(buf, "w", format="mpegts", options={"mpegts_flags": "resend_headers",
                                                           "omit_video_pes_length": "0", "max_delay": "0"})
    stream = out.add_mux_stream("h264", rate=10, width=width_px, height=height_px,
                                time_base=fractions.Fraction(1, 90000))
    per_unit: list[list[bytes]] = []
    pending = b""
    for pts, key, data in units:
        p: Any = av.Packet(data)
        p.pts = p.dts = pts
        p.time_base = fractions.Fraction(1, 90000)
        p.stream = stream
        p.is_keyframe = key
        out.mux(p)
        raw = buf.getvalue()
        buf.seek(0)
        buf.truncate()
        pending += raw
        n = len(pending) - len(pending) % 1316
        per_unit.append([pending[i:i + 1316] for i in range(0, n, 1316)])
        pending = pending[n:]
    out.close()
    pending += buf.getvalue()
    if pending:
        per_unit[-1].append(pending)
    return per_unit


def _corrupt_unit(rng: random.Random, data: bytes) -> bytes:
    b = bytearray(data)
    k = rng.randrange(5)
    if k == 0:
        for _ in range(rng.randint(1, 30)):
            i = rng.randrange(len(b))
            b[i] ^= 1 << rng.randrange(8)
    elif k == 1:
        b = b[:rng.randrange(1, len(b))]
    elif k == 2:
        i = rng.randrange(len(b))
        b[i:i + 64] = bytes(rng.getrandbits(8) for _ in range(64))
    elif k == 3:  # a garbage NAL unit of a random type, parameter sets included
        b = bytearray(b"\x00\x00\x00\x01" + bytes([rng.randrange(256)])
                      + bytes(rng.getrandbits(8) for _ in range(rng.randint(4, 2000))))
    else:  # a garbage unit after a sound head
        cut = rng.randrange(len(b))
        b = b[:cut] + bytes(rng.getrandbits(8) for _ in range(rng.randint(1, 500)))
    return bytes(b)


def fuzz_video(work: Path, packets: int = 1000, seed: int = 1,
               progress: Callable[[int], None] | None = None) -> dict[str, Any]:
    """The ``video`` part (module docstring); its figures."""
    rng = random.Random(seed)
    width_px, height_px = 640, 360
    bad_frames = max(10, -(-packets // 10) * 10)  # whole GOPs, so the clean part starts on a key frame
    units = _video_units(CLEAN_BEFORE + bad_frames + CLEAN_AFTER, width_px, height_px)
    corrupted = 0
    for i in range(CLEAN_BEFORE, CLEAN_BEFORE + bad_frames):
        if corrupted < packets:
            pts, key, data = units[i]
            units[i] = (pts, key, _corrupt_unit(rng, data))
            corrupted += 1
    dgrams = _mpegts(units, width_px, height_px)
    vport = free_port(socket.SOCK_DGRAM)
    server = ServerProcess(work / "var-video", work / "serve-video.log",
                           extra=["--link", "mavlink", "--mavlink", f"udpin:127.0.0.1:{free_port(socket.SOCK_DGRAM)}",
                                  "--video", f"udp://127.0.0.1:{vport}"])
    server.start()
    base = server.base
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    out: dict[str, Any] = {"corrupted_units": corrupted, "bad_frames": bad_frames}
    mutated = garbage = 0

    def video() -> dict[str, Any]:
        return ((_get(base, "/api/health") or {}).get("vehicle") or {}).get("video") or {}

    def send(lo: int, hi: int, rate_hz: float, fuzz: bool) -> None:
        nonlocal mutated, garbage
        t0 = time.monotonic()
        for i in range(lo, hi):
            for d in dgrams[i]:
                if fuzz and rng.random() < 1 / 6:
                    d = _corrupt_unit(rng, d)[:1316]
                    mutated += 1
                sock.sendto(d, ("127.0.0.1", vport))
                if fuzz and rng.random() < 0.1:
                    sock.sendto(bytes(rng.getrandbits(8) for _ in range(rng.randint(1, 1316))), ("127.0.0.1", vport))
                    garbage += 1
            if fuzz and progress is not None:
                progress(1)
            lag = t0 + (i + 1 - lo) / rate_hz - time.monotonic()
            if lag > 0:
                time.sleep(lag)

    try:
        time.sleep(0.5)
        send(0, CLEAN_BEFORE, 10.0, False)  # the source opens on it (probing takes its first 2-3 s)
        out["frames_clean_before"] = video().get("frames", 0)
        if not out["frames_clean_before"]:
            raise RuntimeError(f"the server decoded no frame of the clean stream: {server.log_tail()}")
        send(CLEAN_BEFORE, CLEAN_BEFORE + bad_frames, 50.0, True)
        t_clean = time.monotonic()  # the fuzz ends, the clean stream resumes (from a key frame)
        frames_end = video().get("frames", 0)
        out["server_alive_after_fuzz"] = server.alive
        sender = threading.Thread(target=send, args=(CLEAN_BEFORE + bad_frames, len(dgrams), 10.0, False), daemon=True)
        sender.start()
        recovered = None
        while time.monotonic() - t_clean < 10.0:
            v = video()
            if v.get("frames", 0) > frames_end and v.get("state") == "streaming":
                recovered = time.monotonic() - t_clean
                break
            time.sleep(LINK_WORKS_POLL_S)
        sender.join(timeout=10)
        out["video_works_after_s"] = None if recovered is None else round(recovered, 3)
        v = video()
        out["frames_clean_after"] = v.get("frames", 0) - frames_end
        out["mutated_datagrams"], out["garbage_datagrams"] = mutated, garbage
        out["counters"] = {k: v.get(k) for k in ("frames", "decode_errors", "corrupt_frames", "frames_lost",
                                                  "read_errors", "stream_errors", "join_discards", "connects",
                                                  "state", "last_error")}
        out["server_alive"] = server.alive
    finally:
        sock.close()
        out["server_exit_code"] = server.stop()
    log = server.log_tail(10**7)
    out["log_tracebacks"] = log.count("Traceback")
    out["log_video_warnings"] = log.count("damaged data")
    return out


# ============================================================================ disk full
def disk_methods() -> Iterator[str]:
    """The ways of a full disk this machine offers, best first (module docstring)."""
    probe = tempfile.mkdtemp(prefix="auslun-probe-")
    try:
        unshare = shutil.which("unshare")
        if unshare is not None:
            r = subprocess.run([unshare, "--user", "--map-root-user", "--mount", "sh", "-c",
                                f"mount -t tmpfs -o size=64k tmpfs {probe}"], capture_output=True, timeout=20,
                               check=False)
            if r.returncode == 0:
                yield "tmpfs"
    finally:
        shutil.rmtree(probe, ignore_errors=True)
    yield "rlimit"


DISK_LIMIT_BYTES = 1 << 20


def fuzz_disk(work: Path, method: str = "auto") -> dict[str, Any]:
    """The ``disk`` part (module docstring); its figures."""
    import httpx

    if method == "auto":
        method = next(disk_methods())
    data = work / "var-disk"
    data.mkdir(parents=True, exist_ok=True)
    prefix: list[str] = []
    if method == "tmpfs":
        # a quarter of it taken by a filler file, freed once the disk is full
        prefix = ["unshare", "--user", "--map-root-user", "--mount", "sh", "-c",
                  f'mount -t tmpfs -o size={DISK_LIMIT_BYTES} tmpfs "{data}" && '
                  f'head -c {DISK_LIMIT_BYTES // 4} /dev/zero > "{data}/filler" && exec "$@"', "auslun-serve"]
    server = ServerProcess(data, work / "serve-disk.log", speed=20.0, prefix=prefix,
                           fsize_limit_bytes=DISK_LIMIT_BYTES if method == "rlimit" else None)
    out: dict[str, Any] = {"method": method, "limit_bytes": DISK_LIMIT_BYTES}
    server.start()
    base = server.base
    # the token is in the server's own view of the data directory (a tmpfs only it sees)
    root = Path(f"/proc/{server.pid}/root") if method == "tmpfs" else Path("/")
    token = (root / data.relative_to("/") / "token").read_text().strip()
    auth = {"Authorization": f"Bearer {token}"}
    events: list[dict[str, Any]] = []
    stop = threading.Event()

    def follow() -> None:
        import asyncio

        import websockets

        async def main() -> None:
            async with websockets.connect(f"ws://127.0.0.1:{server.port}/ws/state", max_queue=None) as ws:
                while not stop.is_set():
                    try:
                        msg = await asyncio.wait_for(ws.recv(), 0.5)
                    except TimeoutError:
                        continue
                    events.extend(json.loads(msg).get("events") or [])

        try:
            asyncio.run(main())
        except Exception:  # the server went: the events so far are what the check reads
            pass

    viewer = threading.Thread(target=follow, daemon=True)
    viewer.start()
    try:
        with httpx.Client(base_url=base, headers=auth, timeout=10.0) as c:
            mid = c.post("/api/missions", json={"mission": load_mission("bay").to_dict()}).json()["id"]
            rid = c.post("/api/runs", json={"mission_id": mid, "scenario": {"duration_s": 3000}}).json()["id"]
            t0 = time.monotonic()
            st: dict[str, Any] = {}
            while time.monotonic() - t0 < 120.0:
                st = c.get("/api/state").json()
                if st["status"] != "running":
                    break
                time.sleep(0.1)
            out["stopped_after_s"] = round(time.monotonic() - t0, 1)
            out["run_status_live"], out["run_mode_live"] = st.get("status"), st.get("mode")
            time.sleep(0.5)
            stop.set()
            viewer.join(timeout=5)
            storage_events = [e for e in events if e.get("kind") == "storage"]
            out["storage_event"] = storage_events[0]["reason"] if storage_events else None
            out["events_streamed"] = len(events)
            h = c.get("/api/health")
            out["health_http"], hj = h.status_code, h.json()
            out["health_status"], out["storage"] = hj.get("status"), hj.get("storage")
            save = c.post("/api/missions", json={"mission": load_mission("corridor").to_dict()})
            out["save_when_full_http"], out["save_when_full_detail"] = save.status_code, save.json().get("detail")
            out["read_when_full_http"] = c.get("/api/missions").status_code
            out["run_stored_status"] = c.get(f"/api/runs/{rid}").json().get("status")
            if method == "tmpfs":  # free the disk: the next write succeeds and the health is ok again
                filler = root / data.relative_to("/") / "filler"
                out["freed"] = filler.exists()
                if filler.exists():
                    filler.unlink()
                save = c.post("/api/missions", json={"mission": load_mission("corridor").to_dict()})
                out["save_after_free_http"] = save.status_code
                hf = c.get("/api/health").json()
                out["health_after_free"] = hf.get("status")
                out["writes_ok_after_free"] = (hf.get("storage") or {}).get("writes_ok")
                nxt = c.post("/api/runs", json={"mission_id": mid})  # stores the aborted run's end first
                out["next_run_http"] = nxt.status_code
                out["run_stored_status_after_free"] = c.get(f"/api/runs/{rid}").json().get("status")
                if nxt.status_code == 201:
                    c.post(f"/api/runs/{nxt.json()['id']}/abort")
        out["server_alive"] = server.alive
    finally:
        stop.set()
        out["server_exit_code"] = server.stop()
    log = server.log_tail(10**7)
    out["log_storage_errors"] = log.count("storage:")
    out["log_tracebacks"] = log.count("Traceback")
    return out


# ============================================================================ the command
def bench_fuzz(parts: list[str], packets: int = 100_000, rate_hz: float = 5000.0, video_packets: int = 1000,
               disk_method: str = "auto", seed: int = 1, work_dir: Path | None = None,
               progress: Callable[[int], None] | None = None) -> dict[str, Any]:
    """The parts asked for; their figures by part."""
    work = work_dir if work_dir is not None else Path(tempfile.mkdtemp(prefix="auslun-fuzz-"))
    work.mkdir(parents=True, exist_ok=True)
    out: dict[str, Any] = {"work_dir": str(work), "seed": seed}
    if "mavlink" in parts:
        out["mavlink"] = fuzz_mavlink(work, packets, rate_hz, seed, progress)
    if "video" in parts:
        out["video"] = fuzz_video(work, video_packets, seed, progress)
    if "disk" in parts:
        out["disk"] = fuzz_disk(work, disk_method)
    return out


def _crashed(part: dict[str, Any]) -> bool:
    """The server died (its exit code on SIGTERM is -15, or 0 when uvicorn caught it)."""
    return not part.get("server_alive", False) or part.get("server_exit_code") not in (0, -15)


def cmd_bench_fuzz(args: argparse.Namespace) -> int:
    parts = [p.strip() for p in args.parts.split(",") if p.strip()]
    bad = [p for p in parts if p not in PARTS]
    if bad or not parts:
        raise CliError(f"--parts: expected some of {', '.join(PARTS)}, got {args.parts!r}")
    if args.packets < 1 or args.video_packets < 1:
        raise CliError("--packets and --video-packets: must be >= 1")
    if not args.rate > 0:
        raise CliError(f"--rate: must be > 0, got {args.rate}")
    from tqdm import tqdm

    total = (args.packets if "mavlink" in parts else 0) + (max(10, -(-args.video_packets // 10) * 10)
                                                          if "video" in parts else 0)
    with tqdm(total=total, desc="bench fuzz", unit="pkt", file=sys.stderr, disable=args.no_progress) as bar:
        res = bench_fuzz(parts, args.packets, args.rate, args.video_packets, args.disk_method, args.seed,
                         Path(args.work_dir) if args.work_dir else None, progress=bar.update)
    res["machine"] = machine_description()
    crashed = [p for p in PARTS if p in res and _crashed(res[p])]
    res["crashes"] = len(crashed)
    if args.json:
        emit(json.dumps(res, indent=2))
        return 1 if crashed else 0
    if "mavlink" in res:
        m = res["mavlink"]
        kinds = ", ".join(f"{k} {v}" for k, v in m["kinds"].items())
        emit(f"MAVLink: {m['packets']} packets in {m['fuzz_s']} s ({kinds}), {m['kernel_drops']} dropped by the kernel")
        emit(f"  link errors counted: {m['link_errors']}; components kept {m['components_kept']}; "
             f"{m['log_link_warnings']} link warnings and {m['log_tracebacks']} tracebacks in the log")
        emit(f"  the run stepped on {m['frames_during_fuzz']} frames during the fuzz; the link works "
             f"{m['link_works_after_s']} s after it; run {m['run_status']} ({m['run_outcome']}), modes "
             f"{' > '.join(m['run_modes'])}; server {'alive' if not _crashed(m) else 'CRASHED'}")
    if "video" in res:
        v = res["video"]
        emit(f"video: {v['corrupted_units']} corrupted H.264 access units, {v['mutated_datagrams']} mutated and "
             f"{v['garbage_datagrams']} garbage MPEG-TS datagrams; counters {v['counters']}")
        emit(f"  the first clean frame {v['video_works_after_s']} s after the clean stream resumed "
             f"({v['frames_clean_after']} clean frames); {v['log_video_warnings']} damaged-data warnings and "
             f"{v['log_tracebacks']} tracebacks in the log; server {'alive' if not _crashed(v) else 'CRASHED'}")
    if "disk" in res:
        d = res["disk"]
        emit(f"disk full ({d['method']}, {d['limit_bytes'] // 1024} KiB): the run {d['run_status_live']} "
             f"({d['run_mode_live']}) {d['stopped_after_s']} s after its start; event: {d['storage_event']}")
        emit(f"  /api/health {d['health_http']} {d['health_status']}: {d['storage']}")
        emit(f"  a save answers {d['save_when_full_http']} ({d['save_when_full_detail']}), reads "
             f"{d['read_when_full_http']}; the run stored as {d['run_stored_status']}"
             + (f"; after freeing space a save answers {d.get('save_after_free_http')} (writes_ok "
                f"{d.get('writes_ok_after_free')}, the health {d.get('health_after_free')} for 30 s), the next run "
                f"starts ({d.get('next_run_http')}) and the aborted run is stored as "
                f"{d.get('run_stored_status_after_free')}" if d["method"] == "tmpfs" else "")
             + f"; {d['log_storage_errors']} storage lines in the log; server "
               f"{'alive' if not _crashed(d) else 'CRASHED'}")
    emit(f"crashes: {res['crashes']}; seed {res['seed']}; loopback; data in {res['work_dir']}; "
         f"machine: {res['machine']}")
    return 1 if crashed else 0


def add_parsers(bench_sub: Any) -> None:
    """Register ``auslun bench fuzz``."""
    b = bench_sub.add_parser("fuzz", help="random and mutated MAVLink packets, corrupted H.264, a full disk",
                             description="Bad input at a real server on loopback: MAVLink datagrams at the GCS's "
                                         "port mid-run, corrupted H.264 into its video input, a data directory "
                                         "that fills up mid-run. Exit code 1 if the server crashed.")
    b.add_argument("--parts", default="mavlink,video,disk", help="which: mavlink,video,disk (default all)")
    b.add_argument("--packets", type=int, default=100_000, help="MAVLink datagrams (default 100000)")
    b.add_argument("--rate", type=float, default=5000.0, help="MAVLink datagrams per second (default 5000)")
    b.add_argument("--video-packets", type=int, default=1000, help="corrupted H.264 access units (default 1000)")
    b.add_argument("--disk-method", choices=["auto", "tmpfs", "rlimit"], default="auto",
                   help="how the disk fills (default: tmpfs where a private mount namespace can be made, else "
                        "rlimit)")
    b.add_argument("--seed", type=int, default=1)
    b.add_argument("--work-dir", help="where the data directories and the servers' logs go (default: a new temp dir)")
    b.add_argument("--no-progress", action="store_true", help="no progress bar")
    b.add_argument("--json", action="store_true")
    b.set_defaults(func=cmd_bench_fuzz)

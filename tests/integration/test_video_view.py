"""WS /ws/video (the console's camera view) with FastAPI's test client: on the simulator link;
the feed on a video link with a stand-in stream and detector (the boxes of each frame's own
detector pass); and a MAVLink link to a real ``auslun sim-vehicle`` streaming its camera.

The check that each frame's boxes are the detections of that frame: the test wraps the
runtime's ``on_state`` hook (called right after each simulator tick, before the feed takes its
snapshot) and records the world's detections and camera pose by mission time; every frame's
header must carry exactly those of its ``t_s``.
"""

from __future__ import annotations

import asyncio
import json
import math
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from fastapi.testclient import TestClient
from support import wait_for

from auslun_core.drivers.vehicle_sim.video_source import camera_pose
from auslun_core.observation import Detection, Identity
from gcs_server.app import create_app, is_console_file
from gcs_server.camera_feed import CameraFeed, box_of, pack, unpack
from gcs_server.settings import Settings, SettingsError

CASES = Path(__file__).resolve().parents[2] / "auslun_core" / "cases"
VIDEO_SCENARIO = Path(__file__).resolve().parent / "data" / "video_corridor.json"
SEED = 3  # the corridor case's run of this seed has the USV detected from t = 1.1 s


def auth(client: TestClient) -> dict[str, str]:
    return {"Authorization": f"Bearer {client.app.state.token}"}


@pytest.fixture
def client(tmp_path: Path) -> Any:
    # the replay's record off: here nothing is rendered without a client (with it, see test_replay_frames.py)
    app = create_app(Settings(data_dir=tmp_path / "var", speed=1.0, port=8000, viser_port=0, scene=False,
                              record_video_fps=0.0))
    with TestClient(app) as c:
        yield c


def _start(c: TestClient) -> str:
    mission = json.loads((CASES / "corridor.json").read_text())
    mid = c.post("/api/missions", json={"mission": mission}, headers=auth(c)).json()["id"]
    r = c.post("/api/runs", json={"mission_id": mid, "seed": SEED}, headers=auth(c))
    assert r.status_code == 201, r.text
    rid: str = r.json()["id"]
    return rid


def _record_ticks(c: TestClient) -> dict[float, tuple[tuple[Detection, ...], Any, str]]:
    """World detections, camera pose and mode of every tick, by mission time (the runtime's hook)."""
    runtime = c.app.state.runtime
    seen: dict[float, tuple[tuple[Detection, ...], Any, str]] = {}
    inner = runtime.on_state

    def on_state(state: dict[str, Any]) -> None:
        sim = runtime.simulator
        if sim is not None:
            w = sim.world
            seen[w.t_s] = (tuple(w.detections), camera_pose(w), sim.run.supervisor.mode.value)
        inner(state)

    runtime.on_state = on_state
    return seen


def _frames(ws: Any, n: int, ack: bool = True) -> list[tuple[dict[str, Any], bytes, float]]:
    """``n`` frames (header, JPEG, arrival time), each acknowledged; status messages skipped."""
    out = []
    while len(out) < n:
        msg = ws.receive()
        if msg.get("bytes") is None:
            assert json.loads(msg["text"])["type"] == "status"
            continue
        header, jpeg = unpack(msg["bytes"])
        out.append((header, jpeg, time.monotonic()))
        if ack:
            ws.send_text("ack")
    return out


def test_frames_carry_the_detections_of_their_own_tick(client: TestClient) -> None:
    c = client
    seen = _record_ticks(c)
    rid = _start(c)
    wait_for(lambda: len(seen) >= 3, 10.0)
    assert c.get("/api/video").json()["frames_rendered"] == 0, "frames rendered without a client"
    with c.websocket_connect("/ws/video") as ws:
        first = json.loads(ws.receive()["text"])
        assert first["type"] == "status" and first["state"] == "run active" and first["fps"] == 10.0
        frames = _frames(ws, 20)
    ids = [h["frame_id"] for h, _, _ in frames]
    assert all(b > a for a, b in zip(ids, ids[1:], strict=False)), ids
    with_boxes = 0
    for header, jpeg, _ in frames:
        assert header["source"] == "sim" and header["run_id"] == rid
        assert (header["width"], header["height"]) == (1280, 720)
        img = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
        assert img is not None and img.shape == (720, 1280, 3)
        dets, pose, mode = seen[header["t_s"]]  # the tick the frame shows
        assert header["boxes"] == [box_of(d) for d in dets], header["t_s"]
        assert header["mode"] == mode
        assert header["hfov_deg"] == pytest.approx(math.degrees(pose.hfov_rad), abs=1e-9)
        assert header["pitch_deg"] == pytest.approx(math.degrees(pose.pitch_down_rad), abs=1e-9)
        assert header["yaw_deg"] == pytest.approx(math.degrees(pose.yaw_left_rad), abs=1e-9)
        assert 0 <= time.time() - header["wall_time"] < 30 and header["tick_wall_time"] <= header["wall_time"]
        if header["laser"] is not None:
            assert header["laser"]["u"] == 0.0 and header["laser"]["range_m"] > 0
        with_boxes += bool(header["boxes"])
    assert with_boxes > 0, "no frame with a detection: the check above compared empty lists only"
    st = wait_for(lambda: (s := c.get("/api/video").json())["clients"] == 0 and s, 5.0)
    assert st["frames_rendered"] >= 20 and st["last_error"] == ""
    n = st["frames_rendered"]
    time.sleep(0.5)
    assert c.get("/api/video").json()["frames_rendered"] <= n + 1, "still rendering without a client"


def test_rate_query_and_flow_control(client: TestClient) -> None:
    c = client
    _start(c)
    with c.websocket_connect("/ws/video?fps=2") as ws:
        assert json.loads(ws.receive()["text"])["fps"] == 2.0
        frames = _frames(ws, 4)
    t = [h["t_s"] for h, _, _ in frames]
    assert all(b - a >= 0.3 for a, b in zip(t, t[1:], strict=False)), t  # 0.5 s apart, a half-period early allowed
    # a client that does not acknowledge gets the next frame only after ACK_TIMEOUT_S (1 s)
    with c.websocket_connect("/ws/video") as ws:
        frames = _frames(ws, 3, ack=False)
    gaps = [b[2] - a[2] for a, b in zip(frames, frames[1:], strict=False)]
    assert all(g >= 0.8 for g in gaps), gaps


def test_status_without_a_run(client: TestClient) -> None:
    with client.websocket_connect("/ws/video") as ws:
        assert json.loads(ws.receive()["text"])["state"] == "no run"
        assert json.loads(ws.receive()["text"])["state"] == "no run"  # again after a second without frames


def test_pack_unpack_and_settings() -> None:
    header = {"frame_id": 7, "boxes": [{"identity": "usv", "confidence": 0.5, "u": 0.1, "v": -0.2, "width": 0.03}]}
    msg = pack(header, b"\xff\xd8jpeg")
    assert int.from_bytes(msg[:4], "big") == len(msg) - 4 - len(b"\xff\xd8jpeg")
    assert unpack(msg) == (header, b"\xff\xd8jpeg")
    with pytest.raises(ValueError):
        unpack(msg[:2])
    with pytest.raises(ValueError):
        unpack(msg[:10])
    assert Settings.from_env({"AUSLUN_VIDEO_VIEW_FPS": "5", "AUSLUN_VIDEO_VIEW_SCALE": "1"}).video_view_fps == 5.0
    for bad in ({"video_view_fps": 0.0}, {"video_view_fps": 31.0}, {"video_view_scale": 0.1}):
        with pytest.raises(SettingsError, match=next(iter(bad))):
            Settings(**bad)  # type: ignore[arg-type]
    assert is_console_file("css/camera.css") and not is_console_file("css/x/camera.css")
    assert not is_console_file("css/camera.js")


def test_console_serves_the_camera_view(client: TestClient) -> None:
    r = client.get("/css/camera.css")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/css")
    r = client.get("/js/camera_view.js")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/javascript")
    page = client.get("/").text
    assert '<section id="camera-view"' in page and 'href="css/camera.css"' in page


# ------------------------------------------------------------------ the video link
class FakeStream:
    """A stream whose frame k (time k / 30 s) is filled with the grey level k % 250."""

    state = "streaming"

    def __init__(self) -> None:
        self.cond = threading.Condition()
        self.frames = 0

    def push(self) -> None:
        with self.cond:
            self.frames += 1
            self.cond.notify_all()

    def wait_newer(self, seen: int, timeout_s: float) -> tuple[int, float, Any, int] | None:
        with self.cond:
            if not self.cond.wait_for(lambda: self.frames > seen, timeout_s):
                return None
            k = self.frames
        return k, k / 30.0, np.full((90, 160, 3), k % 250, np.uint8), k


class FakeTap:
    """A detector two frames behind the stream, whose box's ``u`` names its frame (k / 1000)."""

    def __init__(self, stream: FakeStream, running: bool) -> None:
        self.stream, self.running = stream, running

    def source(self) -> FakeStream:
        return self.stream

    def detections(self) -> tuple[float, tuple[Detection, ...]]:
        k = max(1, self.stream.frames - 2)
        return k / 30.0, (Detection(Identity.TARGET, 0.9, k / 1000.0, 0.0, 0.05),)

    def detector_running(self) -> bool:
        return self.running

    def hfov_rad_at(self, t_s: float) -> float | None:
        return math.radians(20.0)


async def _video_frames(running: bool, n: int) -> list[tuple[dict[str, Any], bytes]]:
    stream = FakeStream()
    feed = CameraFeed(10.0, video=FakeTap(stream, running), get_mode=lambda: "SEARCH")
    feed.start()
    client = feed.add_client()
    stop = threading.Event()

    def camera() -> None:
        while not stop.is_set():
            stream.push()
            time.sleep(1 / 30)

    pusher = threading.Thread(target=camera, daemon=True)
    pusher.start()
    out = []
    try:
        while len(out) < n:
            msg = await asyncio.wait_for(client.queue.get(), 5.0)
            out.append(unpack(msg))
    finally:
        stop.set()
        feed.remove_client(client)
        await feed.stop()
        pusher.join(2.0)
    return out


def test_video_link_frames_carry_the_boxes_of_their_own_frame() -> None:
    frames = asyncio.run(_video_frames(True, 8))
    for header, jpeg in frames:
        k = round(header["t_s"] * 30.0)
        img = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_GRAYSCALE)
        assert abs(float(img.mean()) - k % 250) < 3, (k, img.mean())  # the image of frame k ...
        assert header["boxes"] == [{"identity": "target", "confidence": 0.9, "u": k / 1000.0, "v": 0.0,
                                    "width": 0.05}]  # ... with the boxes of frame k
        assert header["source"] == "video" and header["mode"] == "SEARCH"
        assert header["hfov_deg"] == pytest.approx(20.0)
    ids = [h["frame_id"] for h, _ in frames]
    assert ids == sorted(set(ids))


def test_video_link_without_a_detector_sends_frames_without_boxes() -> None:
    frames = asyncio.run(_video_frames(False, 3))
    assert all(h["boxes"] is None for h, _ in frames)


def _free_port(kind: int) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_mavlink_link_streams_the_decoded_video_and_the_detectors_boxes(tmp_path: Path) -> None:
    """A real ``auslun sim-vehicle`` rendering and streaming its camera (MPEG-TS/UDP, SEI stamps):
    frames without boxes before a run (no detector yet), then the detector's boxes of each frame."""
    udp, video_port = _free_port(socket.SOCK_DGRAM), _free_port(socket.SOCK_DGRAM)
    tpl = tmp_path / "templates"
    proc = subprocess.Popen([sys.executable, "-m", "auslun_core.cli", "sim-vehicle", "--scenario", str(VIDEO_SCENARIO),
                             "--seed", "3", "--udp", f"127.0.0.1:{udp}", "--speed", "1", "--video",
                             f"udp://127.0.0.1:{video_port}", "--write-templates", str(tpl), "--duration", "120"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    settings = Settings(data_dir=tmp_path / "var", link="mavlink", mavlink=f"udpin:127.0.0.1:{udp}",
                        video=f"udp://127.0.0.1:{video_port}", viser_port=0, scene=False)
    try:
        with TestClient(create_app(settings)) as c:
            hdr = auth(c)
            wait_for(lambda: c.get("/api/health").json()["vehicle"]["ready"], 60.0, 0.2)
            with c.websocket_connect("/ws/video") as ws:
                assert json.loads(ws.receive()["text"])["source"] == "video"
                before = _frames(ws, 3)
            mission = json.loads((CASES / "corridor.json").read_text())
            mid = c.post("/api/missions", json={"mission": mission}, headers=hdr).json()["id"]
            for ident in ("target", "usv"):
                files = {"file": (f"{ident}.png", (tpl / f"{ident}.png").read_bytes(), "image/png")}
                assert c.put(f"/api/missions/{mid}/templates/{ident}", files=files, headers=hdr).status_code == 200
            r = c.post("/api/runs", json={"mission_id": mid}, headers=hdr)
            assert r.status_code == 201, r.text
            with c.websocket_connect("/ws/video") as ws:
                during = _frames(ws, 10)
    finally:
        proc.terminate()
        _, err = proc.communicate(timeout=15)
    for header, jpeg, _ in before + during:
        assert header["source"] == "video" and (header["width"], header["height"]) == (1280, 720), err[-500:]
        assert cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR).shape == (720, 1280, 3)
        assert header["hfov_deg"] is not None and 0 < header["hfov_deg"] < 90
    assert all(h["boxes"] is None for h, _, _ in before)  # no templates, no detector: no boxes to show
    matched = [h for h, _, _ in during if h["boxes"] is not None]
    assert len(matched) >= 5, [h["boxes"] for h, _, _ in during]  # the detector's boxes, each of its own frame
    assert all(h["mode"] is not None for h, _, _ in during)
    t = [h["t_s"] for h, _, _ in during]
    assert t == sorted(t) and len(set(t)) == len(t)

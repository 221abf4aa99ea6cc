"""The camera-view frames of a run's record for the replay: recorded while the run is active
(with or without a console on ``/ws/video``), at ``--record-video-fps`` per mission second, small
(640 px wide), each with the header of its own tick (boxes, pose, mode); served by
``GET /api/runs/{id}/frames`` (the index) and ``GET /api/runs/{id}/frames/{t_s}`` (the frame at
or just before t, packed as on the socket, or the bare JPEG); bounded (thinned to half) and
deleted with their run; recorded from the video link's decoded frames too.
"""

from __future__ import annotations

import asyncio
import json
import math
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
from gcs_server.app import create_app
from gcs_server.camera_feed import RECORD_WIDTH_PX, CameraFeed, FrameRecorder, box_of, unpack
from gcs_server.settings import Settings, SettingsError
from gcs_server.store import Store

CASES = Path(__file__).resolve().parents[2] / "auslun_core" / "cases"
SEED = 3  # the corridor case's run of this seed has the USV detected at t = 1.1-1.9 s and from 25.7 s
SPEED = 4.0
FPS = 2.0
PERIOD_S = max(1.0, SPEED) / FPS  # mission seconds between recorded frames
TICK_S = 0.1  # the simulator's frame period


def _auth(c: TestClient) -> dict[str, str]:
    return {"Authorization": f"Bearer {c.app.state.token}"}


def _app(tmp_path: Path, fps: float) -> Any:
    return create_app(Settings(data_dir=tmp_path / "var", speed=SPEED, port=8000, viser_port=0, scene=False,
                               record_video_fps=fps))


def _start(c: TestClient) -> str:
    mission = json.loads((CASES / "corridor.json").read_text())
    mid = c.post("/api/missions", json={"mission": mission}, headers=_auth(c)).json()["id"]
    r = c.post("/api/runs", json={"mission_id": mid, "seed": SEED}, headers=_auth(c))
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


def _mission_t(c: TestClient) -> float:
    return float(c.get("/api/state").json().get("t_s") or 0.0)


def _end(c: TestClient, rid: str) -> None:
    assert c.post(f"/api/runs/{rid}/abort", headers=_auth(c)).status_code == 200
    wait_for(lambda: c.get(f"/api/runs/{rid}").json()["status"] != "running", 30, 0.05)
    done = threading.Event()
    c.app.state.runtime.writer.submit(done.set)  # the writes queued before it are done when it runs
    assert done.wait(10)


def _gaps(ts: list[float]) -> list[float]:
    return [b - a for a, b in zip(ts, ts[1:], strict=False)]


def test_frames_are_recorded_with_and_without_a_client_and_served_by_time(tmp_path: Path) -> None:
    with TestClient(_app(tmp_path, FPS)) as c:
        seen = _record_ticks(c)
        rid = _start(c)
        # no client on /ws/video: the record's frames are made anyway
        wait_for(lambda: _mission_t(c) > 7 * PERIOD_S, 30, 0.05)
        st = c.get("/api/video").json()
        assert st["clients"] == 0 and st["frames_sent"] == 0 and st["frames_recorded"] >= 5, st
        assert st["record_fps"] == FPS and st["record_period_s"] == PERIOD_S and st["last_error"] == "", st
        t_client = _mission_t(c)
        # a client on the live view meanwhile: its frames are the view's size, the record goes on at its rate
        live = []
        with c.websocket_connect("/ws/video") as ws:
            while _mission_t(c) < max(t_client + 5 * PERIOD_S, 30.0):  # past 25.7 s: frames with boxes
                msg = ws.receive()
                if msg.get("bytes") is not None:
                    live.append(unpack(msg["bytes"])[0])
                    ws.send_text("ack")
        _end(c, rid)

        st = c.get("/api/video").json()
        print(f"record: {st['frames_recorded']} frames, {st['record_kb_mean']} kB and {st['record_encode_ms_mean']} ms "
              f"(scale and encode) each; renders (view and record) {st['render_ms_mean']} ms each")
        assert len(live) >= 10 and all((h["width"], h["height"]) == (1280, 720) for h in live)
        assert all("recorded" not in h for h in live)
        index = c.get(f"/api/runs/{rid}/frames").json()
        ts, ids = index["t_s"], index["frame_id"]
        assert index["run_id"] == rid and index["count"] == len(ts) == len(ids) >= 14, index
        assert ts == sorted(ts) and ids == sorted(ids) and len(set(ts)) == len(ts)
        assert ts[0] <= TICK_S + 1e-9  # the run's first tick
        gaps = _gaps(ts)
        # a frame every PERIOD_S of mission time, each the tick of its slot (the view's snapshots never
        # replace the record's); only a feed thread a whole period behind (a loaded machine) skips one
        periods = [round(g / PERIOD_S) for g in gaps]
        assert all(n >= 1 and n * PERIOD_S - 1e-6 <= g <= n * PERIOD_S + TICK_S + 1e-6
                   for g, n in zip(gaps, periods, strict=True)), gaps
        assert sum(n > 1 for n in periods) <= len(periods) // 5, gaps
        with_boxes = 0
        total = 0
        for t, fid in zip(ts, ids, strict=True):
            r = c.get(f"/api/runs/{rid}/frames/{t!r}")
            assert r.status_code == 200 and r.headers["content-type"] == "application/vnd.auslun.frame"
            header, jpeg = unpack(r.content)
            total += len(jpeg)
            assert header["t_s"] == t and header["frame_id"] == fid and header["run_id"] == rid
            assert header["recorded"] is True and header["source"] == "sim"
            assert (header["width"], header["height"]) == (RECORD_WIDTH_PX, 360)
            img = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
            assert img is not None and img.shape == (360, RECORD_WIDTH_PX, 3)
            dets, pose, mode = seen[t]  # the header of the tick the frame shows
            assert header["boxes"] == [box_of(d) for d in dets], t
            assert header["mode"] == mode
            assert header["hfov_deg"] == pytest.approx(math.degrees(pose.hfov_rad), abs=1e-9)
            assert header["yaw_deg"] == pytest.approx(math.degrees(pose.yaw_left_rad), abs=1e-9)
            with_boxes += bool(header["boxes"])
        assert with_boxes > 0, "no recorded frame with a detection: the check above compared empty lists only"
        assert index["bytes_total"] == total and total / len(ts) < 40_000, total / len(ts)

        # between two frames: the one before; the bare JPEG with its header
        mid = (ts[3] + ts[4]) / 2
        assert unpack(c.get(f"/api/runs/{rid}/frames/{mid}").content)[0]["t_s"] == ts[3]
        assert unpack(c.get(f"/api/runs/{rid}/frames/1e9").content)[0]["t_s"] == ts[-1]
        r = c.get(f"/api/runs/{rid}/frames/{ts[2]!r}?format=jpeg")
        assert r.status_code == 200 and r.headers["content-type"] == "image/jpeg" and r.content[:2] == b"\xff\xd8"
        assert json.loads(r.headers["x-frame-header"])["frame_id"] == ids[2]
        # errors: unknown run, none recorded by then, bad time or format (naming the field)
        assert c.get("/api/runs/nope/frames").status_code == 404
        assert c.get("/api/runs/nope/frames/1.0").status_code == 404
        if ts[0] > 0:
            r = c.get(f"/api/runs/{rid}/frames/{ts[0] / 2}")
            assert r.status_code == 404 and "at or before" in r.json()["detail"], r.text
        for bad, field in (("abc", "t_s"), ("-1", "t_s"), ("nan", "t_s"), ("inf", "t_s"), ("1.0?format=png", "format")):
            r = c.get(f"/api/runs/{rid}/frames/{bad}")
            assert r.status_code == 422, (bad, r.text)
            assert [d["field"] for d in r.json()["detail"]] == [field], (bad, r.text)


def test_nothing_is_recorded_or_rendered_without_a_client_when_the_record_is_off(tmp_path: Path) -> None:
    with TestClient(_app(tmp_path, 0.0)) as c:
        rid = _start(c)
        wait_for(lambda: _mission_t(c) > 8, 30, 0.05)
        _end(c, rid)
        st = c.get("/api/video").json()
        assert st["record_fps"] == 0.0 and st["frames_recorded"] == 0 and st["frames_rendered"] == 0, st
        index = c.get(f"/api/runs/{rid}/frames").json()
        assert index["count"] == 0 and index["t_s"] == [] and index["bytes_total"] == 0
        r = c.get(f"/api/runs/{rid}/frames/5")
        assert r.status_code == 404 and "no camera frames were recorded" in r.json()["detail"]


class _Now:
    """A writer that writes at once (the recorder on a store, without the writer's thread)."""

    def submit(self, fn: Any, *args: Any) -> None:
        fn(*args)


def test_recorded_frames_are_bounded_and_deleted_with_their_run(tmp_path: Path) -> None:
    store = Store(tmp_path)
    try:
        rid, other = store.create_run("m", 1, None), store.create_run("m", 2, None)
        rec = FrameRecorder(FPS, _Now(), store, max_frames=20)  # type: ignore[arg-type]
        img = np.zeros((720, 1280, 3), np.uint8)
        for k in range(600):  # 60 s of ticks
            t = k * TICK_S
            if rec.due(rid, t):
                rec.put(rid, {"frame_id": k, "t_s": t, "boxes": None}, img)
        ts = [t for t, _, _ in store.frame_index(rid)]
        assert 10 <= len(ts) <= 20 and rec.period_s > 1.0 / FPS, (len(ts), rec.period_s)
        assert ts[0] == 0.0 and ts[-1] >= 60 - rec.period_s - TICK_S  # thinned: the first and the newest kept
        assert ts == sorted(ts) and min(_gaps(ts)) >= 1.0 / FPS - 1e-9
        header, jpeg = store.frame_at(rid, ts[-1]) or ({}, b"")
        assert header["recorded"] is True and (header["width"], header["height"]) == (RECORD_WIDTH_PX, 360)
        assert cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR).shape == (360, RECORD_WIDTH_PX, 3)
        # a new run starts its own grid and count
        assert rec.due(other, 0.0) and rec.period_s == 1.0 / FPS
        rec.put(other, {"frame_id": 1, "t_s": 0.0, "boxes": None}, img)
        store.add_state(rid, 1.0, {"t_s": 1.0})
        store.add_events(rid, 0, [{"t_s": 1.0, "kind": "k", "reason": "r"}])
        assert store.delete_run(rid) is True
        assert store.get_run(rid) is None and store.frame_count(rid) == 0 and store.state_count(rid) == 0
        assert store.events(rid) == [] and store.frame_index(rid) == []
        assert store.frame_count(other) == 1 and store.get_run(other) is not None  # the other run untouched
        assert store.delete_run(rid) is False
    finally:
        store.close()


# ------------------------------------------------------------------ the video link
class FakeStream:
    """A 1280x720 stream whose frame k (time k / 30 s) is filled with the grey level k % 250."""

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
        return k, k / 30.0, np.full((720, 1280, 3), k % 250, np.uint8), k


class FakeTap:
    """A detector two frames behind the stream, whose box's ``u`` names its frame (k / 1000)."""

    def __init__(self, stream: FakeStream) -> None:
        self.stream = stream

    def source(self) -> FakeStream:
        return self.stream

    def detections(self) -> tuple[float, tuple[Detection, ...]]:
        k = max(1, self.stream.frames - 2)
        return k / 30.0, (Detection(Identity.TARGET, 0.9, k / 1000.0, 0.0, 0.05),)

    def detector_running(self) -> bool:
        return True

    def hfov_rad_at(self, t_s: float) -> float | None:
        return math.radians(20.0)


async def _record_video(store: Store, rid: str, run_on: threading.Event, seconds: float) -> CameraFeed:
    stream = FakeStream()
    recorder = FrameRecorder(FPS, _Now(), store)  # type: ignore[arg-type]
    feed = CameraFeed(10.0, video=FakeTap(stream), get_mode=lambda: "SEARCH", recorder=recorder,
                      get_run_id=lambda: rid if run_on.is_set() else None)
    feed.start()
    stop = threading.Event()

    def camera() -> None:
        while not stop.is_set():
            stream.push()
            time.sleep(1 / 30)

    pusher = threading.Thread(target=camera, daemon=True)
    pusher.start()
    try:
        await asyncio.sleep(seconds)
    finally:
        stop.set()
        await feed.stop()
        pusher.join(2.0)
    return feed


def test_the_video_links_frames_are_recorded_without_a_client_while_a_run_is_active(tmp_path: Path) -> None:
    store = Store(tmp_path)
    try:
        rid = store.create_run("m", 1, None)
        run_on = threading.Event()
        feed = asyncio.run(_record_video(store, rid, run_on, 1.0))  # no run active: nothing recorded
        assert store.frame_count(rid) == 0 and feed.status()["frames_recorded"] == 0
        run_on.set()
        feed = asyncio.run(_record_video(store, rid, run_on, 3.0))
        assert not feed.clients and feed.frames_sent == 0
        index = store.frame_index(rid)
        assert len(index) >= 4, index
        ts = [t for t, _, _ in index]
        assert min(_gaps(ts)) >= 1.0 / FPS - 1e-9 and max(_gaps(ts)) <= 1.0 / FPS + 0.2, ts
        for t, _, _ in index:
            header, jpeg = store.frame_at(rid, t) or ({}, b"")
            k = round(t * 30.0)
            img = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_GRAYSCALE)
            assert img.shape == (360, RECORD_WIDTH_PX) and abs(float(img.mean()) - k % 250) < 3  # frame k's image
            assert header["source"] == "video" and header["run_id"] == rid and header["recorded"] is True
            assert header["boxes"] == [{"identity": "target", "confidence": 0.9, "u": k / 1000.0, "v": 0.0,
                                        "width": 0.05}]  # with frame k's boxes
    finally:
        store.close()


def test_the_record_setting() -> None:
    assert Settings().record_video_fps == 2.0
    assert Settings.from_env({"AUSLUN_RECORD_VIDEO_FPS": "0"}).record_video_fps == 0.0
    assert Settings.from_env({}, record_video_fps=5.0).record_video_fps == 5.0
    for bad in (-1.0, 10.5, math.nan):
        with pytest.raises(SettingsError, match="record_video_fps"):
            Settings(record_video_fps=bad)
    with pytest.raises(SettingsError, match="AUSLUN_RECORD_VIDEO_FPS"):
        Settings.from_env({"AUSLUN_RECORD_VIDEO_FPS": "two"})
    with pytest.raises(ValueError, match="fps"):
        FrameRecorder(0.0, _Now(), None)  # type: ignore[arg-type]

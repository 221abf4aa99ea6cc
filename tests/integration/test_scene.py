"""The viser scene: the frustum conversion against hand values and the camera model, bounded
scene nodes over a long run, the control panel's callbacks, and the /viser/ proxy (HTTP and
websocket) through a real uvicorn server on loopback."""

from __future__ import annotations

import asyncio
import math
import socket
import threading
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest
import uvicorn
import viser
from fastapi import FastAPI
from viser.transforms import SO3
from websockets.exceptions import ConnectionClosed, InvalidStatus
from websockets.sync.client import connect as ws_connect
from websockets.typing import Subprotocol

from auslun_core.camera import image_ray_ground_hits, vfov_from_hfov
from auslun_core.mission import load_mission
from auslun_core.planning.rings import RingPlanner
from gcs_server import viser_proxy
from gcs_server.runtime import Runtime
from gcs_server.scene import MissionScene, follow_runtime, frustum_pose
from gcs_server.settings import Settings
from gcs_server.store import Store


def axes(wxyz: Sequence[float]) -> np.ndarray:
    """Columns: the OpenCV camera's +x (right), +y (down), +z (forward) in local ENU."""
    return SO3(np.asarray(wxyz)).as_matrix()


# ------------------------------------------------------------------------------ frustum_pose
@pytest.mark.parametrize(("pitch", "yaw", "body", "forward"), [
    (0.0, 0.0, 0.0, (1, 0, 0)),
    (90.0, 0.0, 0.0, (0, 0, -1)),
    (0.0, 90.0, 0.0, (0, 1, 0)),
    (0.0, 0.0, 90.0, (0, 1, 0)),
    (0.0, 90.0, 90.0, (-1, 0, 0)),
    (30.0, 45.0, 0.0, (math.cos(math.radians(30)) * math.sqrt(0.5), math.cos(math.radians(30)) * math.sqrt(0.5),
                       -0.5)),
])
def test_frustum_forward_axis(pitch: float, yaw: float, body: float, forward: Sequence[float]) -> None:
    wxyz, _ = frustum_pose(pitch, yaw, 20.0, 16 / 9, body_yaw_deg=body)
    assert abs(np.linalg.norm(wxyz) - 1.0) < 1e-12
    np.testing.assert_allclose(axes(wxyz)[:, 2], forward, atol=1e-12)


def test_frustum_image_axes_level_camera() -> None:
    R = axes(frustum_pose(0.0, 0.0, 20.0, 16 / 9)[0])
    np.testing.assert_allclose(R[:, 0], (0, -1, 0), atol=1e-12)  # image right = east camera's right = south
    np.testing.assert_allclose(R[:, 1], (0, 0, -1), atol=1e-12)  # image down = world down


def test_frustum_vertical_fov() -> None:
    _, v = frustum_pose(10.0, 0.0, 60.0, 16 / 9)
    assert v == pytest.approx(2 * math.atan(math.tan(math.radians(30)) * 9 / 16), rel=1e-12)
    assert frustum_pose(10.0, 0.0, 60.0, 1.0)[1] == pytest.approx(math.radians(60), rel=1e-12)
    assert frustum_pose(10.0, 0.0, 7.5, 4 / 3)[1] == pytest.approx(vfov_from_hfov(math.radians(7.5), 4 / 3))


def test_frustum_corners_hit_the_camera_model_footprint() -> None:
    """The frustum's corner rays meet the water where the camera model says the image corners do."""
    pitch, yaw, hfov, aspect, h = 25.0, -30.0, 40.0, 16 / 9, 7.5
    wxyz, vfov = frustum_pose(pitch, yaw, hfov, aspect)
    R = axes(wxyz)
    th, tv = math.tan(math.radians(hfov) / 2), math.tan(vfov / 2)
    hits = image_ray_ground_hits(math.radians(pitch), math.radians(yaw), math.radians(hfov), aspect_ratio=aspect,
                                 altitude_m=h)
    for (u, v), hit in zip([(-1, -1), (1, -1), (1, 1), (-1, 1)], hits[:4], strict=True):
        d = R @ np.array([u * th, v * tv, 1.0])  # OpenCV: x right, y down
        assert hit is not None and d[2] < 0
        np.testing.assert_allclose(d[:2] * h / -d[2], hit, atol=1e-9)


# ------------------------------------------------------------------------------ the scene
def moving_state(i: int, run_id: str = "r1") -> dict[str, Any]:
    """A run's i-th state: the target seen from i = 100 (out of view, predicted, in every third
    stretch of 50), the USV from i = 300, an intercept point in 60 of every 100 states from then."""
    nav = None if i < 300 else {"heading_deg": 10.0, "heading_sigma_deg": 1.0, "distance_m": 300.0,
                                "intercept_xy_m": [420.0, 60.0 + 0.01 * i] if i % 100 < 60 else None,
                                "time_to_go_s": 100.0 - 0.1 * (i - 300) if i % 100 < 60 else None,
                                "intercept_sigma_m": 4.0 + i % 7 if i % 100 < 60 else None}
    return {"type": "state", "status": "running", "run_id": run_id, "t_s": 0.1 * i,
            "mode": "SEARCH" if i < 500 else "GUIDE", "plan_progress": min(1.0, i / 800),
            "pod": {"pitch_deg": 3.0 + math.sin(i / 40), "yaw_deg": 40 * math.sin(i / 150), "hfov_deg": 5 + i % 30},
            "uav": {"x_m": 0.0, "y_m": 0.0, "z_m": 7.5},
            "target": None if i < 100 else {"x_m": 400.0 + 0.01 * i, "y_m": 50.0, "ellipse_m": [6.0, 2.0],
                                             "ellipse_angle_deg": i % 180, "predicted": (i // 50) % 3 == 2,
                                             "moving_probability": 0.5 + 0.5 * math.sin(i / 90)},
            "usv": None if i < 300 else {"x_m": 0.5 * (i - 300), "y_m": 0.1 * i, "ellipse_m": [3.0, 1.0],
                                          "ellipse_angle_deg": 20.0, "moving_probability": None},
            "usv_target_distance_m": 123.0 if i >= 300 else None, "navigation": nav, "events": []}


@pytest.fixture
def scene() -> Iterator[MissionScene]:
    s = MissionScene(0, max_rate_hz=None, track_points=200)
    s.start()
    try:
        yield s
    finally:
        s.stop()


def node(s: MissionScene, name: str) -> Any:
    """A scene node's handle (None if there is none)."""
    assert s.server is not None
    return s.server.scene.get_handle_by_name(name)


def server_of(s: MissionScene) -> Any:
    assert s.server is not None
    return s.server


def case(name: str) -> tuple[dict[str, Any], dict[str, Any]]:
    m = load_mission(name)
    return m.to_dict(), RingPlanner().plan(m).to_dict()


def test_scene_nodes_do_not_grow(scene: MissionScene) -> None:
    assert isinstance(scene.port, int) and scene.port > 0
    scene.set_mission(*case("corridor"))
    buf = server_of(scene)._websock_server._broadcast_buffer  # viser's persistent (replayed) messages
    for i in range(5):
        scene.update(moving_state(i))
    nodes, messages = scene.node_count, len(buf.message_from_id)
    t0 = time.perf_counter()
    for i in range(5, 1000):
        scene.update(moving_state(i))
        if i in (300, 600, 999):
            assert scene.node_count == nodes
        if i == 600:  # every live property has been set by now (target predicted and not, intercept or not)
            messages_600 = len(buf.message_from_id)
    per_update_s = (time.perf_counter() - t0) / 995
    # a figure, not a limit (timing on a shared 2-core machine is no test): `auslun bench serve` measures
    print(f"\nscene update: {1e3 * per_update_s:.2f} ms each (995 updates)")
    # updates replace, they do not pile up: one kept message per live property set
    assert len(buf.message_from_id) == messages_600 <= messages + 30
    track = node(scene, "/live/usv_track")
    assert 2 <= len(track.points) + 1 <= 200
    st = moving_state(999)
    wxyz, vfov = frustum_pose(st["pod"]["pitch_deg"], st["pod"]["yaw_deg"], st["pod"]["hfov_deg"], 16 / 9)
    pod = node(scene, "/live/pod")
    assert pod.visible and pod.fov == pytest.approx(vfov)
    np.testing.assert_allclose(pod.wxyz, wxyz, atol=1e-9)
    cov = node(scene, "/live/usv_cov")
    assert tuple(cov.scale) == pytest.approx((3.0, 1.0, 1.0))
    # another mission (more rings) and back: the plan nodes are replaced, not accumulated
    scene.set_mission(*case("bay"))
    assert node(scene, "/plan/ring_1") is not None
    scene.set_mission(*case("corridor"))
    assert scene.node_count == nodes and node(scene, "/plan/ring_1") is None


def test_scene_throttles_but_passes_mode_changes() -> None:
    s = MissionScene(0, max_rate_hz=1.0)
    s.start()
    try:
        s.update(moving_state(0))
        pod = node(s, "/live/pod")
        fov0 = pod.fov
        s.update(moving_state(7))  # same mode, too soon: skipped
        assert pod.fov == fov0
        s.update(moving_state(507))  # mode change: applied at once
        assert pod.fov != fov0 and "GUIDE" in s.panel.mode_text
    finally:
        s.stop()


def test_the_panel_has_no_control() -> None:
    """The console is the one control surface: the scene's GUI is text only (no button, field or slider)."""
    s = MissionScene(0)
    s.start()
    try:
        kinds = {type(h).__name__ for h in s.panel.gui.values()}
        assert kinds and kinds <= {"GuiMarkdownHandle", "GuiHtmlHandle"}, kinds
        assert not hasattr(s, "trigger") and not hasattr(s.panel, "trigger")
    finally:
        s.stop()


def test_runtime_wiring(tmp_path: Path) -> None:
    """follow_runtime: a run started through the runtime (as the console's REST call does) is drawn."""
    async def main() -> None:
        store = Store(tmp_path)
        runtime = Runtime(store, Settings(data_dir=tmp_path, speed=20.0))
        s = MissionScene(0, max_rate_hz=None)
        s.start()
        runtime.on_state = follow_runtime(s, runtime)
        try:
            body, _ = case("corridor")
            mid = store.create_mission("corridor", body)["id"]
            await runtime.start(mid, body, 1, None)
            t0 = time.monotonic()
            while s.run_id is None and time.monotonic() - t0 < 10:
                await asyncio.sleep(0.01)
            assert s.run_id == runtime.run_id
            assert node(s, "/plan/sweeps") is not None
            runtime.abort(runtime.run_id)
            t0 = time.monotonic()
            while runtime.active and time.monotonic() - t0 < 10:
                await asyncio.sleep(0.01)
            assert not runtime.active and s.run_id is not None
        finally:
            await runtime.shutdown()  # drains the store writer
            s.stop()
        assert (store.get_run(s.run_id) or {}).get("status") == "aborted"
        store.close()

    asyncio.run(main())


# ------------------------------------------------------------------------------ the proxy
class Served:
    """A FastAPI app under uvicorn on a free loopback port, in a background thread."""

    def __init__(self, app: FastAPI) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.sock.bind(("127.0.0.1", 0))
        self.port = self.sock.getsockname()[1]
        config = uvicorn.Config(app, log_level="warning", lifespan="off", timeout_graceful_shutdown=2)
        self.server = uvicorn.Server(config)
        self.thread = threading.Thread(target=self.server.run, kwargs={"sockets": [self.sock]}, daemon=True)

    def __enter__(self) -> Served:
        self.thread.start()
        t0 = time.monotonic()
        while not self.server.started:
            assert time.monotonic() - t0 < 10 and self.thread.is_alive(), "uvicorn did not start"
            time.sleep(0.01)
        return self

    def __exit__(self, *exc: object) -> None:
        self.server.should_exit = True
        self.thread.join(10)
        self.sock.close()


@pytest.fixture
def proxied(scene: MissionScene) -> Iterator[Served]:
    scene.set_mission(*case("corridor"))
    app = FastAPI()
    app.include_router(viser_proxy.router)
    app.state.scene = scene
    with Served(app) as srv:
        yield srv


def test_proxy_http(proxied: Served) -> None:
    base = f"http://127.0.0.1:{proxied.port}"
    with httpx.Client(base_url=base, timeout=10) as c:
        r = c.get("/viser/")
        assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
        assert "<title>Viser</title>" in r.text and r.headers.get("content-encoding") == "gzip"
        plain = c.get("/viser/", headers={"accept-encoding": "identity"})
        assert plain.status_code == 200 and plain.text == r.text
        redirect = c.get("/viser", follow_redirects=False)
        assert redirect.status_code == 307 and redirect.headers["location"] == "/viser/"
        assert c.get("/viser/no-such-file.js").status_code == 404


def test_proxy_websocket(proxied: Served) -> None:
    url = f"ws://127.0.0.1:{proxied.port}/viser"  # what the client opens from http://host/viser/
    proto = Subprotocol(f"viser-v{viser.__version__}")
    with ws_connect(url, subprotocols=[proto], open_timeout=5, max_size=None) as ws:
        assert ws.subprotocol == proto
        first = ws.recv(timeout=5)
        assert isinstance(first, bytes) and len(first) > 0
    # viser refuses a client of another version; the proxy passes its close code on
    old = [Subprotocol("viser-v0.0.0")]
    with ws_connect(url, subprotocols=old, open_timeout=5) as ws, pytest.raises(ConnectionClosed) as e:
        ws.recv(timeout=5)
    assert e.value.rcvd is not None and e.value.rcvd.code == 1002


def test_proxy_without_scene() -> None:
    app = FastAPI()
    app.include_router(viser_proxy.router)
    with Served(app) as srv:
        with httpx.Client(timeout=5) as c:
            assert c.get(f"http://127.0.0.1:{srv.port}/viser/").status_code == 503
        with pytest.raises(InvalidStatus) as e:  # closed before the handshake: HTTP 403
            ws_connect(f"ws://127.0.0.1:{srv.port}/viser", open_timeout=5)
        assert e.value.response.status_code == 403

"""The FastAPI application: ``create_app(settings)`` builds everything (no import-time state).

Routes: ``/api/...`` (REST, OpenAPI at ``/docs`` and ``/openapi.json``), ``/ws/state`` (live
state), ``/ws/video`` (the pod's image and its detection boxes), ``/viser/`` (the 3D scene), ``/``
(the operator console from ``web/``: ``index.html``, ``style.css`` and the stylesheets under
``css/``, the entry module ``app.js`` and its ES modules under ``js/``).  Control endpoints need the bearer token
kept in ``<data dir>/token`` (mode 0600, generated at first start); read-only endpoints and
the state stream are open, which is why the server binds to loopback by default.
"""

from __future__ import annotations

import logging
import os
import secrets
import sqlite3
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from fastapi.staticfiles import StaticFiles
from starlette.exceptions import HTTPException as StarletteHTTPException

from auslun_core import __version__
from gcs_server import viser_proxy
from gcs_server.api import base_layer, config, health, missions, operator, plan, replay, runs, templates, video_view, ws
from gcs_server.api import vehicle as vehicle_api
from gcs_server.camera_feed import CameraFeed, video_tap
from gcs_server.runtime import Runtime
from gcs_server.scene import MissionScene, follow_runtime
from gcs_server.settings import Settings
from gcs_server.store import Store
from gcs_server.vehicle import VehicleLink

log = logging.getLogger(__name__)

WEB_DIR = Path(__file__).resolve().parent.parent / "web"
CONSOLE_FILES = frozenset({"", ".", "index.html", "app.js", "style.css"})
JS_MEDIA_TYPE = "text/javascript; charset=utf-8"


def is_console_file(path: str) -> bool:
    """The console's own files (the page, its styles, its ES modules) and the vendored libraries."""
    p = path.strip("/")
    is_module = p.startswith("js/") and p.endswith(".js") and "/" not in p[3:]
    is_style = p.startswith("css/") and p.endswith(".css") and "/" not in p[4:]
    return p in CONSOLE_FILES or is_module or is_style or p.startswith("vendor/")


class ConsoleFiles(StaticFiles):
    """The console's own files and the vendored libraries; nothing else of ``web/``
    (node_modules, package files, make rules) is served.  Scripts go out as JavaScript whatever
    the host's MIME table says (browsers refuse an ES module of another type)."""

    async def get_response(self, path: str, scope: Any) -> Any:
        if not is_console_file(path):
            raise StarletteHTTPException(status_code=404)
        response = await super().get_response(path, scope)
        if path.endswith(".js") and response.status_code == 200:
            response.headers["content-type"] = JS_MEDIA_TYPE
        return response


def load_or_create_token(data_dir: Path) -> tuple[str, bool]:
    """The operator token; created (0600) at first start.  Returns (token, created)."""
    path = data_dir / "token"
    if path.exists():
        return path.read_text().strip(), False
    data_dir.mkdir(parents=True, exist_ok=True)
    token = secrets.token_urlsafe(24)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as fh:
        fh.write(token + "\n")
    return token, True


@asynccontextmanager
async def lifespan(app: FastAPI) -> AsyncIterator[None]:
    """The services of a running server (store, runtime, state stream, camera feed, scene, vehicle link),
    started with the app and closed in reverse order when it stops."""
    settings: Settings = app.state.settings
    store = Store(settings.data_dir)
    if store.interrupted:
        log.warning("%d run(s) were active when the server stopped: marked interrupted", store.interrupted)
    vehicle = (VehicleLink(settings.mavlink, settings.video, settings.lens, mavlink_ids=settings.mavlink_ids())
               if settings.link == "mavlink" else None)
    runtime = Runtime(store, settings, vehicle=vehicle)
    broadcaster = ws.Broadcaster(lambda: runtime.state, settings.state_rate_hz, runtime.take_recent_events)
    tap = video_tap(vehicle)
    no_image = ("no video stream: the server was started without --video (the camera's onboard detections "
                "are used)") if settings.link == "mavlink" and tap is None else None
    camera_feed = CameraFeed(settings.video_view_fps, video=tap, get_mode=lambda: runtime.state.get("mode"),
                             render_scale=settings.video_view_scale, unavailable=no_image)
    scene: MissionScene | None = None
    if settings.scene:
        scene = MissionScene(settings.viser_port, max_rate_hz=settings.state_rate_hz)
        scene.start()
    follow = follow_runtime(scene, runtime) if scene is not None else None

    def on_state(state: dict[str, Any]) -> None:
        broadcaster.notify()
        camera_feed.on_tick(runtime.simulator, runtime.run_id)
        if follow is not None:
            follow(state)

    runtime.on_state = on_state
    app.state.store, app.state.runtime, app.state.broadcaster = store, runtime, broadcaster
    app.state.scene = scene
    app.state.vehicle = vehicle
    app.state.camera_feed = camera_feed
    broadcaster.start()
    camera_feed.start()
    try:
        yield
    finally:
        await camera_feed.stop()
        await broadcaster.stop()
        await runtime.shutdown()
        if scene is not None:
            scene.stop()
        if vehicle is not None:
            vehicle.close()
        store.close()


async def validation_error(_: Request, exc: Exception) -> JSONResponse:
    """422 with each field and reason spelled out (the console shows them)."""
    assert isinstance(exc, RequestValidationError)
    detail = []
    for e in exc.errors():
        loc = [str(p) for p in e.get("loc", ())]
        field = ".".join(p for p in loc if p not in ("body", "query", "path"))
        detail.append({"loc": loc, "msg": f"{field or 'body'}: {e.get('msg')}", "type": e.get("type"),
                       "field": field or "body", "reason": e.get("msg")})
    return JSONResponse({"detail": detail}, status_code=422)


async def storage_error(_: Request, exc: Exception) -> JSONResponse:
    """503 when the store cannot do what a route asked (a full disk, ...): counted and logged by
    the store's health, which ``/api/health`` shows."""
    return JSONResponse({"detail": f"storage: {exc} (see /api/health)"}, status_code=503)


def create_app(settings: Settings | None = None) -> FastAPI:
    """The application for ``settings`` (default: from the environment); the services start
    with its lifespan."""
    settings = settings or Settings.from_env()
    token, created = load_or_create_token(settings.data_dir)
    app = FastAPI(title="AUSLUN ground-control station", version=__version__, lifespan=lifespan,
                  description="Pod-search planning, localization, guidance and recovery for a fixed-hover UAV. "
                              "Degrees and metres at this edge; control endpoints need the bearer token.")
    app.state.settings = settings
    app.state.token = token
    app.state.token_created = created
    app.add_exception_handler(RequestValidationError, validation_error)
    app.add_exception_handler(sqlite3.Error, storage_error)
    for router in (health.router, config.router, plan.router, missions.router, templates.router, runs.router,
                   replay.router, vehicle_api.router, ws.router, video_view.router, operator.router, base_layer.router):
        app.include_router(router)
    app.include_router(viser_proxy.router)  # before the "/" mount, which would shadow /viser/
    if WEB_DIR.is_dir():
        app.mount("/", ConsoleFiles(directory=WEB_DIR, html=True), name="web")
    return app

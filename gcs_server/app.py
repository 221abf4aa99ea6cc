"""The FastAPI application: ``create_app(settings)`` builds everything (no import-time state).

Routes: ``/api/...`` (REST, OpenAPI at ``/docs`` and ``/openapi.json``), ``/ws/state`` (live
state), ``/ws/video`` (the pod's image and its detection boxes), ``/viser/`` (the 3D scene), ``/``
(the operator console from ``web/``: ``index.html``, ``style.css`` and the stylesheets under
``css/``, the entry module ``app.js`` and its ES modules under ``js/``).  Control endpoints need the
operator's bearer token kept in ``<data dir>/token``; the viewer's token (``<data dir>/viewer-token``)
reads and watches only (both mode 0600, generated at first start, :mod:`gcs_server.tokens`).  On
loopback the reads, the streams and the 3D scene are open; off loopback each needs a token
(:mod:`gcs_server.access`, the middleware in front of every route).
"""

from __future__ import annotations

import logging
import sqlite3
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exception_handlers import http_exception_handler
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response
from fastapi.staticfiles import StaticFiles
from starlette.exceptions import HTTPException as StarletteHTTPException

from auslun_core import __version__
from auslun_core.drivers.mavlink import MavlinkSigning
from gcs_server import viser_proxy
from gcs_server.access import AccessControl, AuditLog
from gcs_server.api import (
    base_layer,
    config,
    health,
    missions,
    operator,
    plan,
    records,
    replay,
    runs,
    session,
    templates,
    video_view,
    ws,
)
from gcs_server.api import vehicle as vehicle_api
from gcs_server.camera_feed import CameraFeed, FrameRecorder, video_tap
from gcs_server.openapi import allowed_methods, build_openapi
from gcs_server.runtime import Runtime
from gcs_server.scene import MissionScene, follow_runtime
from gcs_server.settings import Settings, SettingsError
from gcs_server.store import Store
from gcs_server.tokens import TokenStore, load_or_create_tokens
from gcs_server.vehicle import VehicleLink

log = logging.getLogger(__name__)

WEB_DIR = Path(__file__).resolve().parent.parent / "web"
CONSOLE_FILES = frozenset({"", ".", "index.html", "app.js", "style.css"})
JS_MEDIA_TYPE = "text/javascript; charset=utf-8"
#: in the data directory: the bound our MAVLink signing timestamps stay below (survives restarts)
SIGNING_TIMESTAMP_FILE = "mavlink_signing_timestamp"
#: in the data directory: the record of control requests and refusals (:class:`gcs_server.access.AuditLog`)
AUDIT_FILE = "audit.jsonl"


def is_console_file(path: str) -> bool:
    """The console's own files (the page, its styles, its ES modules) and the vendored libraries."""
    p = path.strip("/")
    is_module = p.startswith("js/") and p.endswith(".js") and "/" not in p[3:]
    is_style = p.startswith("css/") and p.endswith(".css") and "/" not in p[4:]
    return p in CONSOLE_FILES or is_module or is_style or p.startswith("vendor/")


class ConsoleFiles(StaticFiles):
    """The console's own files and the vendored libraries; nothing else of ``web/``
    (node_modules, package files, make rules) is served.  Scripts go out as JavaScript whatever
    the host's MIME table says (browsers refuse an ES module of another type).

    Mounted at ``/``, it receives every request no route matched, including a route's path with
    a method the route does not take: that is a 405 with ``Allow`` (an ``OPTIONS`` a 204 with
    it), not a 404."""

    async def get_response(self, path: str, scope: Any) -> Any:
        if not is_console_file(path):
            allowed = allowed_methods(scope.get("app"), scope)
            if allowed:
                allow = ", ".join(sorted(allowed))
                if scope["method"] == "OPTIONS":
                    return Response(status_code=204, headers={"Allow": allow})
                raise StarletteHTTPException(status_code=405, headers={"Allow": allow})
            raise StarletteHTTPException(status_code=404)
        response = await super().get_response(path, scope)
        if path.endswith(".js") and response.status_code == 200:
            response.headers["content-type"] = JS_MEDIA_TYPE
        return response


def mavlink_signing(settings: Settings) -> MavlinkSigning | None:
    """The link's signing with ``--mavlink-key`` (None without): the bound on our signing
    timestamps is kept in the data directory, so they never repeat across restarts."""
    key = settings.signing_key()
    if key is None:
        return None
    return MavlinkSigning(key, timestamp_file=settings.data_dir / SIGNING_TIMESTAMP_FILE)


@asynccontextmanager
async def lifespan(app: FastAPI) -> AsyncIterator[None]:
    """The services of a running server (store, runtime, state stream, camera feed, scene, vehicle link),
    started with the app and closed in reverse order when it stops."""
    settings: Settings = app.state.settings
    store = Store(settings.data_dir)
    if store.interrupted:
        log.warning("%d run(s) were active when the server stopped: marked interrupted", store.interrupted)
    vehicle = (VehicleLink(settings.mavlink, settings.video, settings.lens, mavlink_ids=settings.mavlink_ids(),
                           signing=mavlink_signing(settings))
               if settings.link == "mavlink" else None)
    runtime = Runtime(store, settings, vehicle=vehicle)
    broadcaster = ws.Broadcaster(lambda: runtime.state, settings.state_rate_hz, runtime.take_recent_events)
    tap = video_tap(vehicle)
    no_image = ("no video stream: the server was started without --video (the camera's onboard detections "
                "are used)") if settings.link == "mavlink" and tap is None else None
    has_image = settings.link == "sim" or tap is not None
    recorder = (FrameRecorder(settings.record_video_fps, runtime.writer, store,
                              speed=settings.speed if settings.link == "sim" else 1.0)
                if settings.record_video_fps > 0 and has_image else None)
    camera_feed = CameraFeed(settings.video_view_fps, video=tap, get_mode=lambda: runtime.state.get("mode"),
                             render_scale=settings.video_view_scale, unavailable=no_image, recorder=recorder,
                             get_run_id=lambda: runtime.run_id if runtime.active else None)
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


async def http_error(request: Request, exc: Exception) -> Response:
    """HTTP errors as FastAPI answers them, except the 400 of a body that cannot be parsed
    (malformed multipart data, raised by Starlette and FastAPI before a route runs): that is bad
    input like any other, a 422 naming ``body`` with the reason."""
    assert isinstance(exc, StarletteHTTPException)
    if exc.status_code == 400:
        reason = str(exc.detail)
        return JSONResponse({"detail": [{"loc": ["body"], "msg": f"body: {reason}", "type": "value_error",
                                         "field": "body", "reason": reason}]}, status_code=422)
    return await http_exception_handler(request, exc)


async def storage_error(_: Request, exc: Exception) -> JSONResponse:
    """503 when the store cannot do what a route asked (a full disk, ...): counted and logged by
    the store's health, which ``/api/health`` shows."""
    return JSONResponse({"detail": f"storage: {exc} (see /api/health)"}, status_code=503)


def create_app(settings: Settings | None = None) -> FastAPI:
    """The application for ``settings`` (default: from the environment); the services start
    with its lifespan."""
    settings = settings or Settings.from_env()
    try:
        tokens, created = load_or_create_tokens(settings.data_dir)
    except ValueError as exc:
        raise SettingsError(f"data_dir: {exc}") from exc
    app = FastAPI(title="AUSLUN ground-control station", version=__version__, lifespan=lifespan,
                  description="Pod-search planning, localization, guidance and recovery for a fixed-hover UAV. "
                              "Degrees and metres at this edge; control endpoints need the operator's bearer "
                              "token, and off loopback every read needs the operator's or the viewer's.")
    app.state.settings = settings
    #: the roles' current tokens (files read again when they change: ``auslun token rotate``)
    app.state.tokens = TokenStore(settings.data_dir)
    #: the tokens as they were at the start (``app.state.tokens`` has the current ones)
    app.state.token, app.state.viewer_token = tokens["operator"], tokens["viewer"]
    app.state.tokens_created = created  # the roles whose token was made now
    app.state.token_created = "operator" in created
    app.add_exception_handler(RequestValidationError, validation_error)
    app.add_exception_handler(StarletteHTTPException, http_error)
    app.add_exception_handler(sqlite3.Error, storage_error)
    for router in (health.router, config.router, plan.router, missions.router, templates.router, runs.router,
                   records.router, replay.router, vehicle_api.router, ws.router, video_view.router, operator.router,
                   base_layer.router, session.router):
        app.include_router(router)
    app.include_router(viser_proxy.router)  # before the "/" mount, which would shadow /viser/
    if WEB_DIR.is_dir():
        app.mount("/", ConsoleFiles(directory=WEB_DIR, html=True), name="web")
    app.add_middleware(AccessControl, settings=settings, tokens=app.state.tokens, is_public=is_console_file,
                       audit=AuditLog(settings.data_dir / AUDIT_FILE))
    app.openapi = lambda: build_openapi(app)  # type: ignore[method-assign]
    return app

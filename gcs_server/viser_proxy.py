"""``/viser/``: the viser client and its websocket, proxied to the scene's loopback viser server,
so the operator needs only the FastAPI port.

The viser client is one self-contained ``index.html`` (scripts, styles and images inlined), so
the HTTP side is a plain GET pass-through (gzip kept as viser sends it, nothing rewritten).
The client opens its websocket on the page's own URL without the query and the trailing slash:
``/viser/`` connects to ``ws://<host>/viser`` (``/viser/index.html`` to ``/viser/index.html``);
viser's server ignores the websocket path, so every ``/viser...`` websocket goes to its root.
The ``viser-v<version>`` subprotocol is negotiated upstream and passed back to the browser.

Access rules as for ``/ws/state`` (:mod:`gcs_server.access`, in front of every route): the scene
is a read-only view (its panel has no control), open on loopback to pages of this origin, and
off loopback to the operator's or the viewer's token.
The upstream port is the started scene's (``app.state.scene.port``); 503 without a scene.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging

import httpx
from fastapi import APIRouter, HTTPException, Request, WebSocket, status
from fastapi.responses import RedirectResponse, Response
from starlette.websockets import WebSocketDisconnect
from websockets.asyncio.client import ClientConnection, connect
from websockets.exceptions import ConnectionClosed, InvalidHandshake
from websockets.typing import Subprotocol

log = logging.getLogger(__name__)

router = APIRouter(tags=["scene"])

UPSTREAM_HOST = "127.0.0.1"
_PASS_HEADERS = ("content-type", "content-encoding", "cache-control", "last-modified", "etag")


def _upstream_port(app: object) -> int | None:
    scene = getattr(getattr(app, "state", None), "scene", None)
    port = getattr(scene, "port", None)
    return port if isinstance(port, int) else None


@router.get("/viser", include_in_schema=False)
async def viser_redirect(request: Request) -> RedirectResponse:
    """The client derives its websocket URL from the page URL: serve it under ``/viser/``."""
    query = f"?{request.url.query}" if request.url.query else ""
    return RedirectResponse(f"{request.url.path}/{query}", status_code=status.HTTP_307_TEMPORARY_REDIRECT)


@router.get("/viser/{path:path}", include_in_schema=False)
async def viser_http(path: str, request: Request) -> Response:
    port = _upstream_port(request.app)
    if port is None:
        raise HTTPException(status.HTTP_503_SERVICE_UNAVAILABLE, "the 3D scene is not running")
    url = f"http://{UPSTREAM_HOST}:{port}/{path}"
    headers = {"accept-encoding": request.headers.get("accept-encoding", "identity")}
    try:
        async with httpx.AsyncClient(timeout=10.0) as client, \
                client.stream("GET", url, params=request.query_params, headers=headers) as up:
            body = b"".join([chunk async for chunk in up.aiter_raw()])
    except httpx.HTTPError as exc:
        raise HTTPException(status.HTTP_502_BAD_GATEWAY, f"the 3D scene did not answer: {exc}") from exc
    out = {k: up.headers[k] for k in _PASS_HEADERS if k in up.headers}
    out["vary"] = "Accept-Encoding"
    return Response(body, status_code=up.status_code, headers=out)


async def _client_to_upstream(ws: WebSocket, upstream: ClientConnection) -> None:
    while True:
        msg = await ws.receive()
        if msg["type"] == "websocket.disconnect":
            return
        if msg.get("bytes") is not None:
            await upstream.send(msg["bytes"])
        elif msg.get("text") is not None:
            await upstream.send(msg["text"])


async def _upstream_to_client(upstream: ClientConnection, ws: WebSocket) -> None:
    async for data in upstream:
        if isinstance(data, bytes):
            await ws.send_bytes(data)
        else:
            await ws.send_text(data)


def _close_code(code: int | None) -> int:
    """A close code the proxy may send on (1005/1006/1015 are reserved for "none"/"abnormal")."""
    if code is None or code in (1005, 1006, 1015) or not 1000 <= code <= 4999:
        return 1011 if code == 1006 else 1000
    return code


def _short(reason: str | None) -> str:
    """A close reason within the 123-byte limit."""
    return (reason or "").encode()[:120].decode(errors="ignore")


@router.websocket("/viser")
@router.websocket("/viser/{path:path}")
async def viser_ws(ws: WebSocket) -> None:
    """Both directions forwarded by two tasks; when either side closes, both are closed."""
    port = _upstream_port(ws.app)
    if port is None:
        await ws.close(code=1013, reason="the 3D scene is not running")
        return
    protocols = [Subprotocol(p) for p in ws.scope.get("subprotocols", [])]
    try:
        upstream = await connect(f"ws://{UPSTREAM_HOST}:{port}/", subprotocols=protocols or None, max_size=None,
                                 compression=None, open_timeout=5.0)
    except (OSError, InvalidHandshake, TimeoutError) as exc:
        log.warning("viser websocket upstream failed: %s", exc)
        await ws.close(code=1011, reason="the 3D scene did not answer")
        return
    async with upstream:
        await ws.accept(subprotocol=upstream.subprotocol)
        tasks = [asyncio.create_task(_client_to_upstream(ws, upstream), name="viser-proxy-up"),
                 asyncio.create_task(_upstream_to_client(upstream, ws), name="viser-proxy-down")]
        try:
            done, pending = await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
        finally:
            for t in tasks:
                t.cancel()
            results = await asyncio.gather(*tasks, return_exceptions=True)
        for r in results:
            if isinstance(r, Exception) and not isinstance(r, ConnectionClosed | WebSocketDisconnect | RuntimeError
                                                           | OSError):
                log.warning("viser websocket proxy: %r", r)
        if tasks[1] in done or upstream.close_code is not None:
            # viser closed (stopped, or refused the client): pass its code and reason on
            with contextlib.suppress(RuntimeError, OSError, WebSocketDisconnect):
                await ws.close(code=_close_code(upstream.close_code), reason=_short(upstream.close_reason))
    # leaving ``async with upstream`` closes the upstream side

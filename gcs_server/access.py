"""Who may read, watch and command: the access rules of every surface, in one ASGI middleware
(:class:`AccessControl`) and the route dependency of the commands
(:func:`gcs_server.api.deps.require_token`).

Roles: the **operator** (``<data dir>/token``) reads, watches and commands; the **viewer**
(``<data dir>/viewer-token``) reads and watches only (:mod:`gcs_server.tokens`).

==============================  ==================================  ==================================
surface                         bound to loopback                   off loopback (or ``require_token``)
==============================  ==================================  ==================================
the console's files             open                                open (the page asks for a token)
REST reads (GET), plan preview  open                                operator or viewer
``/ws/state``, ``/ws/video``    open (same-origin pages only)       operator or viewer (same-origin)
the 3D scene ``/viser/``        open (same-origin pages only)       operator or viewer (same-origin)
commands (POST/PUT/DELETE)      operator bearer token               operator bearer token
==============================  ==================================  ==================================

A credential is ``Authorization: Bearer <token>`` (scripts; a WebSocket client may send it on
its handshake too) or the console's session cookie (:func:`gcs_server.tokens.make_session`,
``POST /api/session``), which browsers send with the page's fetches, its WebSockets and the 3D
scene's iframe.  Decision: no ``?token=`` query parameter (it would end up in histories,
proxies' logs and referrers).  A cookie reads and watches, whatever the role it was made with;
commands take the operator's bearer token only (a viewer's: 403), so a cross-site request,
which may carry the cookie but not the header, never commands.  The 3D scene has no control of
its own (:mod:`gcs_server.scene.panel`), so on that surface a viewer can only watch.

WebSocket ``Origin``: a browser's handshake carries the page's origin; one that is not this
server's (its ``Host``) is refused on loopback too, since any web page the operator opens could
otherwise read the streams of a server on 127.0.0.1.  Clients that are not browsers send no
``Origin`` and are let through to the token check.

Every response carries a Content-Security-Policy that keeps the page to its own origin
(:data:`CONSOLE_CSP`; the 3D scene's page, viser's single inlined bundle, gets
:data:`SCENE_CSP`, with its inline script, its WebAssembly and its generated functions, but
still nothing from elsewhere).
FastAPI's ``/docs`` and ``/redoc`` load their scripts from a CDN and get none.

Each request that asks to change something and each refusal is appended to
``<data dir>/audit.jsonl`` (:class:`AuditLog`) with its role and client address; the run's own
commands are also events of the run (:meth:`gcs_server.runtime.Runtime.command_event`), which
gets the caller from :func:`current_actor`: the request's :class:`Principal`, set here for the
duration of the request (a context variable, so the route handlers need not pass it on).
Decision: the client address is the TCP peer's; ``X-Forwarded-For`` is not trusted, so behind a
reverse proxy it is the proxy's.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Awaitable, Callable, MutableMapping
from contextvars import ContextVar
from dataclasses import dataclass
from http.cookies import CookieError, SimpleCookie
from pathlib import Path
from typing import Any, Literal
from urllib.parse import urlsplit

from gcs_server.settings import Settings
from gcs_server.tokens import Role, TokenStore, session_role

log = logging.getLogger(__name__)

Scope = MutableMapping[str, Any]
Message = MutableMapping[str, Any]
Receive = Callable[[], Awaitable[Message]]
Send = Callable[[Message], Awaitable[None]]
ASGIApp = Callable[[Scope, Receive, Send], Awaitable[None]]

READ_METHODS = frozenset({"GET", "HEAD"})
#: requests that are not reads by their method but change nothing (not commands, not audited)
COMPUTE_ONLY = frozenset({("POST", "/api/plan")})
#: routes that check their credential themselves (they say what a token is worth)
SELF_CHECKED = frozenset({"/api/session", "/api/auth"})

CONSOLE_CSP = ("default-src 'self'; script-src 'self'; style-src 'self' 'unsafe-inline'; "
               "img-src 'self' data: blob:; connect-src 'self'; worker-src 'self'; frame-src 'self'; "
               "frame-ancestors 'self'; base-uri 'self'; form-action 'self'; object-src 'none'")
#: viser's page is one inlined bundle: its script is inline, it compiles WebAssembly, and the
#: bindings of that WebAssembly (Emscripten's embind) make their functions with ``new Function``;
#: what keeps it to its own origin is the rest (connections, images, frames: 'self' only)
SCENE_CSP = ("default-src 'self'; script-src 'self' 'unsafe-inline' 'unsafe-eval' 'wasm-unsafe-eval' blob:; "
             "style-src 'self' 'unsafe-inline'; img-src 'self' data: blob:; font-src 'self' data:; "
             "connect-src 'self' data: blob:; worker-src 'self' blob:; frame-ancestors 'self'; base-uri 'self'; "
             "form-action 'self'; object-src 'none'")
_NO_CSP_PREFIXES = ("/docs", "/redoc")
#: the loopback names whose console loads the 3D scene from the other one (web/js/scene_frame.js:
#: another site for the browser, so the scene's software WebGL runs in a renderer process of its
#: own): the console's policy lets it frame and probe that origin, the scene's lets it be framed by it
_OTHER_LOOPBACK = {"127.0.0.1": "localhost", "localhost": "127.0.0.1"}


def other_loopback_origin(scope: Scope) -> str | None:
    """``http://localhost:P`` for a request to ``127.0.0.1:P`` (and the other way round); None
    on any other host.  Only the two loopback names: a policy never names a LAN origin."""
    host = _host_port(_header(scope, b"host") or "", 80)
    if host is None or host[0] not in _OTHER_LOOPBACK:
        return None
    scheme = "https" if scope.get("scheme") in ("https", "wss") else "http"
    return f"{scheme}://{_OTHER_LOOPBACK[host[0]]}:{host[1]}"


def csp_for(path: str, other: str | None) -> str | None:
    """The Content-Security-Policy of ``path`` (None: none), with the other loopback origin
    (:func:`other_loopback_origin`) where the console frames the scene from it."""
    if path == "/viser" or path.startswith("/viser/"):
        return SCENE_CSP if other is None else SCENE_CSP.replace("frame-ancestors 'self'",
                                                                 f"frame-ancestors 'self' {other}")
    if path.startswith(_NO_CSP_PREFIXES):
        return None
    if other is None:
        return CONSOLE_CSP
    return CONSOLE_CSP.replace("connect-src 'self'", f"connect-src 'self' {other}").replace(
        "frame-src 'self'", f"frame-src 'self' {other}")

@dataclass(frozen=True)
class Principal:
    """Who is asking: the role of the credential (None: none, or none valid), how it came
    (``bearer`` or ``cookie``) and the client's address (``host:port``)."""

    role: Role | None
    via: Literal["bearer", "cookie"] | None
    client: str

    @property
    def operator(self) -> bool:
        return self.role == "operator" and self.via == "bearer"


_ACTOR: ContextVar[Principal | None] = ContextVar("auslun_actor", default=None)


def current_actor() -> Principal | None:
    """The principal of the request being handled (None outside a request)."""
    return _ACTOR.get()


def session_cookie_name(settings: Settings) -> str:
    """The session cookie's name.  Cookies are shared by every port of a host, so the name holds
    this server's port: two servers on one machine keep their sessions apart."""
    return f"auslun_session_{settings.port}"


def client_address(scope: Scope) -> str:
    client = scope.get("client")
    if not client:
        return "unknown"
    host, port = str(client[0]), client[1]
    return f"[{host}]:{port}" if ":" in host else f"{host}:{port}"


def _header(scope: Scope, name: bytes) -> str | None:
    for k, v in scope.get("headers") or ():
        if k.lower() == name:
            return bytes(v).decode("latin-1")
    return None


def bearer_token(scope: Scope) -> str | None:
    """The token of an ``Authorization: Bearer`` header (None without one)."""
    value = _header(scope, b"authorization")
    if value is None:
        return None
    scheme, _, cred = value.strip().partition(" ")
    return cred.strip() if scheme.lower() == "bearer" else None


def cookie_value(scope: Scope, name: str) -> str | None:
    raw = _header(scope, b"cookie")
    if not raw:
        return None
    jar: SimpleCookie = SimpleCookie()
    try:
        jar.load(raw)
    except CookieError:
        return None
    morsel = jar.get(name)
    return morsel.value if morsel is not None else None


def principal_of(scope: Scope, tokens: TokenStore, cookie_name: str, now_s: float) -> Principal:
    """The request's principal: a bearer token if one is given (then only that counts), else the
    session cookie."""
    client = client_address(scope)
    bearer = bearer_token(scope)
    if bearer is not None:
        return Principal(tokens.role_of(bearer), "bearer", client)
    role = session_role(cookie_value(scope, cookie_name), tokens, now_s)
    return Principal(role, "cookie" if role is not None else None, client)


def _host_port(netloc: str, default_port: int) -> tuple[str, int] | None:
    try:
        parts = urlsplit(f"//{netloc}")
        host, port = parts.hostname, parts.port
    except ValueError:
        return None
    if not host:
        return None
    return host.lower(), port if port is not None else default_port


def origin_allowed(scope: Scope) -> bool:
    """Whether a WebSocket handshake's ``Origin`` is this server's (its ``Host``); True without
    an ``Origin`` (not a browser).  Decision: the host and the port are compared, not the scheme,
    so that a TLS-terminating proxy in front (the browser on https, the server on http) works."""
    origin = _header(scope, b"origin")
    if origin is None:
        return True
    parts = urlsplit(origin.strip())
    if parts.scheme not in ("http", "https") or not parts.netloc:
        return False  # "null" (a sandboxed or file page) and the like
    default = 443 if parts.scheme == "https" else 80
    ours = _host_port(_header(scope, b"host") or "", default)
    theirs = _host_port(parts.netloc, default)
    return ours is not None and ours == theirs


def is_reserved_path(path: str) -> bool:
    """A path with ``..`` or empty segments never counts as one of the console's files."""
    segments = path.split("/")[1:]
    return any(s in ("..", ".") for s in segments) or "//" in path


class AuditLog:
    """``audit.jsonl``: one JSON line per control request and per refusal (time, method, path,
    status, role, how the credential came, client).  Past ``max_bytes`` the file becomes
    ``audit.1.jsonl`` (the one before is dropped), so it stays bounded under a stream of manual
    pod commands (10 a second while a key is held)."""

    def __init__(self, path: Path, max_bytes: int = 10_000_000) -> None:
        self.path = path
        self.max_bytes = max_bytes

    def record(self, **fields: Any) -> None:
        line = json.dumps({"t": round(time.time(), 3), **fields}) + "\n"
        try:
            if self.path.exists() and self.path.stat().st_size > self.max_bytes:
                self.path.replace(self.path.with_name(self.path.stem + ".1.jsonl"))
            with open(self.path, "a", encoding="utf-8") as fh:
                fh.write(line)
        except OSError as exc:  # a full disk must not stop the operator
            log.error("cannot write the audit record %s: %s", self.path, exc)


class AccessControl:
    """The ASGI middleware of the access rules (see the module's docstring).

    Args:
        app: the application.
        settings: the server's (``reads_need_token``, the port of the cookie's name).
        tokens: the roles' current tokens.
        is_public: whether a GET path is one of the console's own files.
        audit: where control requests and refusals are recorded (None: nowhere).
    """

    def __init__(self, app: ASGIApp, *, settings: Settings, tokens: TokenStore, is_public: Callable[[str], bool],
                 audit: AuditLog | None = None) -> None:
        self.app = app
        self.settings = settings
        self.tokens = tokens
        self.is_public = is_public
        self.audit = audit
        self.cookie_name = session_cookie_name(settings)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        kind = scope.get("type")
        if kind not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        principal = principal_of(scope, self.tokens, self.cookie_name, time.time())
        path = str(scope.get("path", ""))
        if kind == "websocket":
            refusal = self._ws_refusal(scope, principal)
            if refusal is not None:
                await self._refuse_ws(scope, receive, send, principal, *refusal)
                return
        else:
            method = str(scope.get("method", "GET")).upper()
            public = path in SELF_CHECKED or (method in READ_METHODS and not is_reserved_path(path)
                                               and self.is_public(path.lstrip("/")))
            if self.settings.reads_need_token and not public and principal.role is None:
                await self._refuse_http(send, principal, method, path)
                return
            # the other loopback name only where reads are open (with a token required the scene
            # stays on the console's origin: the session cookie is that host's alone)
            other = None if self.settings.reads_need_token else other_loopback_origin(scope)
            send = self._with_headers(send, path, method, principal, other)
        scope.setdefault("state", {})["principal"] = principal
        reset = _ACTOR.set(principal)
        try:
            await self.app(scope, receive, send)
        finally:
            _ACTOR.reset(reset)

    # ------------------------------------------------------------------ websockets
    def _ws_refusal(self, scope: Scope, principal: Principal) -> tuple[int, str] | None:
        if not origin_allowed(scope):
            return 403, f"WebSocket refused: Origin {_header(scope, b'origin')!r} is not this server's"
        if self.settings.reads_need_token and principal.role is None:
            return 401, ("WebSocket refused: a token is needed off loopback (the console's session cookie, "
                         "POST /api/session, or Authorization: Bearer)")
        return None

    async def _refuse_ws(self, scope: Scope, receive: Receive, send: Send, principal: Principal, status: int,
                         detail: str) -> None:
        path = str(scope.get("path", ""))
        log.warning("%s (%s from %s)", detail, path, principal.client)
        if self.audit is not None:
            self.audit.record(method="WEBSOCKET", path=path, status=status, role=principal.role, via=principal.via,
                              client=principal.client, refused=detail)
        msg = await receive()
        if msg.get("type") != "websocket.connect":
            return
        if "websocket.http.response" in (scope.get("extensions") or {}):
            body = json.dumps({"detail": detail}).encode()
            await send({"type": "websocket.http.response.start", "status": status,
                        "headers": [(b"content-type", b"application/json"),
                                    (b"content-length", str(len(body)).encode())]})
            await send({"type": "websocket.http.response.body", "body": body})
        else:
            await send({"type": "websocket.close", "code": 1008, "reason": detail[:120]})

    # ------------------------------------------------------------------ http
    async def _refuse_http(self, send: Send, principal: Principal, method: str, path: str) -> None:
        wrong = principal.via == "bearer"
        detail = ("the bearer token is not the operator's nor the viewer's (see the data directory)" if wrong else
                  "a token is needed off loopback: Authorization: Bearer <token> (the operator's or the viewer's, "
                  "in the data directory), or the console's session (POST /api/session)")
        if self.audit is not None:
            self.audit.record(method=method, path=path, status=401, role=None, via=principal.via,
                              client=principal.client, refused=detail)
        body = json.dumps({"detail": detail}).encode()
        await send({"type": "http.response.start", "status": 401,
                    "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode()),
                                (b"www-authenticate", b"Bearer"), *self._security_headers(path)]})
        await send({"type": "http.response.body", "body": body})

    @staticmethod
    def _security_headers(path: str, other: str | None = None) -> list[tuple[bytes, bytes]]:
        out = [(b"x-content-type-options", b"nosniff"), (b"referrer-policy", b"no-referrer")]
        csp = csp_for(path, other)
        if csp is not None:
            out.append((b"content-security-policy", csp.encode()))
        return out

    def _with_headers(self, send: Send, path: str, method: str, principal: Principal,
                      other: str | None = None) -> Send:
        extra = self._security_headers(path, other)
        audited = self.audit is not None and method not in READ_METHODS and (method, path) not in COMPUTE_ONLY
        audit = self.audit

        async def wrapped(message: Message) -> None:
            if message.get("type") == "http.response.start":
                have = {bytes(k).lower() for k, _ in message.get("headers") or ()}
                message = dict(message)
                message["headers"] = [*(message.get("headers") or ()), *((k, v) for k, v in extra if k not in have)]
                if audited and audit is not None:
                    audit.record(method=method, path=path, status=int(message.get("status", 0)), role=principal.role,
                                 via=principal.via, client=principal.client)
            await send(message)

        return wrapped

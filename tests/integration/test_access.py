"""Roles and access, surface by surface: REST commands, REST reads, the state stream, the camera
view's stream, the 3D scene's proxy, the session cookie, the Content-Security-Policy, the audit
record, the run's command events, and a token rotated under a running server.

"Off loopback" without binding a LAN address: ``Settings(require_token=True)`` applies exactly
the rules of a server bound off loopback (``reads_need_token`` is ``require_token or not
loopback``; that the host alone sets it is checked in ``test_serve_security.py``) while the server
binds 127.0.0.1.  Real uvicorn servers (:class:`support_server.LiveServer`): real WebSocket
handshakes and real client addresses.
"""

from __future__ import annotations

import json
import re
import time
from pathlib import Path
from typing import Any

import httpx
import pytest
from fastapi.testclient import TestClient
from support import wait_for
from support_server import LiveServer, free_port
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect as ws_connect

from auslun_core.cli import main as cli_main
from gcs_server.access import COMPUTE_ONLY, CONSOLE_CSP, SCENE_CSP
from gcs_server.app import create_app
from gcs_server.settings import Settings

CASES = Path(__file__).resolve().parents[2] / "auslun_core" / "cases"


def _mission() -> dict[str, Any]:
    body: dict[str, Any] = json.loads((CASES / "corridor.json").read_text())
    return body


def bearer(token: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {token}"}


def _settings(tmp_path: Path, **kw: Any) -> Settings:
    return Settings(data_dir=tmp_path / "var", port=free_port(), viser_port=0, speed=20.0, record_video_fps=0.0, **kw)


@pytest.fixture
def off_loopback(tmp_path: Path) -> Any:
    with LiveServer(_settings(tmp_path, require_token=True)) as srv:
        yield srv


@pytest.fixture
def on_loopback(tmp_path: Path) -> Any:
    with LiveServer(_settings(tmp_path, scene=False)) as srv:
        yield srv


def _fill(path: str) -> str:
    return re.sub(r"\{[^}]+\}", "x", path)


# ------------------------------------------------------------------------------ REST commands
def test_every_command_route_refuses_no_token_and_the_viewer(tmp_path: Path) -> None:
    """From the OpenAPI schema: every operation that is not a read (but the plan preview, which
    only computes, and the session) answers 401 without a token or with a wrong one, 403 with the
    viewer's, and neither with the operator's."""
    app = create_app(Settings(data_dir=tmp_path / "var", viser_port=0, scene=False))
    with TestClient(app) as c:
        op, viewer = app.state.token, app.state.viewer_token
        ops = [(m.upper(), p) for p, item in app.openapi()["paths"].items() for m in item
               if m.upper() not in ("GET", "HEAD") and (m.upper(), p) not in COMPUTE_ONLY and p != "/api/session"]
        assert len(ops) >= 10 and ("POST", "/api/runs") in ops and ("POST", "/api/runs/{run_id}/pod") in ops
        for method, path in ops:
            url = _fill(path)
            assert c.request(method, url).status_code == 401, (method, path)
            assert c.request(method, url, headers=bearer("wrong-" + op)).status_code == 401, (method, path)
            r = c.request(method, url, headers=bearer(viewer))
            assert r.status_code == 403 and "viewer" in r.json()["detail"], (method, path, r.text)
            assert c.request(method, url, headers=bearer(op)).status_code not in (401, 403), (method, path)


def test_commands_by_role_their_events_and_the_audit_record(on_loopback: LiveServer) -> None:
    """On loopback (reads open): a start without a token is 401, with the viewer's 403, with the
    operator's 201; the run's ``command`` events carry the role and the client's address, and
    ``audit.jsonl`` has each attempt."""
    srv = on_loopback
    op, viewer = srv.token(), srv.token("viewer-token")
    with httpx.Client(base_url=srv.url, timeout=10) as c:
        mid = c.post("/api/missions", json={"mission": _mission()}, headers=bearer(op)).json()["id"]
        body = {"mission_id": mid, "seed": 3}
        assert c.post("/api/runs", json=body).status_code == 401
        assert c.post("/api/runs", json=body, headers=bearer(viewer)).status_code == 403
        assert c.get("/api/runs").json() == []  # nothing was started by them
        assert c.get("/api/state").status_code == 200  # reads open on loopback
        r = c.post("/api/runs", json=body, headers=bearer(op))
        assert r.status_code == 201, r.text
        rid = r.json()["id"]
        wait_for(lambda: c.get("/api/state").json().get("mode") not in (None, "IDLE"), 20, what="the run going")
        assert c.post(f"/api/runs/{rid}/abort", headers=bearer(viewer)).status_code == 403
        assert c.post(f"/api/runs/{rid}/abort", headers=bearer(op)).status_code == 200
        wait_for(lambda: c.get(f"/api/runs/{rid}").json()["status"] == "aborted", 20, what="the abort")
        events = [json.loads(x) for x in c.get(f"/api/runs/{rid}/events.jsonl").text.splitlines()]
    commands = [e for e in events if e["kind"] == "command"]
    assert [e["action"] for e in commands] == ["start", "abort"], commands
    for e in commands:
        assert e["role"] == "operator"
        assert re.fullmatch(r"127\.0\.0\.1:\d+", e["client"]), e
        assert e["client"] in e["reason"]
    assert commands[0]["mission_id"] == mid and commands[0]["seed"] == 3
    audit = [json.loads(x) for x in (srv.data_dir / "audit.jsonl").read_text().splitlines()]
    starts = [(a["status"], a["role"]) for a in audit if a["method"] == "POST" and a["path"] == "/api/runs"]
    assert starts == [(401, None), (403, "viewer"), (201, "operator")], starts
    assert all(re.fullmatch(r"127\.0\.0\.1:\d+", a["client"]) for a in audit)
    assert oct((srv.data_dir / "viewer-token").stat().st_mode & 0o777) == "0o600"


# ------------------------------------------------------------------------------ REST reads
def test_reads_off_loopback_need_a_token_the_page_does_not(off_loopback: LiveServer) -> None:
    srv = off_loopback
    op, viewer = srv.token(), srv.token("viewer-token")
    reads = ["/api/health", "/api/state", "/api/runs", "/api/missions", "/api/config", "/api/video",
             "/openapi.json", "/viser/", "/api/runs/x/events.jsonl"]
    with httpx.Client(base_url=srv.url, timeout=10) as c:
        for path in reads:
            r = c.get(path)
            assert r.status_code == 401 and r.headers["www-authenticate"] == "Bearer", (path, r.status_code)
            assert c.get(path, headers=bearer("not-a-token-at-all")).status_code == 401, path
            assert c.get(path, headers=bearer(viewer)).status_code in (200, 404), path
        assert c.get("/api/runs/x/events.jsonl", headers=bearer(viewer)).status_code == 404  # past the check
        assert c.get("/api/state", headers=bearer(viewer)).status_code == 200
        assert c.get("/api/state", headers=bearer(op)).status_code == 200
        assert c.post("/api/plan", json=_mission()).status_code == 401
        assert c.post("/api/plan", json=_mission(), headers=bearer(viewer)).status_code == 200
        # the console's own files load without a token (the page then asks for one)
        for path in ("/", "/index.html", "/app.js", "/js/api.js", "/style.css", "/css/map.css"):
            assert c.get(path).status_code == 200, path
        assert c.get("/vendor/../api/state").status_code == 401
        # /api/auth says the role (and 401 without one)
        assert c.get("/api/auth").status_code == 401
        assert c.get("/api/auth", headers=bearer(viewer)).json() == {
            "status": "ok", "role": "viewer", "via": "bearer", "commands": False, "reads_need_token": True}
        assert c.get("/api/auth", headers=bearer(op)).json()["commands"] is True


def test_reads_on_loopback_are_open(on_loopback: LiveServer) -> None:
    with httpx.Client(base_url=on_loopback.url, timeout=10) as c:
        for path in ("/api/health", "/api/state", "/api/runs", "/api/config", "/openapi.json"):
            assert c.get(path).status_code == 200, path


def test_csp_keeps_the_page_to_its_origin(off_loopback: LiveServer) -> None:
    viewer = off_loopback.token("viewer-token")
    with httpx.Client(base_url=off_loopback.url, timeout=10) as c:
        page = c.get("/")
        assert page.headers["content-security-policy"] == CONSOLE_CSP
        policy = dict(d.strip().split(" ", 1) for d in CONSOLE_CSP.split(";"))
        assert policy["default-src"] == "'self'" and policy["script-src"] == "'self'"
        assert policy["connect-src"] == "'self'" and policy["frame-ancestors"] == "'self'"
        assert page.headers["x-content-type-options"] == "nosniff"
        assert c.get("/js/api.js").headers["content-security-policy"] == CONSOLE_CSP
        assert c.get("/api/state").headers["content-security-policy"] == CONSOLE_CSP  # the 401 too
        scene = c.get("/viser/", headers=bearer(viewer))
        assert scene.status_code == 200 and scene.headers["content-security-policy"] == SCENE_CSP
        assert "connect-src 'self'" in SCENE_CSP and "https:" not in SCENE_CSP


# ------------------------------------------------------------------------------ the session cookie
def test_session_cookie_reads_and_watches_but_never_commands(off_loopback: LiveServer) -> None:
    srv = off_loopback
    op, viewer = srv.token(), srv.token("viewer-token")
    name = f"auslun_session_{srv.port}"
    with httpx.Client(base_url=srv.url, timeout=10) as c:
        assert c.post("/api/session").status_code == 401
        assert c.post("/api/session", headers=bearer("wrong-token-wrong-token")).status_code == 401
        r = c.post("/api/session", headers=bearer(viewer))
        assert r.status_code == 200 and r.json()["role"] == "viewer" and r.json()["reads_need_token"] is True
        cookie = r.headers["set-cookie"]
        assert cookie.startswith(f"{name}=") and "HttpOnly" in cookie and "SameSite=strict" in cookie
        assert viewer not in cookie  # the cookie is not the token
        value = c.cookies[name]
        assert c.get("/api/state").status_code == 200  # the cookie jar now reads
        assert c.get("/api/auth").json()["via"] == "cookie"
        # an operator's session still does not command: commands take the bearer token only
        assert c.post("/api/session", headers=bearer(op)).json()["role"] == "operator"
        mid = c.post("/api/missions", json={"mission": _mission()}, headers=bearer(op)).json()["id"]
        assert c.post("/api/runs", json={"mission_id": mid}).status_code == 401
        assert c.delete(f"/api/missions/{mid}").status_code == 401
        assert c.delete("/api/session").status_code == 204
        assert name not in c.cookies and c.get("/api/state").status_code == 401
    with httpx.Client(base_url=srv.url, timeout=10) as c2:  # a forged or tampered cookie reads nothing
        role, expires, mac = value.split(".")
        assert role == "viewer"
        for forged in (f"operator.{expires}.{mac}", f"{role}.{int(expires) + 10}.{mac}", f"{role}.{expires}.x"):
            assert c2.get("/api/state", headers={"cookie": f"{name}={forged}"}).status_code == 401, forged
        assert c2.get("/api/state", headers={"cookie": f"{name}={value}"}).status_code == 200


# ------------------------------------------------------------------------------ streams and the scene
def _recv_text(url: str, **kw: Any) -> str:
    with ws_connect(url, open_timeout=5, **kw) as ws:
        msg = ws.recv(timeout=10)
    return msg if isinstance(msg, str) else msg.decode(errors="replace")


def test_state_and_video_streams_off_loopback(off_loopback: LiveServer) -> None:
    srv = off_loopback
    viewer = srv.token("viewer-token")
    origin = f"http://127.0.0.1:{srv.port}"
    for path in ("/ws/state", "/ws/video"):
        with pytest.raises(InvalidStatus) as e:
            ws_connect(srv.ws + path, open_timeout=5)
        assert e.value.response.status_code == 401, path
        assert b"token" in e.value.response.body
        with pytest.raises(InvalidStatus) as e:
            ws_connect(srv.ws + path, open_timeout=5, additional_headers=bearer("wrong-wrong-wrong-wrong"))
        assert e.value.response.status_code == 401, path
        # the viewer watches: bearer header, or the session cookie of the console (with its own Origin)
        first = json.loads(_recv_text(srv.ws + path, additional_headers=bearer(viewer)))
        assert first.get("type") in ("state", "status"), first
        cookie = httpx.post(srv.url + "/api/session", headers=bearer(viewer)).cookies[f"auslun_session_{srv.port}"]
        first = json.loads(_recv_text(srv.ws + path, origin=origin,
                                      additional_headers={"cookie": f"auslun_session_{srv.port}={cookie}"}))
        assert first.get("type") in ("state", "status"), first
        # a page of another origin is refused even with a valid credential
        for foreign in ("http://evil.example", f"http://127.0.0.1:{srv.port + 1}", "null"):
            with pytest.raises(InvalidStatus) as e:
                ws_connect(srv.ws + path, open_timeout=5, origin=foreign, additional_headers=bearer(viewer))
            assert e.value.response.status_code == 403, (path, foreign)


def test_a_foreign_origin_is_refused_on_loopback_too(on_loopback: LiveServer) -> None:
    srv = on_loopback
    first = json.loads(_recv_text(srv.ws + "/ws/state"))  # no Origin (not a browser): open on loopback
    assert first["type"] == "state"
    first = json.loads(_recv_text(srv.ws + "/ws/state", origin=f"http://localhost:{srv.port}".replace(
        "localhost", "127.0.0.1")))
    assert first["type"] == "state"
    with pytest.raises(InvalidStatus) as e:
        ws_connect(srv.ws + "/ws/state", open_timeout=5, origin="https://attacker.example")
    assert e.value.response.status_code == 403
    audit = (srv.data_dir / "audit.jsonl").read_text()
    assert "attacker.example" in audit and '"method": "WEBSOCKET"' in audit


def test_the_3d_scene_off_loopback(off_loopback: LiveServer) -> None:
    """The scene's proxy (its page and its WebSocket) needs a token off loopback; the viewer's
    watches (the scene has no control: test_scene.py::test_the_panel_has_no_control)."""
    import viser
    from websockets.typing import Subprotocol

    srv = off_loopback
    viewer = srv.token("viewer-token")
    proto = [Subprotocol(f"viser-v{viser.__version__}")]
    with httpx.Client(base_url=srv.url, timeout=10) as c:
        assert c.get("/viser/").status_code == 401
        assert c.get("/viser", follow_redirects=False).status_code == 401
        page = c.get("/viser/", headers=bearer(viewer))
        assert page.status_code == 200 and "<title>Viser</title>" in page.text
    with pytest.raises(InvalidStatus) as e:
        ws_connect(srv.ws + "/viser", subprotocols=proto, open_timeout=5)
    assert e.value.response.status_code == 401
    with pytest.raises(InvalidStatus) as e:
        ws_connect(srv.ws + "/viser", subprotocols=proto, open_timeout=5, origin="http://evil.example",
                   additional_headers=bearer(viewer))
    assert e.value.response.status_code == 403
    with ws_connect(srv.ws + "/viser", subprotocols=proto, open_timeout=5, max_size=None,
                    additional_headers=bearer(viewer)) as ws:
        first = ws.recv(timeout=10)
        assert isinstance(first, bytes) and len(first) > 0


# ------------------------------------------------------------------------------ rotation
def test_a_rotated_token_is_taken_without_a_restart(off_loopback: LiveServer, capsys: Any) -> None:
    srv = off_loopback
    old_op, old_viewer = srv.token(), srv.token("viewer-token")
    with httpx.Client(base_url=srv.url, timeout=10) as c:
        mid = c.post("/api/missions", json={"mission": _mission()}, headers=bearer(old_op)).json()["id"]
        session = c.post("/api/session", headers=bearer(old_viewer))
        assert session.status_code == 200 and c.get("/api/state").status_code == 200
        t0 = time.monotonic()
        assert cli_main(["token", "rotate", "--data-dir", str(srv.data_dir)]) == 0
        printed = capsys.readouterr().out
        new_op = srv.token()
        assert new_op != old_op and new_op in printed
        assert oct((srv.data_dir / "token").stat().st_mode & 0o777) == "0o600"
        assert c.put(f"/api/missions/{mid}", json={"mission": _mission()}, headers=bearer(old_op)).status_code == 401
        assert c.get("/api/state", headers=bearer(old_op)).status_code == 401
        r = c.put(f"/api/missions/{mid}", json={"mission": _mission()}, headers=bearer(new_op))
        assert r.status_code == 200, r.text
        with capsys.disabled():
            print(f"\noperator token rotated and in force in {1000 * (time.monotonic() - t0):.1f} ms (no restart)")
        assert c.get("/api/state").status_code == 200  # the viewer's session: its token is unchanged
        assert cli_main(["token", "rotate", "--viewer", "--data-dir", str(srv.data_dir)]) == 0
        new_viewer = srv.token("viewer-token")
        assert new_viewer != old_viewer and new_viewer in capsys.readouterr().out
        assert c.get("/api/state").status_code == 401  # sessions made with the old viewer token end
        assert c.get("/api/state", headers=bearer(old_viewer)).status_code == 401
        assert c.get("/api/state", headers=bearer(new_viewer)).status_code == 200
    with pytest.raises(InvalidStatus):
        ws_connect(srv.ws + "/ws/state", open_timeout=5, additional_headers=bearer(old_viewer))
    assert json.loads(_recv_text(srv.ws + "/ws/state", additional_headers=bearer(new_viewer)))["type"] == "state"


def test_token_rotate_refuses_a_missing_data_dir(tmp_path: Path, capsys: Any) -> None:
    assert cli_main(["token", "rotate", "--data-dir", str(tmp_path / "nope")]) == 2
    assert "--data-dir" in capsys.readouterr().err and not (tmp_path / "nope").exists()


def test_the_streams_take_no_command(tmp_path: Path) -> None:
    """What a viewer sends on ``/ws/state`` and ``/ws/video`` commands nothing: the run goes on
    (at x1, for minutes) and its only command event is the operator's start."""
    settings = Settings(data_dir=tmp_path / "var", port=free_port(), scene=False, speed=1.0, record_video_fps=0.0,
                        require_token=True)
    with LiveServer(settings) as srv:
        _streams_take_no_command(srv)


def _streams_take_no_command(srv: LiveServer) -> None:
    op, viewer = srv.token(), srv.token("viewer-token")
    with httpx.Client(base_url=srv.url, timeout=10, headers=bearer(viewer)) as c:
        mid = c.post("/api/missions", json={"mission": _mission()}, headers=bearer(op)).json()["id"]
        rid = c.post("/api/runs", json={"mission_id": mid, "seed": 2}, headers=bearer(op)).json()["id"]
        tries = ['{"type": "abort"}', "abort", json.dumps({"kind": "abort", "run_id": rid}),
                 json.dumps({"type": "pod", "yaw_rate_deg_s": 30}), "ack"]
        for path in ("/ws/state", "/ws/video"):
            with ws_connect(srv.ws + path, open_timeout=5, additional_headers=bearer(viewer)) as ws:
                ws.recv(timeout=10)
                for msg in tries:
                    ws.send(msg)
                ws.send(b"\x00abort")
                ws.recv(timeout=10)
        time.sleep(1.0)
        run = c.get(f"/api/runs/{rid}").json()
        assert run["status"] == "running" and run["mode"] != "MANUAL", run["mode"]
        events = [json.loads(x) for x in c.get(f"/api/runs/{rid}/events.jsonl").text.splitlines()]
    assert [e["action"] for e in events if e["kind"] == "command"] == ["start"]


def test_the_console_on_a_loopback_name_may_frame_the_scene_from_the_other() -> None:
    """The console on 127.0.0.1 loads the 3D scene from localhost (its own renderer process):
    the policies name exactly that one other origin, and no other host ever gets it."""
    from gcs_server.access import csp_for, other_loopback_origin

    def scope(host: str, scheme: str = "http") -> dict[str, object]:
        return {"type": "http", "scheme": scheme, "headers": [(b"host", host.encode())]}

    assert other_loopback_origin(scope("127.0.0.1:8000")) == "http://localhost:8000"
    assert other_loopback_origin(scope("localhost:8443", "https")) == "https://127.0.0.1:8443"
    assert other_loopback_origin(scope("gcs.local:8000")) is None
    assert other_loopback_origin(scope("192.168.1.20:8000")) is None
    console = csp_for("/", "http://localhost:8000")
    assert console is not None and "frame-src 'self' http://localhost:8000;" in console
    assert "connect-src 'self' http://localhost:8000;" in console and "script-src 'self';" in console
    scene = csp_for("/viser/", "http://127.0.0.1:8000")
    assert scene is not None and "frame-ancestors 'self' http://127.0.0.1:8000;" in scene
    assert csp_for("/", None) == CONSOLE_CSP and csp_for("/viser/", None) == SCENE_CSP
    assert csp_for("/docs", "http://localhost:8000") is None

"""The console by role, in a real browser against a real ``auslun serve --require-token`` (the
rules of a server off loopback, on 127.0.0.1), under its Content-Security-Policy.

* Without a token the page loads and says a token is needed; nothing is read.
* With the viewer's token: the session cookie carries the reads, the live stream, the camera
  view's stream (from its worker) and the 3D scene's iframe and WebSocket; the run is watched;
  every command control is disabled with "viewer: read-only"; a command sent by hand with the
  viewer's token is refused (403); axe-core finds no serious or critical violation.
* The operator's token in the same page: the controls come on and the abort works; the run's
  events say who aborted it, from where.
* No Content-Security-Policy violation on the way (the page, its worker, the 3D scene).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from support_browser import inject_axe

from tests.e2e.test_console_live import (
    ARTIFACTS,
    AXE,
    _mission,
    _open,
    _post_json,
    browser_stack,
    make_server,
)

__all__ = ["browser_stack", "make_server"]

#: controls that send commands, all disabled for a viewer during a run
COMMAND_CONTROLS = ["#start", "#abort", "#recovery-test", "#save", "#cam-resume", ".cam-pad button[data-pod='up']",
                    ".cam-pad button[data-pod='in']"]
#: a listener for policy violations in the page and its frames, before any of their scripts
CSP_PROBE = """
window.__csp = [];
document.addEventListener('securitypolicyviolation', (e) => {
  window.__csp.push(`${e.violatedDirective} ${e.blockedURI} (${e.sourceFile}:${e.lineNumber})`);
});
"""


def _csp_console(messages: list[str]) -> Any:
    def on(msg: Any) -> None:
        if "Content Security Policy" in msg.text or "Content-Security-Policy" in msg.text:
            messages.append(msg.text)
    return on


def test_viewer_watches_read_only_and_the_operator_commands(browser_stack: None, make_server: Any,
                                                             tmp_path: Path) -> None:
    from playwright.sync_api import expect, sync_playwright

    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    server = make_server(speed=3.0, extra=("--require-token",))
    viewer = (server.data_dir / "viewer-token").read_text().strip()
    mission = _mission(server, "corridor")
    violations: list[str] = []
    with sync_playwright() as pw:
        ctx, page, errors = _open(pw, tmp_path, "roles")
        try:
            expect.set_options(timeout=20_000)
            ctx.add_init_script(CSP_PROBE)
            page.on("console", _csp_console(violations))
            page.on("worker", lambda w: w.on("console", _csp_console(violations)))
            page.goto(server.url, wait_until="domcontentloaded")
            # no token, off loopback: the page itself, and nothing read
            expect(page.locator("#server-status")).to_have_text("server: token needed")
            expect(page.locator("#message")).to_contain_text("401")
            assert page.evaluate("window.auslun === undefined")  # the configuration never came
            expect(page.locator("#ws-status")).not_to_have_text("live stream: on")

            # the viewer's token: reads and the streams through the session cookie
            page.fill("#token", viewer)
            page.wait_for_function("() => window.auslun !== undefined && window.auslun.config.modes.length > 0")
            page.wait_for_function("() => window.auslun.state.role === 'viewer'")
            expect(page.locator("#token-status")).to_have_text("viewer: read-only")
            expect(page.locator("#ws-status")).to_have_text("live stream: on")
            assert page.evaluate("window.auslun.state.tokenOk") is False
            cookies = {c["name"]: c for c in ctx.cookies()}
            session = cookies[f"auslun_session_{server.port}"]
            assert session["httpOnly"] and session["sameSite"] == "Strict" and viewer not in session["value"]
            assert page.evaluate("document.cookie") == ""  # HttpOnly: not readable by scripts

            run = _post_json(server.url + "api/runs", {"mission_id": mission["id"], "seed": 4}, server.token)
            rid = run["id"]
            page.wait_for_function(f"() => window.auslun.state.live && window.auslun.state.live.run_id === '{rid}'"
                                   " && window.auslun.state.live.mode !== 'IDLE'")
            page.wait_for_function("() => window.auslunCamera && window.auslunCamera.drawn >= 3", timeout=30_000)
            for sel in COMMAND_CONTROLS:
                expect(page.locator(sel)).to_be_disabled()
            expect(page.locator("#controls-why")).to_contain_text("viewer: read-only")
            assert "viewer: read-only" in (page.get_attribute("#abort", "title") or "")
            # the pod keys on the camera view send nothing for a viewer
            page.focus("#camera-view")
            page.keyboard.down("ArrowLeft")
            page.wait_for_timeout(400)
            page.keyboard.up("ArrowLeft")
            # a command by hand with the viewer's token: the server refuses it
            status = page.evaluate("([rid, t]) => fetch(`api/runs/${rid}/abort`, {method: 'POST', headers: "
                                   "{Authorization: `Bearer ${t}`}}).then((r) => r.status)", [rid, viewer])
            assert status == 403
            page.screenshot(path=str(ARTIFACTS / "console_viewer.png"))  # before the scene: it keeps fonts loading
            # the 3D scene: its page and its WebSocket through the cookie
            page.click("#scene-box > summary")
            frame = page.frame_locator("#viser")
            frame.locator("canvas").first.wait_for(timeout=40_000)
            expect(frame.get_by_text("Coastal corridor").first).to_be_visible(timeout=40_000)
            inject_axe(page, AXE)
            axe = page.evaluate("async () => await axe.run(document, {resultTypes: ['violations']})")
            bad = [(v["id"], v["impact"], [n["target"] for n in v["nodes"]][:5]) for v in axe["violations"]
                   if v.get("impact") in ("serious", "critical")]
            assert not bad, f"axe-core violations (serious/critical) for a viewer: {bad}"
            assert page.evaluate("window.auslun.state.live.status") == "running"

            # the operator's token in the same page: the controls come on, the abort works
            page.fill("#token", server.token)
            page.wait_for_function("() => window.auslun.state.tokenOk === true")
            expect(page.locator("#token-status")).to_have_text("token accepted")
            for sel in ("#abort", "#save", "#cam-resume", ".cam-pad button[data-pod='up']"):
                expect(page.locator(sel)).to_be_enabled()
            expect(page.locator("#controls-why")).not_to_contain_text("read-only")
            page.click("#abort")
            page.click("#abort-confirm")
            page.wait_for_function(f"() => window.auslun.state.live && window.auslun.state.live.run_id === '{rid}'"
                                   " && window.auslun.state.live.status === 'aborted'")
            csp_in_page = page.evaluate("window.__csp")
            scene_csp = page.frame_locator("#viser").locator("body").evaluate("() => window.__csp")
        finally:
            ctx.close()
    events = [json.loads(x) for x in
              (server.data_dir / "audit.jsonl").read_text().splitlines()]
    pod_by_viewer = [e for e in events if e["path"].endswith("/pod")]
    assert pod_by_viewer == [], pod_by_viewer  # the keys sent nothing
    refused = [e for e in events if e["path"] == f"/api/runs/{rid}/abort" and e["status"] == 403]
    assert len(refused) == 1 and refused[0]["role"] == "viewer"
    run_events = [json.loads(x) for x in _events_text(server, rid).splitlines()]
    aborts = [e for e in run_events if e["kind"] == "command" and e["action"] == "abort"]
    assert len(aborts) == 1 and aborts[0]["role"] == "operator" and aborts[0]["client"].startswith("127.0.0.1:")
    assert not violations and not csp_in_page and not scene_csp, (violations, csp_in_page, scene_csp)
    assert not errors, f"JavaScript errors in the console: {errors}"


def _events_text(server: Any, rid: str) -> str:
    import urllib.request

    req = urllib.request.Request(server.url + f"api/runs/{rid}/events.jsonl",  # noqa: S310 - loopback
                                 headers={"Authorization": f"Bearer {server.token}"})
    with urllib.request.urlopen(req, timeout=5) as resp:  # noqa: S310 - loopback only
        return str(resp.read().decode())

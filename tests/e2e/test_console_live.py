"""The console an operator can trust, in a real browser against a real ``auslun serve``.

Debian's chromium driven by the ``playwright`` Python package (never ``playwright install``), as
in ``test_console.py``; axe-core from ``web/node_modules`` (``make web-vendor``).  Missing pieces
fail the tests, they are never skipped.

* Liveness: the server is killed (SIGKILL) mid-run; within 2 s the run panel is greyed, a banner
  says how old the last update is and an alarm sounds until acknowledged.  The server is started
  again on the same data: with no operator action the console shows the run as interrupted
  (never its last mode as if live), with its mission in the editor and its seed; a reload does
  the same.
* Layout: no control moves by a pixel between IDLE and DONE (bounding boxes compared).
* Accessibility: axe-core finds no violation of serious or critical impact, idle and mid-run.
* Responsiveness: clicks show their response within 100 ms with the 3D view closed, and within
  300 ms with it open and in view (each control's first click after the scene opened included).
"""

from __future__ import annotations

import json
import os
import re
import signal
import statistics
import subprocess
import time
import urllib.error
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from support_browser import auslun_command as _auslun
from support_browser import free_port as _free_port
from support_browser import get_json as _get_json
from support_browser import inject_axe

ROOT = Path(__file__).resolve().parents[2]
ARTIFACTS = Path(__file__).resolve().parent / "artifacts"
CHROMIUM = Path("/usr/bin/chromium")
AXE = ROOT / "web" / "node_modules" / "axe-core" / "axe.min.js"
VENDOR_FILES = (ROOT / "web/vendor/leaflet/leaflet.js", ROOT / "web/vendor/leaflet-geoman/leaflet-geoman.js")
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--no-first-run", "--disable-sync"]
CASES = ROOT / "auslun_core" / "cases"
#: the controls whose place must never change
CONTROLS = ["#token", "#token-show", "#save", "#mission-new", "#mission-load", "#draw-polygon", "#seed", "#start",
            "#abort", "#recovery-duration", "#recovery-test", "#mode", "#timeline", "#message"]


def _require_browser_stack() -> None:
    problems = []
    if not (CHROMIUM.is_file() and os.access(CHROMIUM, os.X_OK)):
        problems.append(f"{CHROMIUM} is missing: run `make browser-deps` (apt-get install -y chromium)")
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        problems.append("the Python package `playwright` is missing (part of `make test`)")
    for f in (*VENDOR_FILES, AXE):
        if not f.is_file():
            problems.append(f"{f.relative_to(ROOT)} is missing: run `make web-vendor`")
    if problems:
        pytest.fail("browser test cannot run:\n  - " + "\n  - ".join(problems), pytrace=False)








def _post_json(url: str, body: Any, token: str) -> Any:
    req = urllib.request.Request(url, data=json.dumps(body).encode(), method="POST",  # noqa: S310 - loopback
                                 headers={"Content-Type": "application/json", "Authorization": f"Bearer {token}"})
    with urllib.request.urlopen(req, timeout=5) as resp:  # noqa: S310 - loopback only
        return json.loads(resp.read())


class Server:
    """``auslun serve`` on a fixed loopback port and data dir, which can be killed and started again."""

    def __init__(self, tmp: Path, speed: float, extra: tuple[str, ...] = ()) -> None:
        self.port, self.viser_port = _free_port(), _free_port()
        self.data_dir = tmp / "data"
        self.log = tmp / "serve.log"
        self.speed = speed
        self.extra = extra  # more `auslun serve` flags (e.g. a MAVLink link)
        self.url = f"http://127.0.0.1:{self.port}/"
        self.proc: subprocess.Popen[bytes] | None = None

    def start(self) -> None:
        env = dict(os.environ, AUSLUN_VISER_PORT=str(self.viser_port))
        with open(self.log, "a") as log:
            self.proc = subprocess.Popen([*_auslun(), "serve", "--host", "127.0.0.1", "--port", str(self.port),
                                          "--data-dir", str(self.data_dir), "--speed", str(self.speed),
                                          *self.extra],
                                         stdout=log, stderr=subprocess.STDOUT, env=env)
        deadline = time.monotonic() + 30
        while True:
            if self.proc.poll() is not None:
                pytest.fail(f"`auslun serve` exited with {self.proc.returncode}:\n{self.log.read_text()}",
                            pytrace=False)
            try:
                if _get_json(self.url + "api/health").get("status") == "ok":
                    return
            except urllib.error.HTTPError as exc:
                if exc.code == 401:  # --require-token: up, and asking for a token
                    return
            except (OSError, ValueError):
                pass
            if time.monotonic() > deadline:
                pytest.fail(f"`auslun serve` did not answer in 30 s:\n{self.log.read_text()}", pytrace=False)
            time.sleep(0.1)

    @property
    def token(self) -> str:
        return (self.data_dir / "token").read_text().strip()

    def kill(self) -> None:
        assert self.proc is not None
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(timeout=10)

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=10)


@pytest.fixture
def browser_stack() -> None:
    _require_browser_stack()


@pytest.fixture
def make_server(tmp_path: Path) -> Iterator[Any]:
    servers: list[Server] = []

    def make(speed: float, extra: tuple[str, ...] = ()) -> Server:
        s = Server(tmp_path, speed, extra)
        s.start()
        servers.append(s)
        return s

    yield make
    for s in servers:
        s.stop()


def _open(pw: Any, tmp: Path, name: str) -> tuple[Any, Any, list[str]]:
    ctx = pw.chromium.launch_persistent_context(str(tmp / f"chromium-{name}"), executable_path=str(CHROMIUM),
                                                headless=True, args=CHROMIUM_ARGS,
                                                viewport={"width": 1500, "height": 950})
    page = ctx.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    page.set_default_timeout(15_000)
    return ctx, page, errors


def _console(page: Any, server: Server) -> None:
    page.goto(server.url, wait_until="domcontentloaded")
    page.wait_for_function("() => window.auslun !== undefined && window.auslun.config.modes.length > 0")
    page.fill("#token", server.token)
    page.wait_for_function("() => window.auslun.state.tokenOk === true")


def _mission(server: Server, case: str = "corridor") -> dict[str, Any]:
    body = json.loads((CASES / f"{case}.json").read_text())
    rec: dict[str, Any] = _post_json(server.url + "api/missions", {"mission": body}, server.token)
    return rec


def _boxes(page: Any) -> dict[str, Any]:
    return {sel: page.locator(sel).bounding_box() for sel in CONTROLS}


def test_a_dead_server_is_shown_within_2_s_and_the_interrupted_run_comes_back(browser_stack: None, make_server: Any,
                                                                                 tmp_path: Path) -> None:
    from playwright.sync_api import expect, sync_playwright

    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    server = make_server(speed=4.0)
    mission = _mission(server, "yas")
    with sync_playwright() as pw:
        ctx, page, errors = _open(pw, tmp_path, "live")
        try:
            expect.set_options(timeout=15_000)
            _console(page, server)
            page.mouse.click(700, 500)  # a user gesture: browsers start audio only after one
            run = _post_json(server.url + "api/runs", {"mission_id": mission["id"], "seed": 2}, server.token)
            page.wait_for_function(f"() => window.auslun.state.live && window.auslun.state.live.run_id === "
                                   f"'{run['id']}' && window.auslun.state.live.mode !== 'IDLE'")
            live_mode = page.get_attribute("#mode", "data-mode")
            assert live_mode not in (None, "IDLE", "DONE", "ABORTED")
            expect(page.locator("#stale-banner")).to_be_hidden()
            assert page.evaluate("window.auslun.alarmStatus.sounding") is False

            # the server dies: the display must say so within 2 s
            page.evaluate("window.__killedAt = performance.now()")
            server.kill()
            page.wait_for_function("() => !document.getElementById('stale-banner').hidden", timeout=5_000)
            shown_after_s = page.evaluate("(performance.now() - window.__killedAt) / 1000")
            print(f"\nstale shown {shown_after_s * 1000:.0f} ms after the server was killed")
            assert shown_after_s < 2.0, shown_after_s
            expect(page.locator("#stale-banner")).to_contain_text("last update")
            assert "stale" in (page.get_attribute("#runpanel", "class") or "")
            assert "stale" in (page.get_attribute("#camera-view", "class") or "")
            expect(page.locator("#cam-state")).to_have_text("no video")
            alarm = page.locator("#alarms .alarm-active")
            expect(alarm).to_contain_text("Server link lost")
            page.wait_for_function("() => window.auslun.alarmStatus.sounding && window.auslun.alarmStatus.tones > 0")
            # controls are off while nothing answers
            expect(page.locator("#start")).to_be_disabled()
            expect(page.locator("#abort")).to_be_disabled()
            # mute stops the sound; acknowledging keeps the alarm listed while the link is down
            page.click("#alarm-mute")
            page.wait_for_function("() => !window.auslun.alarmStatus.sounding")
            page.click("#alarm-mute")
            page.wait_for_function("() => window.auslun.alarmStatus.sounding")
            alarm.locator("button").click()
            page.wait_for_function("() => !window.auslun.alarmStatus.sounding")
            expect(page.locator("#alarms .alarm-active")).to_have_count(1)
            page.wait_for_timeout(1500)
            expect(page.locator("#stale-banner")).to_contain_text(" s ago")
            page.screenshot(path=str(ARTIFACTS / "console-stale.png"))

            # the server comes back on the same data: no operator action from here on
            server.start()
            expect(page.locator("#stale-banner")).to_be_hidden(timeout=15_000)
            expect(page.locator("#mode")).to_have_attribute("data-status", "interrupted", timeout=15_000)
            expect(page.locator("#mode")).to_have_text("Interrupted")
            expect(page.locator("#mode-detail")).to_contain_text("last mode")
            expect(page.locator("#run-info")).to_contain_text(run["id"])
            expect(page.locator("#run-info")).to_contain_text("interrupted")
            expect(page.locator("#mission-name")).to_have_value(mission["name"])
            expect(page.locator("#polygon-info")).to_contain_text(f"{len(mission['mission']['polygon'])} vertices")
            expect(page.locator("#seed")).to_have_value("2")
            expect(page.locator("#alarms .alarm")).to_have_count(0)  # acknowledged, and the link is back
            expect(page.locator(f"#runs tr[data-run='{run['id']}']")).to_contain_text("interrupted")
            page.screenshot(path=str(ARTIFACTS / "console-restored.png"))

            # a reload shows the same
            page.reload(wait_until="domcontentloaded")
            expect(page.locator("#mode")).to_have_attribute("data-status", "interrupted")
            expect(page.locator("#mission-name")).to_have_value(mission["name"])
            expect(page.locator("#seed")).to_have_value("2")
        finally:
            ctx.close()
    assert not errors, f"JavaScript errors in the console: {errors}"


def test_no_control_moves_between_idle_and_done(browser_stack: None, make_server: Any, tmp_path: Path) -> None:
    from playwright.sync_api import expect, sync_playwright

    server = make_server(speed=60.0)
    mission = _mission(server, "corridor")
    with sync_playwright() as pw:
        ctx, page, errors = _open(pw, tmp_path, "layout")
        try:
            expect.set_options(timeout=60_000)
            _console(page, server)
            page.select_option("#missions", mission["id"])
            page.click("#mission-load")
            expect(page.locator("#mission-id")).to_contain_text(mission["id"])
            expect(page.locator("#mode")).to_have_attribute("data-mode", "IDLE")
            expect(page.locator("#preview-total")).to_have_text(re.compile(r"^\d+(\.\d+)? s$"))
            page.wait_for_timeout(300)
            idle = _boxes(page)
            assert all(b is not None for b in idle.values()), idle
            page.fill("#seed", "3")
            page.click("#start")
            expect(page.locator("#mode")).to_have_attribute("data-mode", "DONE")
            expect(page.locator("#run-summary")).to_contain_text("handed off")
            page.wait_for_timeout(500)
            done = _boxes(page)
            moved = {k: (idle[k], done[k]) for k in CONTROLS if idle[k] != done[k]}
            assert not moved, f"controls moved between IDLE and DONE: {moved}"
        finally:
            ctx.close()
    assert not errors, f"JavaScript errors in the console: {errors}"


def _axe(page: Any) -> list[dict[str, Any]]:
    inject_axe(page, AXE)
    result: dict[str, Any] = page.evaluate("async () => await axe.run(document, {resultTypes: ['violations']})")
    return [v for v in result["violations"] if v.get("impact") in ("serious", "critical")]


def test_axe_core_finds_no_serious_violation(browser_stack: None, make_server: Any, tmp_path: Path) -> None:
    from playwright.sync_api import expect, sync_playwright

    server = make_server(speed=10.0)
    mission = _mission(server, "corridor")
    with sync_playwright() as pw:
        ctx, page, errors = _open(pw, tmp_path, "axe")
        try:
            expect.set_options(timeout=20_000)
            _console(page, server)
            idle = _axe(page)
            _post_json(server.url + "api/runs", {"mission_id": mission["id"], "seed": 3}, server.token)
            page.wait_for_function("() => window.auslun.state.live && window.auslun.state.live.status === 'running'")
            page.wait_for_timeout(1500)
            running = _axe(page)
        finally:
            ctx.close()
    summary = [(v["id"], v["impact"], [n["target"] for n in v["nodes"]][:5]) for v in idle + running]
    assert not summary, f"axe-core violations (serious/critical): {summary}"
    assert not errors, f"JavaScript errors in the console: {errors}"


_CLICK_TO_PAINT = """async (sel) => {
  const el = document.querySelector(sel);
  const t0 = performance.now();
  el.click();
  await new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r)));
  return performance.now() - t0;
}"""


def test_clicks_answer_within_100_ms(browser_stack: None, make_server: Any, tmp_path: Path) -> None:
    from playwright.sync_api import sync_playwright

    server = make_server(speed=10.0)
    mission = _mission(server, "yas")
    with sync_playwright() as pw:
        ctx, page, errors = _open(pw, tmp_path, "speed")
        try:
            _console(page, server)
            _post_json(server.url + "api/runs", {"mission_id": mission["id"], "seed": 2}, server.token)
            page.wait_for_function("() => window.auslun.state.live && window.auslun.state.live.status === 'running'")
            page.wait_for_timeout(1000)
            times = []
            for _ in range(5):
                for sel in ("#token-show", "#advanced > summary", "#alarm-mute", "#runpanel details > summary"):
                    times.append(page.evaluate(_CLICK_TO_PAINT, sel))
            p50, worst = statistics.median(times), max(times)
            print(f"\nclick to paint with the 3D view closed, during a run: median {p50:.0f} ms, worst {worst:.0f} ms "
                  f"({len(times)} clicks)")
            assert worst < 100.0, times
        finally:
            ctx.close()
    assert not errors, f"JavaScript errors in the console: {errors}"


_IN_VIEW = """() => {
  const f = document.getElementById('viser');
  f.scrollIntoView({ block: 'nearest' });
  const r = f.getBoundingClientRect();
  return r.top >= 0 && r.bottom <= innerHeight;
}"""


def test_clicks_answer_within_300_ms_with_the_3d_view_open(browser_stack: None, make_server: Any,
                                                           tmp_path: Path) -> None:
    """The run panel's 3D box open and in view (the scene drawing the live run) while the
    operator clicks the console's controls: every click, each control's first since the scene
    opened included, shows its response within 300 ms."""
    from urllib.parse import urlsplit

    from playwright.sync_api import sync_playwright

    server = make_server(speed=10.0)
    mission = _mission(server, "yas")
    with sync_playwright() as pw:
        ctx, page, errors = _open(pw, tmp_path, "speed3d")
        try:
            _console(page, server)
            _post_json(server.url + "api/runs", {"mission_id": mission["id"], "seed": 2}, server.token)
            page.wait_for_function("() => window.auslun.state.live && window.auslun.state.live.status === 'running'")
            page.click("#scene-box > summary")
            frame = page.frame_locator("#viser")
            frame.locator("canvas").first.wait_for(timeout=30_000)  # the scene is up and drawing
            # its start-up (scripts, WebGL in software, the first scene) is over; the run panel's
            # content grows above the box meanwhile: it is kept in view, so the scene draws
            in_view = False
            for _ in range(12):
                page.wait_for_timeout(500)
                in_view = page.evaluate(_IN_VIEW)
            assert in_view, page.locator("#viser").bounding_box()
            scene = next(f for f in page.frames if "/viser/" in f.url)
            # the scene is on the other loopback name: another site, in its own renderer process
            assert urlsplit(scene.url).hostname == "localhost", scene.url
            first, times = [], []
            for k in range(5):
                for sel in ("#token-show", "#advanced > summary", "#alarm-mute", "#runpanel details > summary"):
                    (first if k == 0 else times).append(page.evaluate(_CLICK_TO_PAINT, sel))
            p50, worst = statistics.median(times), max(times)
            print(f"\nclick to paint with the 3D view open and in view, during a run: each control's first click "
                  f"{', '.join(f'{t:.0f}' for t in first)} ms; later clicks median {p50:.0f} ms, worst {worst:.0f} ms "
                  f"({len(times)} clicks)")
            assert max(first) < 300.0, first
            assert worst < 300.0, times
        finally:
            ctx.close()
    assert not errors, f"JavaScript errors in the console: {errors}"

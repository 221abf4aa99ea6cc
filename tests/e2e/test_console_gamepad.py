"""Manual pod control by a gamepad (the Gamepad API), in a real browser against a real
``auslun serve`` on the simulator, as ``test_console_operator.py`` does for the pad and the keys.

Headless chromium has no gamepad: the page gets a fake one before its scripts run
(``navigator.getGamepads`` returns it; the test moves its sticks and presses its buttons, and
dispatches ``gamepadconnected``), laid out as the W3C "standard" mapping the console reads
(web/js/gamepad.js).  Checked against the run's live state and the requests the console sends:

* a stick resting within the dead zone (and triggers barely touched) sends nothing, and the run
  stays in SEARCH;
* the left stick puts the run in MANUAL; left turns the pod left (yaw grows), right turns it back,
  down tilts it down (pitch, positive down, grows);
* the right trigger zooms in (HFOV narrower), the left trigger out;
* letting go sends zero rates once and the pod stops: no more commands, the angles still;
* start (button 9) resumes the mission; a stick still held then does not take the pod back until
  it has been let go.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from tests.e2e.test_console_live import ARTIFACTS, CASES, _console, _open, _post_json, browser_stack, make_server

__all__ = ["browser_stack", "make_server"]

#: a standard-mapping gamepad (4 axes, 17 buttons) that the test drives through window.__pad
_FAKE_GAMEPAD = """
(() => {
  const pad = { id: 'e2e fake gamepad (STANDARD GAMEPAD)', index: 0, connected: false, mapping: 'standard',
    timestamp: 0, axes: [0, 0, 0, 0],
    buttons: Array.from({ length: 17 }, () => ({ pressed: false, touched: false, value: 0 })) };
  Object.defineProperty(Navigator.prototype, 'getGamepads', {
    configurable: true, value() { return [pad.connected ? pad : null, null, null, null]; } });
  window.__pad = {
    connect() {
      pad.connected = true;
      const ev = new Event('gamepadconnected');
      Object.defineProperty(ev, 'gamepad', { value: pad });
      window.dispatchEvent(ev);
    },
    set(axes, buttons) {  // axes: 4 numbers; buttons: {index: value}, the others released
      pad.axes = axes.slice();
      pad.buttons.forEach((b, i) => {
        const v = buttons[i] || 0;
        Object.assign(b, { value: v, pressed: v > 0.5, touched: v > 0 });
      });
      pad.timestamp = performance.now();
    },
  };
})();
"""

HOLD_MS = 1000  # each deflection is held this long (wall; mission time runs at twice that)


_MEAN_POD = """async (n) => {
  const seen = new Map();  // t_s -> pod, one per state message
  while (seen.size < n) {
    const s = window.auslun.state.live;
    seen.set(s.t_s, s.pod);
    await new Promise((r) => setTimeout(r, 40));
  }
  const pods = [...seen.values()];
  const mean = (k) => pods.reduce((a, p) => a + p[k], 0) / pods.length;
  return { pitch_deg: mean('pitch_deg'), yaw_deg: mean('yaw_deg'), hfov_deg: mean('hfov_deg') };
}"""


def _pod(page: Any, n: int = 6) -> dict[str, float]:
    """The pod's angles, the mean of ``n`` state messages: the simulator's feedback carries the
    bearing noise (about a degree), which one message would show."""
    pod: dict[str, float] = page.evaluate(_MEAN_POD, n)
    return pod


def _mode(page: Any) -> str:
    mode: str = page.evaluate("window.auslun.state.live.mode")
    return mode


def _wait_mode(page: Any, mode: str, timeout_s: float = 20.0) -> None:
    page.wait_for_function(f"() => window.auslun.state.live && window.auslun.state.live.mode === '{mode}'",
                           timeout=timeout_s * 1000)


def test_gamepad_pans_tilts_zooms_and_resumes(browser_stack: None, make_server: Any, tmp_path: Path) -> None:
    from playwright.sync_api import expect, sync_playwright

    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    server = make_server(speed=2.0)
    mission = _post_json(server.url + "api/missions", {"mission": json.loads((CASES / "corridor.json").read_text())},
                         server.token)
    sent: list[dict[str, float]] = []  # the bodies of POST .../pod, in order
    resumed: list[str] = []

    def on_request(req: Any) -> None:
        if req.method == "POST" and req.url.endswith("/pod"):
            sent.append(req.post_data_json)
        elif req.method == "POST" and req.url.endswith("/resume"):
            resumed.append(req.url)

    def pad(axes: tuple[float, float, float, float] = (0, 0, 0, 0), buttons: dict[int, float] | None = None) -> None:
        page.evaluate("([a, b]) => window.__pad.set(a, b)",
                      [list(axes), {str(k): v for k, v in (buttons or {}).items()}])

    def hold(axes: tuple[float, float, float, float] = (0, 0, 0, 0), buttons: dict[int, float] | None = None,
             ms: int = HOLD_MS) -> None:
        pad(axes, buttons)
        page.wait_for_timeout(ms)

    def let_go() -> dict[str, float]:
        """Release everything; the pod's angles once it has stopped."""
        pad()
        page.wait_for_timeout(600)  # the last zero command answered, the pod at its set point
        return _pod(page)

    with sync_playwright() as pw:
        ctx, page, errors = _open(pw, tmp_path, "gamepad")
        try:
            expect.set_options(timeout=20_000)
            ctx.add_init_script(_FAKE_GAMEPAD)
            page.on("request", on_request)
            shown_errors: list[str] = []  # the console's error messages (messages.js logs each)
            page.on("console", lambda m: shown_errors.append(m.text) if m.text.startswith("[console]") else None)
            _console(page, server)
            expect(page.locator("#cam-gamepad")).to_have_text("no gamepad")
            _post_json(server.url + "api/runs", {"mission_id": mission["id"], "seed": 5}, server.token)
            _wait_mode(page, "SEARCH")
            page.evaluate("window.__pad.connect()")
            expect(page.locator("#cam-gamepad")).to_have_text("gamepad")
            assert "start resumes" in (page.get_attribute("#cam-gamepad", "title") or "")

            # ---- the dead zone: a resting stick (and triggers barely touched) send nothing
            hold((0.1, -0.08, 0.05, 0.12), {6: 0.1, 7: 0.12}, ms=1200)
            assert sent == [], sent
            assert _mode(page) == "SEARCH"

            # ---- left stick left: MANUAL, then the pod turns left (yaw grows)
            pad((-1, 0, 0, 0))
            _wait_mode(page, "MANUAL", timeout_s=5)
            expect(page.locator("#mode")).to_have_attribute("data-mode", "MANUAL")
            start = _pod(page)
            hold((-1, 0, 0, 0))
            assert all(b["yaw_rate_deg_s"] > 0 and b["pitch_rate_deg_s"] == 0 for b in sent), sent
            # ---- let go: zero rates once, then nothing; the pod stays where it is
            left = let_go()
            assert sent[-1] == {"pitch_rate_deg_s": 0, "yaw_rate_deg_s": 0, "hfov_rate_deg_s": 0}, sent[-3:]
            assert left["yaw_deg"] > start["yaw_deg"] + 5.0, (start, left)
            n = len(sent)
            page.wait_for_timeout(500)
            still = _pod(page)
            assert len(sent) == n, sent[n:]
            assert all(abs(still[k] - left[k]) < 1.0 for k in ("yaw_deg", "pitch_deg", "hfov_deg")), (left, still)
            assert _mode(page) == "MANUAL"

            # ---- right: the pod turns back (yaw falls); down: it tilts down (pitch grows)
            hold((1, 0, 0, 0))
            right = let_go()
            assert right["yaw_deg"] < left["yaw_deg"] - 5.0, (left, right)
            hold((0, 1, 0, 0))
            down = let_go()
            assert down["pitch_deg"] > right["pitch_deg"] + 5.0, (right, down)
            assert abs(down["yaw_deg"] - right["yaw_deg"]) < 1.0, (right, down)  # a straight stick: no pan
            # ---- the right trigger zooms in (HFOV narrower), the left trigger out
            hold(buttons={7: 1.0})
            zin = let_go()
            assert zin["hfov_deg"] < down["hfov_deg"] - 1.0, (down, zin)
            hold(buttons={6: 1.0})
            zout = let_go()
            assert zout["hfov_deg"] > zin["hfov_deg"] + 1.0, (zin, zout)
            print(f"\ngamepad ({HOLD_MS} ms each): yaw {start['yaw_deg']:.1f} (taking the pod) -> stick left "
                  f"{left['yaw_deg']:.1f} -> right {right['yaw_deg']:.1f} deg; pitch {right['pitch_deg']:.1f} -> "
                  f"stick down {down['pitch_deg']:.1f} deg; HFOV {down['hfov_deg']:.2f} -> right trigger "
                  f"{zin['hfov_deg']:.2f} -> left trigger {zout['hfov_deg']:.2f} deg; {len(sent)} pod commands")

            # ---- start resumes, even with the stick held; the held stick is ignored until let go
            pad((-1, 0, 0, 0), {9: 1.0})
            _wait_mode(page, "SEARCH", timeout_s=5)
            assert len(resumed) == 1, resumed
            n = len(sent)
            hold((-1, 0, 0, 0), ms=800)
            assert _mode(page) == "SEARCH"
            assert len(sent) == n, sent[n:]
            pad()
            page.wait_for_timeout(300)
            pad((-1, 0, 0, 0))
            _wait_mode(page, "MANUAL", timeout_s=5)  # let go and deflected again: the pod is taken again
            let_go()
            page.screenshot(path=str(ARTIFACTS / "operator-gamepad.png"))
            assert not shown_errors, shown_errors
        finally:
            ctx.close()
    assert not errors, f"JavaScript errors in the console: {errors}"

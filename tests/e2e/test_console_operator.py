"""The operator acting through the camera view, in a real browser against a real ``auslun serve``
on the simulator (Debian's chromium via ``playwright``, as in ``test_console_live.py``).

* Manual pod control: the on-screen pad and the arrow keys put the run in MANUAL and turn the
  pod; "resume" gives it back to the mission, which goes on in the mode it left.
* Click-to-designate: with the pod turned onto the target by hand, a box dragged around the
  target's detection on the image gets the run to TRACK_TARGET on it within 2 s of mission time.
* The same on the MAVLink video link (``auslun serve --link mavlink --video udp://...`` beside an
  ``auslun sim-vehicle`` streaming its rendered camera): the mission's target template is a
  picture of nothing in the scene, so the template detector never finds the target; the operator
  aims the pod at it and drags a box round the vessel on the decoded video; the server crops the
  box from that frame and makes it the target's template, and the run is in TRACK_TARGET on it
  within 2 s of mission time.
"""

from __future__ import annotations

import json
import math
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import httpx
from support_browser import free_port

from tests.e2e.test_console_live import ARTIFACTS, CASES, _console, _open, _post_json, browser_stack, make_server

__all__ = ["browser_stack", "make_server"]

#: the target of the corridor run, local metres (the UAV hovers at the origin, 7.5 m up)
TARGET_M = (500.0, 30.0)
TARGET_LENGTH_M = 10.0


def _state(page: Any) -> dict[str, Any]:
    s: dict[str, Any] = page.evaluate("window.auslun.state.live")
    return s


def _wait_mode(page: Any, mode: str, timeout_s: float = 20.0) -> dict[str, Any]:
    page.wait_for_function(f"() => window.auslun.state.live && window.auslun.state.live.mode === '{mode}'",
                           timeout=timeout_s * 1000)
    return _state(page)


def _fresh_target_box(page: Any) -> tuple[dict[str, Any], dict[str, Any]]:
    """The newest drawn frame with a target box, and that box."""
    page.wait_for_function(
        "() => window.auslunCamera.frames.slice(-1).some((f) => f.box_list.some((b) => b.identity === 'target'))",
        timeout=30_000)
    frame: dict[str, Any] = page.evaluate("window.auslunCamera.frames[window.auslunCamera.frames.length - 1]")
    return frame, next(b for b in frame["box_list"] if b["identity"] == "target")


def _events(page: Any, rid: str) -> list[dict[str, Any]]:
    text = page.evaluate("(rid) => fetch('api/runs/' + rid + '/events.jsonl').then((r) => r.text())", rid)
    return [json.loads(x) for x in text.splitlines() if x.strip()]


def test_manual_pod_control_and_click_to_designate(browser_stack: None, make_server: Any, tmp_path: Path) -> None:
    from playwright.sync_api import expect, sync_playwright

    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    server = make_server(speed=2.0)
    body = json.loads((CASES / "corridor.json").read_text())
    mission = _post_json(server.url + "api/missions", {"mission": body}, server.token)
    with sync_playwright() as pw:
        ctx, page, errors = _open(pw, tmp_path, "operator")
        try:
            expect.set_options(timeout=20_000)
            _console(page, server)
            run = _post_json(server.url + "api/runs", {"mission_id": mission["id"], "seed": 5, "scenario": {
                "target": {"x": TARGET_M[0], "y": TARGET_M[1]}}}, server.token)
            rid = run["id"]
            _wait_mode(page, "SEARCH")
            page.wait_for_function("() => window.auslunCamera && window.auslunCamera.drawn > 3")

            # ---- the pad: held "pan left" -> MANUAL, the pod's yaw grows (left positive)
            yaw0 = _state(page)["pod"]["yaw_deg"]
            pad_left = page.locator(".cam-pad button[data-pod='left']")
            pad_left.dispatch_event("pointerdown")
            page.wait_for_timeout(1200)
            pad_left.dispatch_event("pointerup")
            _wait_mode(page, "MANUAL")
            expect(page.locator("#mode")).to_have_attribute("data-mode", "MANUAL")
            page.wait_for_timeout(400)
            yaw1 = _state(page)["pod"]["yaw_deg"]
            assert yaw1 > yaw0 + 0.5, (yaw0, yaw1)
            # ---- the keys, with the camera view focused: ArrowRight turns it back
            page.locator("#camera-view").focus() if page.evaluate(
                "document.getElementById('camera-view').tabIndex >= 0") else page.locator("#cam-resume").focus()
            page.keyboard.down("ArrowRight")
            page.wait_for_timeout(1200)
            page.keyboard.up("ArrowRight")
            page.wait_for_timeout(400)
            yaw2 = _state(page)["pod"]["yaw_deg"]
            assert yaw2 < yaw1 - 0.5, (yaw1, yaw2)
            # ---- resume: back to the mission, in the mode it left
            page.click("#cam-resume")
            _wait_mode(page, "SEARCH")

            # ---- the operator turns the pod onto the target (absolute aim), then designates it
            att = _state(page)["uav_attitude"]
            r = math.hypot(*TARGET_M)
            yaw_rel = math.degrees(math.atan2(TARGET_M[1], TARGET_M[0])) - att["yaw_deg"]
            pitch = math.degrees(math.atan2(7.5, r))
            hfov = math.degrees(2 * math.atan(TARGET_LENGTH_M / (2 * r * 0.15)))  # the target a 0.15-wide box
            _post_json(server.url + f"api/runs/{rid}/pod", {"pitch_deg": pitch, "yaw_deg": yaw_rel, "hfov_deg": hfov,
                                                           "reason": "e2e: aim at the target"}, server.token)
            _wait_mode(page, "MANUAL")
            # an operator whose designation found nothing tries again: up to three drags, each timed
            attempts: list[dict[str, Any]] = []
            took_s = None
            for _ in range(3):
                frame, box = _fresh_target_box(page)
                cb = page.locator("#cam-canvas").bounding_box()
                assert cb is not None
                # the box in page pixels: u, v in [-1, 1] (right, down), width a fraction of the image width
                cx, cy = cb["x"] + (box["u"] + 1) / 2 * cb["width"], cb["y"] + (box["v"] + 1) / 2 * cb["height"]
                half = max(box["width"] * cb["width"], 12.0)
                page.mouse.move(cx - half, cy - half)
                page.mouse.down()
                page.mouse.move(cx, cy, steps=3)
                page.mouse.move(cx + half, cy + half, steps=3)
                t_drag = frame["t_s"]
                page.mouse.up()
                try:
                    _wait_mode(page, "TRACK_TARGET", timeout_s=8.0)
                except Exception:  # noqa: BLE001 - playwright's timeout: say what the console and the run said
                    events = _events(page, rid)
                    attempts.append({"frame": frame["frame_id"], "message": page.inner_text("#message"),
                                     "designation": [e["reason"] for e in events if e["kind"] == "designation"]})
                    continue
                modes = _events(page, rid)
                entered = [e["t_s"] for e in modes if e["kind"] == "mode" and e.get("to") == "TRACK_TARGET"
                           and e["t_s"] >= t_drag - 1e-6]
                assert entered, [e for e in modes if e["kind"] in ("mode", "designation")]
                took_s = entered[0] - t_drag
                break
            assert took_s is not None, f"no designation reached TRACK_TARGET: {attempts}"
            print(f"\ndrag on frame {frame['frame_id']} (t = {t_drag:.1f} s) -> TRACK_TARGET at "
                  f"{t_drag + took_s:.1f} s: {took_s:.2f} s of mission time ({len(attempts)} earlier attempts found "
                  f"nothing: {attempts})")
            assert took_s < 2.0, took_s
            assert any(e["kind"] == "designation" and "designates the target" in e["reason"] for e in modes)
            # the track is the designated vessel's: near the target, not another vessel
            deadline = time.monotonic() + 20
            while time.monotonic() < deadline:
                s = _state(page)
                if s.get("target"):
                    break
                page.wait_for_timeout(200)
            assert s.get("target"), "no target track after the designation"
            assert math.hypot(s["target"]["x_m"] - TARGET_M[0], s["target"]["y_m"] - TARGET_M[1]) < 30.0, s["target"]
            page.screenshot(path=str(ARTIFACTS / "operator-designate.png"))
        finally:
            ctx.close()
    assert not errors, f"JavaScript errors in the console: {errors}"


#: the video scenario's target (tests/integration/data/video_corridor.json), local metres
VIDEO_SCENARIO = Path(__file__).resolve().parents[1] / "integration" / "data" / "video_corridor.json"
VIDEO_TARGET_M = (400.0, 0.0)


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_click_to_designate_on_the_mavlink_video_link(browser_stack: None, make_server: Any, tmp_path: Path) -> None:
    from playwright.sync_api import expect, sync_playwright

    from tests.integration.test_video_designation import wrong_template

    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    udp, video_port = _free_udp_port(), _free_udp_port()
    tpl = tmp_path / "templates"
    vehicle = subprocess.Popen([sys.executable, "-m", "auslun_core.cli", "sim-vehicle", "--scenario",
                                str(VIDEO_SCENARIO), "--seed", "3", "--udp", f"127.0.0.1:{udp}", "--speed", "1",
                                "--video", f"udp://127.0.0.1:{video_port}", "--write-templates", str(tpl),
                                "--duration", "300"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        server = make_server(speed=1.0, extra=("--link", "mavlink", "--mavlink", f"udpin:127.0.0.1:{udp}",
                                               "--video", f"udp://127.0.0.1:{video_port}",
                                               "--viser-port", str(free_port())))
        hdr = {"Authorization": f"Bearer {server.token}"}
        deadline = time.monotonic() + 60
        while not httpx.get(server.url + "api/health").json()["vehicle"]["ready"]:
            assert time.monotonic() < deadline, "the vehicle was not heard in 60 s"
            time.sleep(0.2)
        body = json.loads((CASES / "corridor.json").read_text())
        mission = _post_json(server.url + "api/missions", {"mission": body}, server.token)
        for ident, png in (("target", wrong_template()), ("usv", (tpl / "usv.png").read_bytes())):
            r = httpx.put(server.url + f"api/missions/{mission['id']}/templates/{ident}", headers=hdr,
                          files={"file": (f"{ident}.png", png, "image/png")})
            assert r.status_code == 200, r.text
        with sync_playwright() as pw:
            ctx, page, errors = _open(pw, tmp_path, "operator-video")
            try:
                expect.set_options(timeout=20_000)
                _console(page, server)
                run = _post_json(server.url + "api/runs", {"mission_id": mission["id"]}, server.token)
                rid = run["id"]
                _wait_mode(page, "SEARCH", timeout_s=30.0)
                page.wait_for_function("() => window.auslunCamera && window.auslunCamera.drawn > 3")
                # the operator turns the pod onto the target and zooms in (absolute aim)
                att = _state(page)["uav_attitude"]
                rng_m = math.hypot(*VIDEO_TARGET_M)
                yaw_rel = math.degrees(math.atan2(VIDEO_TARGET_M[1], VIDEO_TARGET_M[0])) - att["yaw_deg"]
                pitch = math.degrees(math.atan2(7.5, rng_m))
                hfov = 2 * math.degrees(math.atan(10.0 / (2 * rng_m * 0.15)))  # the vessel 0.15 of the width
                _post_json(server.url + f"api/runs/{rid}/pod", {"pitch_deg": pitch, "yaw_deg": yaw_rel,
                                                               "hfov_deg": hfov, "reason": "e2e: aim"}, server.token)
                _wait_mode(page, "MANUAL")
                page.wait_for_function(
                    "([p, h]) => { const s = window.auslun.state.live; return s && s.pod && "
                    "Math.abs(s.pod.hfov_deg - h) < 0.2 && Math.abs(s.pod.pitch_deg - p) < 0.3; }",
                    arg=[pitch, hfov], timeout=30_000)
                page.wait_for_timeout(1000)  # frames of the settled pod
                seen = page.evaluate("window.auslunCamera.frames.slice(-5)")
                assert seen and all(f["source"] == "video" for f in seen), seen
                no_target = [b for f in seen for b in f["box_list"] if b["identity"] == "target"]
                # ---- the drag: a box round the vessel at the image centre
                cb = page.locator("#cam-canvas").bounding_box()
                assert cb is not None
                cx, cy = cb["x"] + cb["width"] / 2, cb["y"] + cb["height"] / 2
                hw, hh = 0.1 * cb["width"], 0.075 * cb["height"]
                page.mouse.move(cx - hw, cy - hh)
                page.mouse.down()
                page.mouse.move(cx, cy, steps=3)
                page.mouse.move(cx + hw, cy + hh, steps=3)
                page.mouse.up()
                _wait_mode(page, "TRACK_TARGET", timeout_s=10.0)
                expect(page.locator("#message")).to_contain_text("is now its template")
                page.wait_for_function("() => window.auslunCamera.frames.slice(-3).some("
                                       "(f) => f.box_list.some((b) => b.identity === 'target'))", timeout=10_000)
                events = _events(page, rid)
                page.screenshot(path=str(ARTIFACTS / "operator-designate-video.png"))
            finally:
                ctx.close()
        assert not errors, f"JavaScript errors in the console: {errors}"
    finally:
        vehicle.terminate()
        _, err = vehicle.communicate(timeout=15)
    assert not no_target, no_target  # the wrong template found nothing on the target before the drag
    template = next(e for e in events if e["kind"] == "template")
    entered = next(e for e in events if e["kind"] == "mode" and e.get("to") == "TRACK_TARGET")
    assert entered["trigger"] == "target_designated", entered
    took_s = entered["t_s"] - template["frame_t_s"]
    print(f"\nvideo link: drag on frame {template['frame_id']} (t = {template['frame_t_s']:.2f} s, "
          f"{template['width_px']}x{template['height_px']} px crop) -> TRACK_TARGET at {entered['t_s']:.2f} s: "
          f"{took_s:.2f} s of mission time (template taken at {template['t_s']:.2f} s)")
    assert 0.0 <= took_s < 2.0, (took_s, err[-500:])

"""The operator console in a real browser against a real ``auslun serve``.

Debian's chromium (``/usr/bin/chromium``, ``make browser-deps``) driven by the ``playwright``
Python package; never ``playwright install``.  The vendored map libraries come from
``make web-vendor``.  Missing pieces make the test fail (not skip): ``make test`` installs them.

The walk: open the console, enter the token, set the UAV, draw a polygon by clicking four
points on the map, see the plan preview, see the API errors shown (401 without the token, 422
on a bad altitude), save, start a run, see SEARCH, press the recovery test (refused with a
clear 409 message outside GUIDE; accepted if the run is already guiding), see the second start
refused, abort, see ABORTED.  A screenshot is kept in ``tests/e2e/artifacts/``.  A second,
short test checks that the mode colours and the form's defaults are the ones served by
``GET /api/config`` (the console copies none of them).
"""

from __future__ import annotations

import json
import re
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from support_browser import CHROMIUM, CHROMIUM_ARGS, require_browser_stack, served
from support_browser import get_json as _get_json

ROOT = Path(__file__).resolve().parents[2]
ARTIFACTS = Path(__file__).resolve().parent / "artifacts"
#: the search polygon, local metres (x east, y north); the UAV hovers at the origin
POLYGON_M = [(250.0, -300.0), (750.0, -300.0), (750.0, 300.0), (250.0, 300.0)]
#: a seed whose simulated run reaches GUIDE a few seconds (wall, at 20x) after the start
SEED = 2
GUIDE_WAIT_S = 30.0


def _map_click_points(page: Any, points_m: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Page pixels of local-metre points (x east -> lng, y north -> lat) on the Leaflet map."""
    box = page.locator("#map").bounding_box()
    assert box is not None
    pts = page.evaluate("(pts) => pts.map(([x, y]) => { const p = window.auslun.map.latLngToContainerPoint([y, x]);"
                        " return [p.x, p.y]; })", [list(p) for p in points_m])
    out = [(box["x"] + px, box["y"] + py) for px, py in pts]
    for x, y in out:
        assert box["x"] < x < box["x"] + box["width"] and box["y"] < y < box["y"] + box["height"], "point off the map"
    return out


def _rgb(hex_colour: str) -> str:
    """A CSS hex colour as the browser's computed style spells it."""
    h = hex_colour.lstrip("#")
    return "rgb({}, {}, {})".format(*(int(h[i:i + 2], 16) for i in (0, 2, 4)))


def _mode_colours(page: Any) -> tuple[tuple[str, str], list[tuple[str, str]]]:
    """(mode badge text, its background) and each legend entry's (mode, swatch background)."""
    badge, legend = page.evaluate(
        "() => { const m = document.getElementById('mode');"
        " return [[m.dataset.mode, getComputedStyle(m).backgroundColor],"
        " [...document.querySelectorAll('#timeline-legend span')].map((s) =>"
        " [s.title, getComputedStyle(s.querySelector('i')).backgroundColor])]; }")
    return (badge[0], badge[1]), [(m, c) for m, c in legend]


def _press_recovery_test(page: Any, expect: Any) -> bool:
    """Press the button; True if the server accepted it.  Outside GUIDE the button is disabled and
    the line under the controls says when it is possible; a press that races a mode change must
    be refused with a clear 409 naming GUIDE."""
    if page.locator("#recovery-test").is_disabled():
        expect(page.locator("#controls-why")).to_contain_text("while guiding the USV")
        return False
    page.evaluate("document.getElementById('message').textContent = ''")
    page.click("#recovery-test")
    msg = page.locator("#message")
    expect(msg).to_contain_text(re.compile(r"Recovery test (failed|accepted)"))
    text = msg.inner_text()
    if "accepted" in text:
        return True
    assert "refused (409)" in text and "GUIDE" in text, f"unclear refusal message: {text!r}"
    return False


@pytest.fixture
def browser_stack() -> None:
    require_browser_stack()


@pytest.fixture
def server(tmp_path: Path) -> Iterator[dict[str, Any]]:
    """A real ``auslun serve`` on free loopback ports with a fresh data dir, at 20x speed."""
    with served(tmp_path, "--speed", "20") as s:
        yield s


def test_console_end_to_end(browser_stack: None, server: dict[str, Any]) -> None:
    from playwright.sync_api import expect, sync_playwright

    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    page_errors: list[str] = []
    with sync_playwright() as pw:
        ctx = pw.chromium.launch_persistent_context(
            str(server["data_dir"].parent / "chromium-profile"), executable_path=str(CHROMIUM), headless=True,
            args=CHROMIUM_ARGS, viewport={"width": 1500, "height": 950})
        page = ctx.new_page()
        page.on("pageerror", lambda exc: page_errors.append(str(exc)))
        ok = False
        try:
            page.set_default_timeout(15_000)
            expect.set_options(timeout=15_000)
            page.goto(server["url"], wait_until="domcontentloaded")
            page.wait_for_function("() => window.auslun !== undefined && window.L !== undefined && !!window.L.PM")
            expect(page.locator("#map")).to_be_visible()
            expect(page.locator("#server-status")).to_contain_text("ok")
            expect(page.locator("iframe#viser")).to_be_attached()

            # the UAV and its yaw sector
            page.fill("#mission-name", "e2e console mission")
            page.fill("#uav-x", "0")
            page.fill("#uav-y", "0")
            page.fill("#uav-z", "7.5")
            page.fill("#yaw-center", "90")  # a compass bearing: east
            page.fill("#yaw-span", "180")

            # draw the polygon: four clicks, then the first vertex again to finish the shape
            page.evaluate("window.auslun.map.fitBounds([[-450, -100], [450, 900]])")
            page.wait_for_timeout(300)
            clicks = _map_click_points(page, POLYGON_M)
            page.click("#draw-polygon")
            for x, y in clicks:
                page.mouse.click(x, y)
                page.wait_for_timeout(120)
            page.mouse.click(*clicks[0])
            expect(page.locator("#polygon-info")).to_contain_text("4 vertices")

            # live preview: total and baseline times, the sweeps drawn as red arcs
            number = re.compile(r"^\d+(\.\d+)? s$")
            expect(page.locator("#preview-total")).to_have_text(number, timeout=20_000)
            expect(page.locator("#preview-baseline")).to_have_text(number)
            total = float(page.inner_text("#preview-total").split()[0])
            baseline = float(page.inner_text("#preview-baseline").split()[0])
            assert 0 < total <= baseline * 1.001, (total, baseline)
            assert page.locator('#map path[stroke="#e03131"]').count() > 0, "no sweep arcs drawn"

            # API errors are shown: 422 names the field, 401 without the token
            page.fill("#uav-z", "0")
            expect(page.locator("#message")).to_contain_text("422")
            expect(page.locator("#message")).to_contain_text("uav.z")
            page.fill("#uav-z", "7.5")
            expect(page.locator("#preview-total")).to_have_text(number, timeout=20_000)
            page.fill("#token", "")
            page.click("#save")
            expect(page.locator("#message")).to_contain_text("401")

            # the token, kept in localStorage, then save
            page.fill("#token", server["token"])
            assert page.evaluate("localStorage.getItem('auslun.token')") == server["token"]
            page.click("#save")
            expect(page.locator("#message")).to_contain_text("saved (id")
            missions = _get_json(server["url"] + "api/missions")
            assert [m["name"] for m in missions] == ["e2e console mission"]
            mission = _get_json(server["url"] + f"api/missions/{missions[0]['id']}")["mission"]
            assert len(mission["polygon"]) == 4
            for (x, y), (px, py) in zip(sorted(mission["polygon"]), sorted(POLYGON_M), strict=True):
                assert abs(x - px) < 15 and abs(y - py) < 15, (mission["polygon"], POLYGON_M)

            # the target template: a good image is stored and shown, a flat one refused with the reason
            import cv2
            import numpy as np

            tpl = np.random.default_rng(3).integers(0, 255, (30, 80, 3), dtype=np.uint8)
            page.set_input_files("#tpl-target-file", files=[{"name": "target.png", "mimeType": "image/png",
                                                              "buffer": cv2.imencode(".png", tpl)[1].tobytes()}])
            expect(page.locator("#message")).to_contain_text("target template target.png (80×30 px) is stored")
            expect(page.locator("#tpl-target-img")).to_be_visible()
            expect(page.locator("#tpl-target-info")).to_contain_text("80×30 px")
            flat = cv2.imencode(".png", np.full((30, 80, 3), 90, np.uint8))[1].tobytes()
            page.set_input_files("#tpl-usv-file", files=[{"name": "flat.png", "mimeType": "image/png",
                                                           "buffer": flat}])
            expect(page.locator("#message")).to_contain_text("422")
            expect(page.locator("#message")).to_contain_text("flat image")
            expect(page.locator("#tpl-usv-info")).to_have_text("none")
            stored = _get_json(server["url"] + f"api/missions/{missions[0]['id']}/templates")
            assert [t["identity"] for t in stored] == ["target"]

            # start a run and see SEARCH (at 20x it may already have moved on: the timeline keeps it)
            page.fill("#seed", str(SEED))
            expect(page.locator("#token-status")).to_have_text("token accepted")
            expect(page.locator("#start")).to_be_enabled()
            expect(page.locator("#abort")).to_be_disabled()
            page.click("#start")
            expect(page.locator("#message")).to_contain_text("started")
            expect(page.locator("#timeline-legend")).to_contain_text("Searching")
            expect(page.locator("#mode")).not_to_have_attribute("data-mode", "IDLE")
            # the badge and the legend take their colours from the served mode list
            colours = {m["name"]: _rgb(m["colour"]) for m in _get_json(server["url"] + "api/config")["modes"]}
            (badge_mode, badge_colour), legend = _mode_colours(page)
            assert badge_colour == colours[badge_mode], (badge_mode, badge_colour)
            assert legend and all(colours[m] == c for m, c in legend), legend

            # the recovery test outside GUIDE: refused, with the reason on screen
            msg = page.locator("#message")
            triggered = _press_recovery_test(page, expect)

            # a second start is not possible while the run is active (and the server refuses it)
            expect(page.locator("#start")).to_be_disabled()
            expect(page.locator("#abort")).to_be_enabled()
            second = page.evaluate("async (t) => (await fetch('api/runs', {method: 'POST', headers: {"
                                   "'Content-Type': 'application/json', Authorization: 'Bearer ' + t}, body: "
                                   "JSON.stringify({mission_id: window.auslun.state.missionId, seed: 1})})).status",
                                   server["token"])
            assert second == 409, second

            # ... and during GUIDE: accepted, and the supervisor goes to RECOVER_USV
            deadline = time.monotonic() + GUIDE_WAIT_S
            while not triggered and time.monotonic() < deadline:
                try:
                    expect(page.locator("#mode")).to_have_attribute("data-mode", "GUIDE", timeout=1_000)
                    expect(page.locator("#recovery-test")).to_be_enabled(timeout=1_000)
                except AssertionError:
                    continue
                triggered = _press_recovery_test(page, expect)
            assert triggered, (f"the run did not reach GUIDE in {GUIDE_WAIT_S} s (modes seen: "
                               f"{page.inner_text('#timeline-legend')!r}, mode {page.inner_text('#mode')!r})")
            expect(page.locator("#timeline-legend")).to_contain_text("Recovering the USV", timeout=20_000)

            # abort asks first, saying what the USV will do; "keep running" keeps it running
            page.click("#abort")
            expect(page.locator("#abort-dialog")).to_be_visible()
            expect(page.locator("#abort-text")).to_contain_text("USV")
            page.click("#abort-cancel")
            expect(page.locator("#abort-dialog")).to_be_hidden()
            assert _get_json(server["url"] + "api/runs")[-1]["status"] == "running"
            page.click("#abort")
            page.click("#abort-confirm")
            expect(msg).to_contain_text("Abort sent")
            expect(page.locator("#mode")).to_have_text("Aborted")
            expect(page.locator("#events")).not_to_be_empty()
            runs = _get_json(server["url"] + "api/runs")
            assert runs and runs[-1]["status"] in ("aborted", "running"), runs
            page.wait_for_timeout(300)
            ok = True
        finally:
            name = "console.png" if ok else "console-failure.png"
            try:
                page.screenshot(path=str(ARTIFACTS / name), full_page=True)
            finally:
                ctx.close()
    assert not page_errors, f"JavaScript errors in the console: {page_errors}"


def test_console_takes_modes_and_defaults_from_the_server(browser_stack: None, server: dict[str, Any]) -> None:
    """The console shows what GET /api/config serves: here a served colour and two defaults are
    changed on the way to the browser, and the console follows them."""
    from playwright.sync_api import expect, sync_playwright

    served = _get_json(server["url"] + "api/config")
    assert [m["name"] for m in served["modes"]][:2] == ["IDLE", "SEARCH"]
    altered = json.loads(json.dumps(served))
    altered["modes"][0]["colour"] = "#123456"  # IDLE
    altered["defaults"]["uav"]["z"] = 9.25
    altered["defaults"]["pod"]["hfov_max_deg"] = 55.5
    page_errors: list[str] = []
    with sync_playwright() as pw:
        ctx = pw.chromium.launch_persistent_context(
            str(server["data_dir"].parent / "chromium-profile-config"), executable_path=str(CHROMIUM),
            headless=True, args=CHROMIUM_ARGS, viewport={"width": 1500, "height": 950})
        try:
            page = ctx.new_page()
            page.on("pageerror", lambda exc: page_errors.append(str(exc)))
            page.set_default_timeout(15_000)
            expect.set_options(timeout=15_000)
            page.route("**/api/config", lambda route: route.fulfill(json=altered))
            page.goto(server["url"], wait_until="domcontentloaded")
            page.wait_for_function("() => window.auslun !== undefined && window.auslun.config.modes.length > 0")
            expect(page.locator("#mode")).to_have_text("Idle")
            assert _mode_colours(page)[0] == ("IDLE", _rgb("#123456"))
            expect(page.locator("#uav-z")).to_have_value("9.25")
            expect(page.locator("#yaw-span")).to_have_value(f"{served['defaults']['search']['yaw_span_deg']:g}")
            centre_ccw = served["defaults"]["search"]["yaw_center_deg"]  # the form shows it as a compass bearing
            expect(page.locator("#yaw-center")).to_have_value(f"{(90.0 - centre_ccw) % 360.0:g}")
            expect(page.locator("#adv-pod-hfov_max_deg")).to_have_attribute("placeholder", "55.5")
            expect(page.locator("#adv-pod-hfov_min_deg")).to_have_attribute(
                "placeholder", f"{served['defaults']['pod']['hfov_min_deg']:g}")
            expect(page.locator("#adv-search-ring_overlap")).to_have_attribute(
                "placeholder", f"{served['defaults']['search']['ring_overlap']:g}")
        finally:
            ctx.close()
    assert not page_errors, f"JavaScript errors in the console: {page_errors}"

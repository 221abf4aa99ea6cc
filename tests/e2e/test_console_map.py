"""The console's map tells the truth of the plan, in a real browser against a real ``auslun serve``.

Debian's chromium (``/usr/bin/chromium``) driven by the ``playwright`` Python package; never
``playwright install``.  Missing pieces make the test fail (not skip), as in test_console.py.

The walk: draw a triangle (whose ring centre arc misses it) and see each sweep's annular-sector
footprint drawn from ``POST /api/plan``'s ``footprints``, in their pane under the polygon, with
compass bearings in their tooltips; see the legend (every symbol), the north arrow and the
scale bar as map controls that do not move the page; load a PNG base image generated here by
its corners and by a world file, in its pane under the map, with its opacity slider, and see
that nothing was uploaded; start a run through the API (token from DATA_DIR/token) with the
target placed late in the sweep, see the searched-so-far fill grow during SEARCH, toggle the
simulator truth off and on, and let the map follow the USV once it is tracked.  A screenshot is
kept in ``tests/e2e/artifacts/``.
"""

from __future__ import annotations

import json
import re
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from support_browser import CHROMIUM, CHROMIUM_ARGS, require_browser_stack, served
from support_browser import get_json as _get_json

ROOT = Path(__file__).resolve().parents[2]
ARTIFACTS = Path(__file__).resolve().parent / "artifacts"
#: a triangle east of the UAV (at the origin), local metres: the ring's centre arc lies outside it
TRIANGLE_M = [(250.0, -300.0), (750.0, 0.0), (250.0, 300.0)]
#: the target, late in the (anticlockwise) sweep: SEARCH lasts ~36 s of mission time, GUIDE at ~50 s
TARGET_M = (350.0, 150.0)
SPEED = 4.0
LEGEND_SYMBOLS = {"uav", "polygon", "sector", "footprint", "sweep", "run-footprint", "searched", "searched-earlier",
                  "pod", "target", "target-ellipse", "usv", "track", "nav", "intercept", "truth", "grid", "base"}


def _post_json(url: str, body: Any, token: str) -> Any:
    req = urllib.request.Request(url, data=json.dumps(body).encode(), method="POST",  # noqa: S310 - loopback
                                 headers={"Content-Type": "application/json", "Authorization": f"Bearer {token}"})
    with urllib.request.urlopen(req, timeout=10) as resp:  # noqa: S310 - loopback only
        return json.loads(resp.read())


def _map_points(page: Any, points_m: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Page pixels of local-metre points (x east -> lng, y north -> lat) on the Leaflet map."""
    box = page.locator("#map").bounding_box()
    pts = page.evaluate("(pts) => pts.map(([x, y]) => { const p = window.auslun.map.latLngToContainerPoint([y, x]);"
                        " return [p.x, p.y]; })", [list(p) for p in points_m])
    return [(box["x"] + px, box["y"] + py) for px, py in pts]


def _boxes(page: Any, selectors: list[str]) -> list[tuple[float, float, float, float]]:
    out = []
    for sel in selectors:
        b = page.locator(sel).bounding_box()
        out.append((round(b["x"]), round(b["y"]), round(b["width"]), round(b["height"])))
    return out


def _inside(inner: dict[str, float], outer: dict[str, float]) -> bool:
    return (outer["x"] - 1 <= inner["x"] and inner["x"] + inner["width"] <= outer["x"] + outer["width"] + 1
            and outer["y"] - 1 <= inner["y"] and inner["y"] + inner["height"] <= outer["y"] + outer["height"] + 1)


def _png(width: int, height: int) -> bytes:
    import cv2
    import numpy as np

    img = np.zeros((height, width, 3), np.uint8)
    img[:, :, 2] = np.linspace(0, 255, width, dtype=np.uint8)[None, :]  # red grows eastwards
    img[: height // 2, :, 1] = 200  # the northern half green
    ok, buf = cv2.imencode(".png", img)
    assert ok
    return bytes(buf.tobytes())


def _searched(page: Any) -> tuple[int, float, int]:
    """(segment, swept fraction, full searched sectors drawn) from the legend and the map."""
    seg, frac = page.evaluate("() => { const e = document.getElementById('searched-status');"
                              " return [e.dataset.segment, e.dataset.fraction]; }")
    n = page.locator(".leaflet-searched-pane path.auslun-searched").count()
    return (int(seg), float(frac), n) if seg not in ("", None) else (-1, 0.0, n)


@pytest.fixture
def browser_stack() -> None:
    require_browser_stack()


@pytest.fixture
def server(tmp_path: Path) -> Iterator[dict[str, Any]]:
    """A real ``auslun serve`` on free loopback ports with a fresh data dir, at SPEED x."""
    with served(tmp_path, "--speed", str(SPEED)) as s:
        yield s


def test_map_tells_the_truth_of_the_plan(browser_stack: None, server: dict[str, Any]) -> None:
    from playwright.sync_api import expect, sync_playwright

    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    page_errors: list[str] = []
    requests: list[tuple[str, str]] = []
    with sync_playwright() as pw:
        ctx = pw.chromium.launch_persistent_context(
            str(server["data_dir"].parent / "chromium-profile-map"), executable_path=str(CHROMIUM), headless=True,
            args=CHROMIUM_ARGS, viewport={"width": 1500, "height": 950})
        page = ctx.new_page()
        page.on("pageerror", lambda exc: page_errors.append(str(exc)))
        page.on("request", lambda r: requests.append((r.method, r.url)))
        ok = False
        try:
            page.set_default_timeout(15_000)
            expect.set_options(timeout=15_000)
            page.goto(server["url"], wait_until="domcontentloaded")
            page.wait_for_function("() => window.auslun !== undefined && window.auslun.config.modes.length > 0")
            page.fill("#token", server["token"])
            page.fill("#mission-name", "e2e map mission")
            for sel, v in (("#uav-x", "0"), ("#uav-y", "0"), ("#uav-z", "7.5"), ("#yaw-center", "90"),
                           ("#yaw-span", "180")):
                page.fill(sel, v)

            # ---- the map's controls: overlays of the map, not page layout
            layout = ["#map", "#editor", "#runpanel", "#topbar"]
            before = _boxes(page, layout)
            map_box = page.locator("#map").bounding_box()
            for sel in ("#map-legend", "#north-arrow", ".leaflet-control-scale", "#map-toggles", "#base-layer",
                        "#searched-status"):
                expect(page.locator(sel)).to_be_visible()
                assert _inside(page.locator(sel).bounding_box(), map_box), f"{sel} is not over the map"
            assert page.evaluate("getComputedStyle(document.getElementById('map-legend')).borderTopStyle") == "solid", \
                "css/map.css is not applied"
            expect(page.locator("#north-arrow")).to_contain_text("N")
            expect(page.locator(".leaflet-control-scale-line")).to_have_text(re.compile(r"^\d+ (m|km)$"))
            expect(page.locator("#map-legend li").first).to_be_hidden()  # folded: the map stays free
            # (the scale bar's width follows the zoom: it is not among them)
            controls = ["#map-legend", "#north-arrow", "#map-toggles", "#base-layer"]
            placed = _boxes(page, controls)
            page.click("#legend-toggle")
            expect(page.locator("#map-legend li").first).to_be_visible()
            assert _inside(page.locator("#legend-panel").bounding_box(), map_box)
            assert _boxes(page, controls) == placed, "opening the legend moved a control"
            symbols = set(page.evaluate(
                "[...document.querySelectorAll('#map-legend li')].map((l) => l.dataset.symbol)"))
            assert symbols == LEGEND_SYMBOLS, symbols ^ LEGEND_SYMBOLS
            expect(page.locator("#map-legend li[data-symbol=truth]")).to_contain_text("simulator truth")
            expect(page.locator("#map-legend li[data-symbol=truth]")).to_contain_text("unknown to the GCS")
            expect(page.locator("#map-legend")).to_contain_text("clockwise from north")
            page.click("#legend-toggle")
            expect(page.locator("#map-legend li").first).to_be_hidden()

            # ---- compass bearings at the edge: CCW from east in, degrees true out
            bearings = page.evaluate("async () => { const c = await import('./js/compass.js');"
                                     " return [0, 90, -90, 180, 30].map((a) => c.bearingText(a)); }")
            assert bearings == ["090° T", "000° T", "180° T", "270° T", "060° T"], bearings

            # ---- a triangle drawn by clicks: footprints as annular sectors, under the polygon
            page.evaluate("window.auslun.map.fitBounds([[-450, -100], [450, 900]])")
            page.wait_for_timeout(300)
            clicks = _map_points(page, TRIANGLE_M)
            page.click("#draw-polygon")
            for x, y in clicks:
                page.mouse.click(x, y)
                page.wait_for_timeout(120)
            page.mouse.click(*clicks[0])
            expect(page.locator("#polygon-info")).to_contain_text("3 vertices")
            page.wait_for_function("() => window.auslun.state.lastPlan && window.auslun.state.lastPlan.footprints",
                                   timeout=20_000)
            plan = page.evaluate("window.auslun.state.lastPlan")
            fps = plan["footprints"]
            assert len(fps) > 0 and plan["coverage_fraction"] >= 0.999
            footprint_paths = page.locator(".leaflet-footprint-pane path.auslun-footprint")
            expect(footprint_paths).to_have_count(len(fps))
            expect(page.locator(".leaflet-overlay-pane path.auslun-sweep")).to_have_count(len(fps))
            # each drawn sector spans its band: the outline's pixels run from near to far range
            span = page.evaluate(
                "() => { const m = window.auslun.map; const out = [];"
                " m.eachLayer((l) => { if (l.options && l.options.className === 'auslun-footprint') {"
                "   const r = l.getLatLngs()[0].map((p) => Math.hypot(p.lat, p.lng));"
                "   out.push([Math.min(...r), Math.max(...r), l.getTooltip().getContent()]); } });"
                " return out; }")
            near_far = sorted((f["near_m"], f["far_m"]) for f in fps)
            drawn = sorted((a, b) for a, b, _ in span)
            assert len(drawn) == len(near_far)
            # each API band has its drawn sector (matched by nearest band: two bands of nearly the same
            # near range may sort either way)
            assert all(min(max(abs(a - c), abs(b - d)) for a, b in drawn) < 0.05 for c, d in near_far), (
                drawn, near_far)
            assert all("° T" in tip and "footprint" in tip for _, _, tip in span), [tip for _, _, tip in span]
            # the sectors overlap the polygon on screen (the centre arc of the ring lies outside it)
            poly_box = page.locator('.leaflet-overlay-pane path[stroke="#0b4f8a"][fill="#4dabf7"]').bounding_box()
            hits = sum(1 for i in range(len(fps)) if _overlaps(footprint_paths.nth(i).bounding_box(), poly_box))
            assert hits == len(fps)
            # the map takes the mouse through a footprint: its tooltip (bearings), and a click starts a vertex
            (fx, fy), = _map_points(page, [(200.0, 0.0)])  # in the band, outside the triangle
            assert page.evaluate("([x, y]) => document.elementFromPoint(x, y).classList.contains('auslun-footprint')",
                                 [fx, fy])
            page.mouse.move(fx, fy)
            expect(page.locator(".leaflet-tooltip")).to_contain_text("° T")
            page.click("#draw-polygon")
            page.mouse.click(fx, fy)
            assert page.evaluate("window.auslun.map.pm.Draw.Polygon._layer.getLatLngs().length") == 1
            page.click("#draw-polygon")  # drawing off again
            expect(page.locator("#polygon-info")).to_contain_text("3 vertices")
            z = page.evaluate("['basePane', 'footprintPane', 'searchedPane', 'overlayPane'].map((p) =>"
                              " Number(getComputedStyle(window.auslun.map.getPane(p)).zIndex))")
            assert z == sorted(z) and z[-1] == 400, z

            # ---- a base image from a local PNG: by its corners, then by a world file
            page.click("#base-toggle")
            assert _inside(page.locator("#base-panel").bounding_box(), map_box)
            for sel, v in (("#base-west", "-500"), ("#base-east", "900"), ("#base-south", "-600"),
                           ("#base-north", "600")):
                page.fill(sel, v)
            png = _png(64, 48)
            page.set_input_files("#base-file", files=[{"name": "chart.png", "mimeType": "image/png", "buffer": png}])
            img = page.locator(".leaflet-base-pane img.auslun-base-image")
            expect(img).to_have_count(1)
            expect(page.locator("#base-status")).to_contain_text("chart.png (64×48 px)")
            assert img.get_attribute("src").startswith("blob:")
            assert page.evaluate("document.querySelector('img.auslun-base-image').naturalWidth") == 64
            corners = _map_points(page, [(-500.0, 600.0), (900.0, -600.0)])
            b = img.bounding_box()
            assert abs(b["x"] - corners[0][0]) < 2 and abs(b["y"] - corners[0][1]) < 2, (b, corners)
            assert abs(b["x"] + b["width"] - corners[1][0]) < 2 and abs(b["y"] + b["height"] - corners[1][1]) < 2
            page.locator("#base-opacity").fill("0.3")
            expect(img).to_have_css("opacity", "0.3")
            # world file: 10 m pixels, the upper-left pixel's centre at (-495, 595): x -500..140, y 120..600
            page.set_input_files("#base-world", files=[{"name": "chart.pgw", "mimeType": "text/plain",
                                                         "buffer": b"10\n0\n0\n-10\n-495\n595\n"}])
            expect(page.locator("#base-east")).to_have_value("140")
            expect(page.locator("#base-south")).to_have_value("120")
            expect(page.locator("#base-status")).to_contain_text("x -500…140 m, y 120…600 m")
            assert _boxes(page, controls) == placed, "the base image form moved a control"
            page.click("#base-toggle")
            expect(page.locator("#base-panel")).to_be_hidden()
            assert _boxes(page, layout) == before, "the map's controls moved the page layout"

            # ---- save (the console), start the run (the API), the searched area grows during SEARCH
            page.click("#save")
            expect(page.locator("#message")).to_contain_text("saved (id")
            mission_id = _get_json(server["url"] + "api/missions")[0]["id"]
            run = _post_json(server["url"] + "api/runs", {"mission_id": mission_id, "seed": 1, "scenario": {
                "target": {"x": TARGET_M[0], "y": TARGET_M[1]}}}, server["token"])
            expect(page.locator("#run-info")).to_contain_text(run["id"])
            run_fp = page.locator(".leaflet-footprint-pane path.auslun-run-footprint")
            expect(run_fp).to_have_count(len(fps))
            page.wait_for_function("() => document.getElementById('searched-status').dataset.segment !== ''")
            expect(page.locator("#mode")).to_have_attribute("data-mode", "SEARCH")
            first = _searched(page)
            page.wait_for_timeout(2500)
            second = _searched(page)
            expect(page.locator("#mode")).to_have_attribute("data-mode", "SEARCH")
            assert (second[0], second[1]) > (first[0], first[1]), (first, second)
            assert second[2] > first[2] or second[1] > first[1], (first, second)
            assert second[2] >= second[0], "a finished segment is not filled"
            expect(page.locator("#searched-status")).to_contain_text(f"of {len(fps)} segments")

            # ---- simulator truth: labelled, and toggled off and on
            truth = page.locator(".leaflet-overlay-pane path.auslun-truth")
            expect(truth).to_have_count(2)
            expect(page.locator(".auslun-truth-label").first).to_contain_text("simulator truth")
            expect(page.locator("#truth-note")).to_be_hidden()
            assert _boxes(page, controls[1:]) == placed[1:], "a run's start moved a control"
            page.uncheck("#show-truth")
            expect(truth).to_have_count(0)
            expect(page.locator(".auslun-truth-label")).to_have_count(0)
            page.check("#show-truth")
            expect(truth).to_have_count(2)

            # ---- follow USV: once the USV is tracked, the map keeps it in view
            expect(page.locator("path.auslun-usv")).to_have_count(1, timeout=40_000)
            page.evaluate("window.auslun.map.setView([4000, -4000], 0, { animate: false })")
            page.check("#follow-usv")
            page.wait_for_timeout(800)
            assert page.evaluate("(() => { const u = window.auslun.state.live.usv;"
                                 " return window.auslun.map.getBounds().contains([u.y_m, u.x_m]); })()")
            page.uncheck("#follow-usv")
            page.evaluate("window.auslun.map.setView([4000, -4000], 0, { animate: false })")
            page.wait_for_timeout(800)
            assert not page.evaluate("(() => { const u = window.auslun.state.live.usv;"
                                     " return window.auslun.map.getBounds().contains([u.y_m, u.x_m]); })()")
            page.evaluate("window.auslun.map.fitBounds([[-450, -100], [450, 900]])")
            page.check("#follow-usv")
            page.wait_for_timeout(500)
            _post_json(server["url"] + f"api/runs/{run['id']}/abort", {}, server["token"])
            expect(page.locator("#mode")).to_have_attribute("data-mode", "ABORTED")
            ok = True
        finally:
            name = "console-map.png" if ok else "console-map-failure.png"
            try:
                page.screenshot(path=str(ARTIFACTS / name), full_page=True)
            finally:
                ctx.close()
    assert not page_errors, f"JavaScript errors in the console: {page_errors}"
    # nothing from or to anywhere but this server (the base image stayed in the browser)
    foreign = [(m, u) for m, u in requests if not (u.startswith(server["url"]) or u.startswith(("blob:", "data:")))]
    assert not foreign, foreign
    assert not any(m != "GET" and "chart" in u for m, u in requests)
    posts = [u for m, u in requests if m not in ("GET", "HEAD")]
    assert all(u.startswith(server["url"] + "api/") for u in posts), posts


def _overlaps(a: dict[str, float] | None, b: dict[str, float] | None) -> bool:
    assert a is not None and b is not None
    return not (a["x"] + a["width"] < b["x"] or b["x"] + b["width"] < a["x"]
                or a["y"] + a["height"] < b["y"] or b["y"] + b["height"] < a["y"])

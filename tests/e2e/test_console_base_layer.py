"""GeoTIFF and MBTiles base images through the console's file picker, in chromium against a real
``auslun serve``.

The operator gives the mission's geographic origin (the Import fields), opens the base-image
panel and picks a GeoTIFF (EPSG:4326, written here with tifffile), then an MBTiles file (written
here with sqlite3).  Each goes to ``POST /api/base-layer``; the image overlay's bounds on the map
must be the file's corners in local metres computed independently (tests/support_geo.py:
pymap3d, the slippy-tile formulas) to within a metre, and the drawn image must sit on those
corners on screen.  A TIFF that is not a GeoTIFF and a file picked without the origin are refused
with the reason shown (the server's 422 detail naming ``file``), leaving the shown image alone.
No request leaves the server; axe-core finds no serious violation with the panel open.
Debian's chromium via the ``playwright`` package (never ``playwright install``), loopback only.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import tifffile
from support_browser import AXE, CHROMIUM, CHROMIUM_ARGS, inject_axe, require_browser_stack, served
from support_geo import ORIGIN, enu_bounds, geokeys, tile_lonlat, write_geotiff, write_mbtiles

ROOT = Path(__file__).resolve().parents[2]
ARTIFACTS = Path(__file__).resolve().parent / "artifacts"
#: a 5 km x 4.4 km lon/lat box around the origin
BOX = (54.58, 24.45, 54.63, 24.49)
MARKER = (54.6102, 24.4741)

_OVERLAY_BOUNDS = """() => { let b = null;
  window.auslun.map.eachLayer((l) => { if (l instanceof L.ImageOverlay && l.options.className === 'auslun-base-image')
    b = l.getBounds(); });
  return b && [b.getWest(), b.getSouth(), b.getEast(), b.getNorth()]; }"""


def _map_points(page: Any, points_m: list[tuple[float, float]]) -> list[tuple[float, float]]:
    box = page.locator("#map").bounding_box()
    pts = page.evaluate("(pts) => pts.map(([x, y]) => { const p = window.auslun.map.latLngToContainerPoint([y, x]);"
                        " return [p.x, p.y]; })", [list(p) for p in points_m])
    return [(box["x"] + px, box["y"] + py) for px, py in pts]


def _on_screen(page: Any, bounds: tuple[float, ...]) -> float:
    """How far (px) the drawn base image's box is from the map's place of ``bounds``."""
    w, s, e, n = bounds
    page.evaluate("(b) => window.auslun.map.fitBounds([[b[1], b[0]], [b[3], b[2]]], { animate: false })", list(bounds))
    page.wait_for_timeout(300)
    (x0, y0), (x1, y1) = _map_points(page, [(w, n), (e, s)])
    b = page.locator(".leaflet-base-pane img.auslun-base-image").bounding_box()
    return max(abs(b["x"] - x0), abs(b["y"] - y0), abs(b["x"] + b["width"] - x1), abs(b["y"] + b["height"] - y1))


def _axe(page: Any) -> list[dict[str, Any]]:
    inject_axe(page, AXE)
    result: dict[str, Any] = page.evaluate("async () => await axe.run(document, {resultTypes: ['violations']})")
    return [v for v in result["violations"] if v.get("impact") in ("serious", "critical")]


@pytest.fixture
def browser_stack() -> None:
    require_browser_stack(axe=True)


@pytest.fixture
def server(tmp_path: Path) -> Iterator[dict[str, Any]]:
    """A real ``auslun serve`` on free loopback ports with a fresh data dir."""
    with served(tmp_path, ) as s:
        yield s


def test_geotiff_and_mbtiles_through_the_file_picker(browser_stack: None, server: dict[str, Any],
                                                     tmp_path: Path) -> None:
    from playwright.sync_api import expect, sync_playwright

    w, s, e, n = BOX
    img = np.zeros((440, 500, 3), np.uint8)
    img[:, :, 1] = 150
    tif = write_geotiff(tmp_path / "ortho.tif", img, keys=geokeys(2, 4326), photometric="rgb",
                        scale=((e - w) / 500, (n - s) / 440, 0), tie=(0, 0, 0, w, n, 0)).read_bytes()
    tif_want = enu_bounds(lambda a, b: (n - b * (n - s), w + a * (e - w)))
    ranges = write_mbtiles(tmp_path / "chart.mbtiles", (13, 14, 15), BOX, MARKER)
    x0, x1, y0, y1 = ranges[15]  # the finest zoom: 5 km in ~2100 px, within the 4096 px budget
    mbt_want = enu_bounds(lambda a, b: tuple(reversed(tile_lonlat(x0 + a * (x1 + 1 - x0), y0 + b * (y1 + 1 - y0),
                                                                  15))))
    plain = tmp_path / "scan.tif"
    tifffile.imwrite(plain, img)

    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    page_errors: list[str] = []
    requests: list[tuple[str, str]] = []
    with sync_playwright() as pw:
        ctx = pw.chromium.launch_persistent_context(str(tmp_path / "chromium-base-layer"),
                                                    executable_path=str(CHROMIUM), headless=True, args=CHROMIUM_ARGS,
                                                    viewport={"width": 1500, "height": 950})
        page = ctx.new_page()
        page.on("pageerror", lambda exc: page_errors.append(str(exc)))
        page.on("request", lambda r: requests.append((r.method, r.url)))
        ok = False
        try:
            page.set_default_timeout(20_000)
            expect.set_options(timeout=20_000)
            page.goto(server["url"], wait_until="domcontentloaded")
            page.wait_for_function("() => window.auslun !== undefined && window.auslun.config.modes.length > 0")
            page.fill("#token", server["token"])
            page.wait_for_function("() => window.auslun.state.tokenOk === true")
            page.click("#base-toggle")
            expect(page.locator("#base-panel")).to_be_visible()
            img_el = page.locator(".leaflet-base-pane img.auslun-base-image")

            # without the origin a GeoTIFF cannot be placed: said so, nothing sent
            page.set_input_files("#base-file", files=[{"name": "ortho.tif", "mimeType": "image/tiff", "buffer": tif}])
            expect(page.locator("#message")).to_contain_text("give the mission's origin first")
            expect(img_el).to_have_count(0)
            assert not any("base-layer" in u for _, u in requests)

            for sel, v in (("#origin-lat", ORIGIN[0]), ("#origin-lon", ORIGIN[1]), ("#origin-alt", ORIGIN[2])):
                page.fill(sel, str(v))

            # ---- the GeoTIFF
            t0 = time.monotonic()
            page.set_input_files("#base-file", files=[{"name": "ortho.tif", "mimeType": "image/tiff", "buffer": tif}])
            expect(page.locator("#base-status")).to_contain_text("EPSG:4326")
            print(f"GeoTIFF placed in {time.monotonic() - t0:.2f} s")
            expect(img_el).to_have_count(1)
            assert img_el.get_attribute("src").startswith("blob:")
            expect(page.locator("#message")).to_contain_text("placed by the server")
            got = page.evaluate(_OVERLAY_BOUNDS)
            off = max(abs(a - b) for a, b in zip(got, tif_want, strict=True))
            print(f"GeoTIFF overlay bounds {got} vs {tif_want}: {off:.3f} m")
            assert off < 1.0, (got, tif_want)
            assert _on_screen(page, tif_want) < 2.0
            assert page.evaluate("document.querySelector('img.auslun-base-image').naturalWidth") > 400

            # ---- a TIFF that is no GeoTIFF: the server's reason, the GeoTIFF stays
            page.set_input_files("#base-file", files=[{"name": "scan.tif", "mimeType": "image/tiff",
                                                        "buffer": plain.read_bytes()}])
            expect(page.locator("#message")).to_contain_text("invalid input (422)")
            expect(page.locator("#message")).to_contain_text("file: a TIFF but not a GeoTIFF")
            expect(page.locator("#base-status")).to_contain_text("not loaded")
            expect(img_el).to_have_count(1)
            assert page.evaluate(_OVERLAY_BOUNDS) == got

            # ---- the MBTiles file replaces it
            t0 = time.monotonic()
            page.set_input_files("#base-file", files=[{"name": "chart.mbtiles", "mimeType": "application/x-sqlite3",
                                                        "buffer": (tmp_path / "chart.mbtiles").read_bytes()}])
            expect(page.locator("#base-status")).to_contain_text("zoom 15")
            print(f"MBTiles placed in {time.monotonic() - t0:.2f} s")
            expect(img_el).to_have_count(1)
            got = page.evaluate(_OVERLAY_BOUNDS)
            off = max(abs(a - b) for a, b in zip(got, mbt_want, strict=True))
            print(f"MBTiles overlay bounds {got} vs {mbt_want}: {off:.3f} m")
            assert off < 1.0, (got, mbt_want)
            assert _on_screen(page, mbt_want) < 2.0
            assert abs(float(page.input_value("#base-east")) - mbt_want[2]) < 0.01  # the corners shown
            page.locator("#base-opacity").fill("0.4")
            expect(img_el).to_have_css("opacity", "0.4")

            violations = _axe(page)
            summary = [(v["id"], v["impact"], [nd["target"] for nd in v["nodes"]][:5]) for v in violations]
            assert not summary, f"axe-core violations (serious/critical) with the base panel open: {summary}"
            ok = True
        finally:
            name = "console-base-layer.png" if ok else "console-base-layer-failure.png"
            try:
                page.screenshot(path=str(ARTIFACTS / name), full_page=True)
            finally:
                ctx.close()
    assert not page_errors, f"JavaScript errors in the console: {page_errors}"
    foreign = [(m, u) for m, u in requests if not (u.startswith(server["url"]) or u.startswith(("blob:", "data:")))]
    assert not foreign, foreign
    posts = [u for m, u in requests if m == "POST"]
    assert len([u for u in posts if "/api/base-layer?" in u]) == 3, posts
    assert all("origin_lat=24.4672" in u and "origin_lon=54.6031" in u for u in posts if "base-layer" in u), posts

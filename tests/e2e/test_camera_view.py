"""The console's camera view in a real browser against a real ``auslun serve`` on the simulator.

Debian's chromium (``/usr/bin/chromium``) driven by the ``playwright`` Python package (never
``playwright install``), as in ``test_console.py``; a server of its own at real time
(``--speed 1``: the simulator's 10 frames/s) with ``--video-view-fps 10``.  A run is started
over the API with the console open; the page draws the 1280x720 frames of ``/ws/video``.  Over
at least ``FRAMES`` drawn frames: every frame's boxes were drawn from the header of its own
image (``boxes_frame_id == frame_id``), the frame ids increase, boxes were drawn, and the
latency from the frame rendered (server wall time in the header) to drawn in the page is
p50 < 150 ms and p99 < 300 ms (the issue's goals on loopback).  The figures (and the CPU of
the server and of chromium over the window) are printed; a screenshot is kept in
``tests/e2e/artifacts/``.
"""

from __future__ import annotations

import json
import math
import os
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from support_browser import CHROMIUM, CHROMIUM_ARGS, require_browser_stack, served

ROOT = Path(__file__).resolve().parents[2]
ARTIFACTS = Path(__file__).resolve().parent / "artifacts"
CASES = ROOT / "auslun_core" / "cases"
SEED = 3  # the corridor case's run of this seed has the USV in view from its second second
FRAMES = 100  # drawn frames measured (>= 50: the sample), 10 s at 10 frames/s
FPS = 10
P50_MAX_MS, P99_MAX_MS = 150.0, 300.0


def _request(url: str, body: Any = None, token: str | None = None) -> Any:
    data = None if body is None else json.dumps(body).encode()
    headers = {"Content-Type": "application/json"} if data is not None else {}
    if token:
        headers["Authorization"] = f"Bearer {token}"
    req = urllib.request.Request(url, data=data, headers=headers, method="POST" if data is not None else "GET")
    with urllib.request.urlopen(req, timeout=5) as resp:  # noqa: S310 - loopback only
        return json.loads(resp.read())


def _cpu_s(pid: int) -> float:
    """User + system CPU seconds of a process (0 once it is gone)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _descendants(root: int) -> list[int]:
    """Every process under ``root`` (from /proc)."""
    children: dict[int, list[int]] = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, ValueError, IndexError):
            continue
        children.setdefault(ppid, []).append(int(d.name))
    out, todo = [], [root]
    while todo:
        for c in children.get(todo.pop(), []):
            out.append(c)
            todo.append(c)
    return out


def _chromium_cpu_s() -> float:
    total = 0.0
    for pid in _descendants(os.getpid()):
        try:
            comm = Path(f"/proc/{pid}/comm").read_text()
        except OSError:
            continue
        if "chrom" in comm:
            total += _cpu_s(pid)
    return total


def _percentile(values: list[float], q: float) -> float:
    """Nearest-rank percentile."""
    s = sorted(values)
    return s[min(len(s) - 1, max(0, math.ceil(q * len(s)) - 1))]


@pytest.fixture
def browser_stack() -> None:
    require_browser_stack()


@pytest.fixture
def server(tmp_path: Path) -> Iterator[dict[str, Any]]:
    """A real ``auslun serve`` on free loopback ports with a fresh data dir, at real time."""
    with served(tmp_path, "--speed", "1", "--video-view-fps", str(FPS)) as s:
        yield s


def test_camera_view_frames_boxes_and_latency(browser_stack: None, server: dict[str, Any]) -> None:
    from playwright.sync_api import expect, sync_playwright

    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    url, token = server["url"], server["token"]
    mission = json.loads((CASES / "corridor.json").read_text())
    mid = _request(url + "api/missions", {"mission": mission}, token)["id"]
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
            page.goto(url, wait_until="domcontentloaded")
            page.wait_for_function("() => window.auslunCamera !== undefined && window.auslunCamera.open")
            expect(page.locator("#cam-novideo")).to_contain_text("no video")
            expect(page.locator("#cam-novideo")).to_contain_text("no run")
            assert _request(url + "api/video")["frames_rendered"] == 0, "frames rendered before any run"

            _request(url + "api/runs", {"mission_id": mid, "seed": SEED}, token)
            page.wait_for_function("() => window.auslunCamera.drawn >= 1")
            cpu0, chrome0, t0 = _cpu_s(server["pid"]), _chromium_cpu_s(), time.monotonic()
            drawn0 = page.evaluate("window.auslunCamera.drawn")
            page.wait_for_function(f"() => window.auslunCamera.drawn >= {drawn0 + FRAMES}", timeout=FRAMES * 1000)
            wall = time.monotonic() - t0
            cpu, chrome = _cpu_s(server["pid"]) - cpu0, _chromium_cpu_s() - chrome0
            view = page.evaluate("({frames: window.auslunCamera.frames, skipped: window.auslunCamera.skipped,"
                                 " offscreen: window.auslunCamera.offscreen, drawn: window.auslunCamera.drawn})")
            canvas = page.evaluate("({id: document.getElementById('cam-canvas').dataset.frameId,"
                                   " boxes: document.getElementById('cam-canvas').dataset.boxesFrameId})")
            expect(page.locator("#cam-latency")).to_contain_text("latency p50")
            expect(page.locator("#cam-fov")).to_contain_text("HFOV")
            expect(page.locator("#cam-novideo")).to_be_hidden()
            feed = _request(url + "api/video")
            page.screenshot(path=str(ARTIFACTS / "camera_view.png"))
            ok = True
        finally:
            if not ok:
                try:
                    page.screenshot(path=str(ARTIFACTS / "camera_view-failure.png"))
                except Exception:  # noqa: BLE001 - the failure itself matters more
                    pass
            ctx.close()
    assert not page_errors, f"JavaScript errors in the console: {page_errors}"

    frames = [f for f in view["frames"] if f["frame_id"] > 0][-FRAMES:]
    assert len(frames) >= 50, len(frames)
    assert view["offscreen"], "the frames were not drawn by the camera worker"
    bad = [f for f in frames if not f["boxes_frame_id"] == f["image_frame_id"] == str(f["frame_id"])]
    assert not bad, f"boxes drawn from another frame's header: {bad[:5]}"
    assert canvas["id"] == canvas["boxes"], canvas
    ids = [f["frame_id"] for f in frames]
    assert all(b > a for a, b in zip(ids, ids[1:], strict=False)), ids
    assert sum(1 for f in frames if f["boxes"]) > 0, "no frame with a detection box was drawn"
    assert {(f["width"], f["height"]) for f in frames} == {(1280, 720)}
    def pct(key: str, q: float) -> float:
        return _percentile([f[key] for f in frames], q)

    p50, p99 = pct("latency_ms", 0.5), pct("latency_ms", 0.99)
    print(f"\ncamera view: {len(frames)} frames drawn in {wall:.1f} s ({len(frames) / wall:.1f} frames/s, "
          f"{view['skipped']} replaced before decoding); rendered -> drawn p50 {p50:.1f} ms, p99 {p99:.1f} ms, "
          f"max {pct('latency_ms', 1.0):.1f} ms; rendered -> received p50 {pct('received_ms', 0.5):.1f} ms, "
          f"p99 {pct('received_ms', 0.99):.1f} ms; decode in the page p50 {pct('decode_ms', 0.5):.1f} ms; "
          f"tick -> drawn p50 {pct('tick_latency_ms', 0.5):.1f} ms, p99 {pct('tick_latency_ms', 0.99):.1f} ms; "
          f"server render {feed['render_ms_mean']} ms, encode {feed['encode_ms_mean']} ms, "
          f"JPEG {feed['jpeg_kb_mean']} kB, snapshots skipped {feed['frames_skipped']}; CPU server "
          f"{100 * cpu / wall:.0f} %, chromium {100 * chrome / wall:.0f} % (of one core; {os.cpu_count()} cores, "
          f"load average {os.getloadavg()[0]:.1f})")
    assert p50 < P50_MAX_MS, f"latency p50 {p50:.1f} ms >= {P50_MAX_MS} ms"
    assert p99 < P99_MAX_MS, f"latency p99 {p99:.1f} ms >= {P99_MAX_MS} ms"

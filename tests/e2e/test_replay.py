"""The replay of a run in chromium against a real ``auslun serve``.

A synthetic 600 s run is written through the store before the server starts (its record at the
runtime's rate: a state every 1 / RECORD_RATE_HZ s, events every 5 s, a mode change at 300 s;
a camera frame every FRAME_PERIOD_S from FRAME_OFFSET_S, each a flat colour of its own with one
box), and before it one without camera frames.  The console replays it: 20 scrubs to random
times, each measured in the page from the slider's input to the frame after it was painted
(requestAnimationFrame, then a task), all under 200 ms, each showing that time's state and the
events up to it; the camera view shows the recorded frame at or just before each time (its
header's time within a record period of it, its box, its colour on screen, labelled as
recorded), the scrub -> frame drawn latency printed, and after a burst of scrubs the last one's
frame (newest wins); play at 20x advances the mission time and the frames; the idle live stream
never overwrites the replayed view; the run without frames says so; "back to live" leaves the
replay and the camera view says "no video" again.  Debian's chromium via the ``playwright``
package (never ``playwright install``), loopback only.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from support_browser import auslun_command as _auslun
from support_browser import free_port as _free_port
from support_browser import inject_axe

from gcs_server.camera_feed import RECORD_WIDTH_PX
from gcs_server.runtime import RECORD_RATE_HZ
from gcs_server.store import Store

ROOT = Path(__file__).resolve().parents[2]
CHROMIUM = Path("/usr/bin/chromium")
VENDOR_FILES = (ROOT / "web/vendor/leaflet/leaflet.js", ROOT / "web/vendor/leaflet-geoman/leaflet-geoman.js")
AXE = ROOT / "web" / "node_modules" / "axe-core" / "axe.min.js"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--no-first-run", "--disable-sync"]
CASES = ROOT / "auslun_core" / "cases"
DURATION_S = 600.0
SCRUB_BUDGET_MS = 200.0
FRAME_PERIOD_S = 0.5  # the synthetic record's camera frames: one every 0.5 s of mission time ...
FRAME_OFFSET_S = 0.13  # ... from 0.13 s (off the slider's 0.05 s grid)
COLOUR_TOLERANCE = 16  # per channel, a flat JPEG colour as drawn and screenshot


def _require_browser_stack() -> None:
    problems = []
    if not (CHROMIUM.is_file() and os.access(CHROMIUM, os.X_OK)):
        problems.append(f"{CHROMIUM} is missing: run `make browser-deps` (apt-get install -y chromium)")
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        problems.append("the Python package `playwright` is missing (part of `make test`)")
    problems += [f"{f.relative_to(ROOT)} is missing: run `make web-vendor`" for f in (*VENDOR_FILES, AXE)
                 if not f.is_file()]
    if problems:
        pytest.fail("browser test cannot run:\n  - " + "\n  - ".join(problems), pytrace=False)






def _state(t: float) -> dict[str, Any]:
    """The synthetic run's compact state at mission time t: the USV runs a circle, the target drifts."""
    guide = t >= 300.0
    a = 2 * math.pi * t / DURATION_S
    st: dict[str, Any] = {
        "t_s": round(t, 3), "mode": "GUIDE" if guide else "SCAN", "plan_progress": min(1.0, t / 300.0),
        "scan": {"segment": min(int(t // 10), 20), "swept_fraction": (t % 10) / 10, "passes": 0},
        "pod": {"pitch_deg": 2.0 + math.sin(a), "yaw_deg": -30 + 40 * math.sin(3 * a), "hfov_deg": 12.0},
        "uav": {"x_m": 0.0, "y_m": 0.0, "z_m": 7.5},
        "target": {"x_m": 500 + 0.05 * t, "y_m": 100.0, "z_m": 0.0, "vx_m_s": 0.05, "vy_m_s": 0.0,
                   "sigma_xy_m": 8.0, "ellipse_m": [12.0, 5.0], "ellipse_angle_deg": 30.0, "predicted": False,
                   "moving_probability": 0.3, "measured_t_s": round(t, 3), "age_s": 0.0},
        "truth": {"target_xy_m": [503 + 0.05 * t, 98.0], "usv_xy_m": [300 + 200 * math.cos(a), 200 * math.sin(a)]},
    }
    if guide:
        st["usv"] = {"x_m": 300 + 200 * math.cos(a), "y_m": 200 * math.sin(a), "z_m": 0.0, "vx_m_s": 1.0,
                     "vy_m_s": 0.0, "sigma_xy_m": 3.0, "ellipse_m": [4.0, 2.0], "ellipse_angle_deg": 0.0}
        st["navigation"] = {"heading_deg": 20.0, "heading_sigma_deg": 2.0, "distance_m": 150.0}
        st["usv_target_distance_m"] = 150.0
    return st


def _events() -> list[dict[str, Any]]:
    ev = [{"t_s": 5.0 * k + 0.5, "kind": "detect", "reason": f"synthetic event {k}", "data": {"k": k}}
          for k in range(int(DURATION_S // 5))]
    ev.insert(60, {"t_s": 300.0, "kind": "mode", "reason": "target localized", "data": {"from": "SCAN", "to": "GUIDE"}})
    return sorted(ev, key=lambda e: e["t_s"])


def _frame_colour(k: int) -> tuple[int, int, int]:
    """The flat BGR colour of synthetic frame k (neighbours differ by 37 levels or more in blue)."""
    return 30 + (37 * k) % 190, 30 + (91 * k) % 190, 30 + (53 * k) % 190


def _frame_times() -> list[float]:
    n = int((DURATION_S - FRAME_OFFSET_S) // FRAME_PERIOD_S) + 1
    return [round(FRAME_OFFSET_S + k * FRAME_PERIOD_S, 3) for k in range(n)]


def _frame_header(k: int, t: float, rid: str) -> dict[str, Any]:
    """A recorded frame's header as the camera feed writes it (one box, whose u names the frame)."""
    return {"source": "sim", "frame_id": k + 1, "run_id": rid, "t_s": t, "wall_time": 1.0e9 + t,
            "boxes": [{"identity": "usv", "confidence": 0.9, "u": -0.5 + (k % 100) / 1000, "v": 0.0, "width": 0.1}],
            "box_aspect": {"usv": 3.0}, "laser": None, "hfov_deg": 12.0, "pitch_deg": 2.0, "yaw_deg": -30.0,
            "mode": "GUIDE" if t >= 300 else "SCAN", "recorded": True, "width": RECORD_WIDTH_PX, "height": 360}


def _synthetic_run(data_dir: Path) -> tuple[str, str]:
    """(the run with a record and camera frames, an older one with a record but no frames)."""
    store = Store(data_dir)
    try:
        mission = store.create_mission("replay test", json.loads((CASES / "corridor.json").read_text()))
        bare = store.create_run(mission["id"], 6, None)
        for i in range(41):
            store.add_state(bare, i / RECORD_RATE_HZ, _state(i / RECORD_RATE_HZ))
        store.finish_run(bare, "completed", "handoff", {"outcome": "handoff", "sim_time_s": 10.0})
        time.sleep(0.01)  # started after it: the console follows the newest run first
        rid = store.create_run(mission["id"], 7, None)
        n = int(DURATION_S * RECORD_RATE_HZ)
        for i in range(n + 1):
            t = i / RECORD_RATE_HZ
            store.add_state(rid, t, _state(t))
        store.add_events(rid, 0, _events())
        for k, t in enumerate(_frame_times()):
            img = np.full((360, RECORD_WIDTH_PX, 3), _frame_colour(k), np.uint8)
            ok, jpeg = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 70])
            assert ok
            store.add_frame(rid, t, k + 1, _frame_header(k, t, rid), jpeg.tobytes())
        store.finish_run(rid, "completed", "handoff", {"outcome": "handoff", "sim_time_s": DURATION_S})
        return rid, bare
    finally:
        store.close()


@pytest.fixture
def server(tmp_path: Path) -> Iterator[tuple[str, str, Path, str]]:
    data = tmp_path / "data"
    rid, bare = _synthetic_run(data)
    port = _free_port()
    env = dict(os.environ, AUSLUN_VISER_PORT=str(_free_port()))
    log_path = tmp_path / "serve.log"
    with open(log_path, "a") as log:
        proc = subprocess.Popen([*_auslun(), "serve", "--host", "127.0.0.1", "--port", str(port), "--data-dir",
                                 str(data), "--speed", "20"], stdout=log, stderr=subprocess.STDOUT, env=env)
    url = f"http://127.0.0.1:{port}/"
    try:
        deadline = time.monotonic() + 30
        while True:
            if proc.poll() is not None:
                pytest.fail(f"`auslun serve` exited:\n{log_path.read_text()}", pytrace=False)
            try:
                with urllib.request.urlopen(url + "api/health", timeout=2) as r:  # noqa: S310 - loopback
                    if json.loads(r.read()).get("status") == "ok":
                        break
            except (OSError, ValueError):
                pass
            if time.monotonic() > deadline:
                pytest.fail(f"`auslun serve` did not answer in 30 s:\n{log_path.read_text()}", pytrace=False)
            time.sleep(0.1)
        yield url, rid, tmp_path, bare
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)


SCRUBS_JS = """async (times) => {
  const slider = document.getElementById('replay-time');
  const out = [];
  for (const t of times) {
    const t0 = performance.now();
    slider.value = String(t);
    slider.dispatchEvent(new Event('input', { bubbles: true }));
    await new Promise((r) => requestAnimationFrame(() => setTimeout(r, 0)));
    out.push({ t: Number(slider.value), ms: performance.now() - t0,
               live_t: document.getElementById('live-t').textContent,
               events: document.getElementById('events').children.length,
               mode: document.getElementById('mode').dataset.mode });
  }
  return out;
}"""


# Scrub to each time and wait for the camera view to draw the recorded frame at or just before it
# (`frames`: the record's frame times): that frame's drawn report and the scrub -> drawn latency.
CAMERA_SCRUB_JS = """async ({ times, frames }) => {
  const slider = document.getElementById('replay-time');
  const canvas = document.getElementById('cam-canvas');
  const cam = window.auslunCamera;
  const frameAt = (t) => { let k = -1; while (k + 1 < frames.length && frames[k + 1] <= t) k += 1; return k; };
  const out = [];
  for (const t of times) {
    const n0 = cam.recorded.length;
    const t0 = performance.timeOrigin + performance.now();
    slider.value = String(t);
    slider.dispatchEvent(new Event('input', { bubbles: true }));
    const shown = Number(slider.value);
    const k = frameAt(shown);
    const r = { t: shown, want_t: frames[k], want_k: k };
    if (canvas.dataset.recordedT === String(frames[k])) { out.push({ ...r, already: true }); continue; }
    const deadline = performance.now() + 5000;
    let hit = null;
    while (!hit && performance.now() < deadline) {
      await new Promise((res) => setTimeout(res, 2));
      hit = cam.recorded.slice(n0).find((d) => d.t_s === frames[k]) || null;
    }
    await new Promise((res) => requestAnimationFrame(() => setTimeout(res, 0)));
    out.push({ ...r, hit, ms: hit ? hit.drawn_at_ms - t0 : null, recorded_t: canvas.dataset.recordedT,
               recorded_id: canvas.dataset.recordedFrameId, boxes_id: canvas.dataset.boxesFrameId,
               frame_id_attr: canvas.dataset.frameId, pill: document.getElementById('cam-state').textContent,
               label: document.getElementById('cam-frame').textContent,
               note_hidden: document.getElementById('cam-novideo').hidden });
  }
  return out;
}"""

# A burst of scrubs without waiting, then the camera view once it has settled: the frames drawn meanwhile.
CAMERA_BURST_JS = """async (times) => {
  const slider = document.getElementById('replay-time');
  const cam = window.auslunCamera;
  const n0 = cam.recorded.length;
  for (const t of times) {
    slider.value = String(t);
    slider.dispatchEvent(new Event('input', { bubbles: true }));
    await new Promise((res) => setTimeout(res, 3));
  }
  await new Promise((res) => setTimeout(res, 1500));
  return { t: Number(slider.value), drawn: cam.recorded.slice(n0).map((d) => d.t_s),
           recorded_t: document.getElementById('cam-canvas').dataset.recordedT };
}"""


def _frame_before(frames: list[float], t: float) -> int:
    return max(k for k, f in enumerate(frames) if f <= t)


def _screen_colour(page: Any) -> tuple[int, int, int]:
    """The median BGR colour of the camera canvas on screen, lower right (clear of the labels, the
    boresight and the box)."""
    png = page.locator("#cam-canvas").screenshot()
    img = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)
    h, w = img.shape[:2]
    patch = img[int(0.75 * h):int(0.9 * h), int(0.75 * w):int(0.9 * w)].reshape(-1, 3)
    b, g, r = np.median(patch, axis=0)
    return int(b), int(g), int(r)


def test_replay_of_a_600_s_run_scrubs_in_under_200_ms_and_plays_at_20x(browser_stack: None,
                                                                        server: tuple[str, str, Path, str]) -> None:
    from playwright.sync_api import expect, sync_playwright

    url, rid, tmp, bare = server
    frames = _frame_times()
    events = _events()
    with sync_playwright() as pw:
        ctx = pw.chromium.launch_persistent_context(str(tmp / "chromium"), executable_path=str(CHROMIUM),
                                                    headless=True, args=CHROMIUM_ARGS,
                                                    viewport={"width": 1500, "height": 950})
        try:
            page = ctx.new_page()
            errors: list[str] = []
            page.on("pageerror", lambda exc: errors.append(str(exc)))
            page.set_default_timeout(15_000)
            expect.set_options(timeout=15_000)
            page.goto(url, wait_until="domcontentloaded")
            page.wait_for_function("() => window.auslun !== undefined && window.auslun.config.modes.length > 0")
            # the console follows the last run first (its event log read): then the replay
            page.wait_for_function(f"() => document.getElementById('events').children.length === {len(events)}")
            page.wait_for_function(f"() => document.querySelector('#replay-run option[value=\"{rid}\"]') !== null")
            page.select_option("#replay-run", rid)
            expect(page.locator("#replay-bar")).to_have_attribute("data-on", "true")
            expect(page.locator("#replay-t")).to_contain_text("/ 600 s")
            page.wait_for_timeout(500)  # the run's plan (the searched area) is read once

            rng = __import__("random").Random(15)
            times = [rng.uniform(0, DURATION_S) for _ in range(20)]
            results = page.evaluate(SCRUBS_JS, times)
            ms = [r["ms"] for r in results]
            print(f"scrub ms: max {max(ms):.1f}, mean {sum(ms) / len(ms):.1f}, all {[round(x, 1) for x in ms]}")
            assert max(ms) < SCRUB_BUDGET_MS, ms
            for r in results:
                t_state = math.floor(r["t"] * RECORD_RATE_HZ) / RECORD_RATE_HZ
                assert r["live_t"] == f"{math.floor(t_state * 10 + 0.5) / 10:.1f} s", r  # as JS toFixed(1)
                assert r["events"] == min(500, sum(1 for e in events if e["t_s"] <= r["t"])), r
                assert r["mode"] == ("GUIDE" if r["t"] >= 300 else "SCAN"), r
            # the USV track drawn up to the time shown
            assert page.evaluate("document.querySelector('path.auslun-replay-track') !== null")

            # the camera view: the recorded frame at or just before the time shown, within a record period
            page.evaluate(SCRUBS_JS, [0.05])
            expect(page.locator("#cam-novideo")).to_have_text(f"no camera frame recorded before t = {frames[0]:.2f} s")
            assert page.evaluate("document.getElementById('cam-canvas').dataset.recordedT") is None  # no image kept
            cam_times = [rng.uniform(0, DURATION_S) for _ in range(12)]
            cam = page.evaluate(CAMERA_SCRUB_JS, {"times": cam_times, "frames": frames})
            lat = [r["ms"] for r in cam if r.get("ms") is not None]
            print(f"scrub -> recorded frame drawn ms: max {max(lat):.1f}, median {sorted(lat)[len(lat) // 2]:.1f}, "
                  f"all {[round(x, 1) for x in lat]}")
            for r in cam:
                k = _frame_before(frames, r["t"])
                assert r["want_k"] == k and r["want_t"] == frames[k], r
                if r.get("already"):
                    continue
                hit = r["hit"]
                assert hit is not None, f"no recorded frame drawn after the scrub to {r['t']} s: {r}"
                assert hit["recorded"] is True and hit["t_s"] == frames[k] and hit["frame_id"] == k + 1, r
                assert 0 <= r["t"] - hit["t_s"] < FRAME_PERIOD_S, r  # at or before the time, within a period
                assert hit["boxes"] == 1 and hit["box_list"] == _frame_header(k, frames[k], rid)["boxes"], r
                assert float(r["recorded_t"]) == frames[k], r
                assert r["recorded_id"] == r["boxes_id"] == str(k + 1) and r["frame_id_attr"] == "", r  # no designation
                assert r["pill"] == "recorded" and r["label"] == f"recorded frame at t = {frames[k]:.2f} s", r
                assert r["note_hidden"] is True, r
            assert sum(1 for r in cam if r.get("hit")) >= 10
            # what is on screen is that frame's image (its flat colour)
            for t in (123.4, 456.7):
                (r,) = page.evaluate(CAMERA_SCRUB_JS, {"times": [t], "frames": frames})
                colour = _screen_colour(page)
                expected = _frame_colour(r["want_k"])
                assert all(abs(a - b) <= COLOUR_TOLERANCE for a, b in zip(colour, expected, strict=True)), \
                    (t, colour, expected)
            # the replayed camera view (its recorded-frame pill and label) keeps axe-core's serious/critical at 0
            inject_axe(page, AXE)
            axe = page.evaluate("async () => await axe.run(document, {resultTypes: ['violations']})")
            bad = [(v["id"], v["impact"], [n["target"] for n in v["nodes"]][:5]) for v in axe["violations"]
                   if v.get("impact") in ("serious", "critical")]
            assert not bad, f"axe-core violations (serious/critical) in the replay: {bad}"
            # a burst of scrubs: one request at a time, the newest wins; the last time's frame stays
            burst = page.evaluate(CAMERA_BURST_JS, [100.0 + 7.3 * i for i in range(15)])
            k_last = _frame_before(frames, burst["t"])
            print(f"burst of 15 scrubs: {len(burst['drawn'])} recorded frames drawn")
            assert burst["drawn"] and burst["drawn"][-1] == frames[k_last], burst
            assert float(burst["recorded_t"]) == frames[k_last] and len(burst["drawn"]) <= 15, burst

            # the idle live stream does not overwrite the replayed view
            page.evaluate(SCRUBS_JS, [450.3])
            page.wait_for_timeout(1500)
            expect(page.locator("#live-t")).to_have_text("450.3 s")  # the state of 450.25 s
            expect(page.locator("#mode")).to_have_attribute("data-mode", "GUIDE")

            # play at 20x: about 20 s of mission time per second, the camera's frames following
            page.evaluate(SCRUBS_JS, [10.0])
            n_rec = page.evaluate("window.auslunCamera.recorded.length")
            page.select_option("#replay-speed", "20")
            page.click("#replay-play")
            page.wait_for_timeout(1500)
            page.click("#replay-play")
            shown = float(page.locator("#replay-time").input_value())
            assert 10.0 + 15.0 <= shown <= 10.0 + 40.0, shown
            played = page.evaluate(f"window.auslunCamera.recorded.slice({n_rec}).map((d) => d.t_s)")
            print(f"play at 20x for 1.5 s: {len(played)} recorded frames drawn")
            assert len(played) >= 3 and played == sorted(played) and 10.0 < played[-1] <= shown, played

            # a run recorded without camera frames says so
            page.select_option("#replay-run", bare)
            expect(page.locator("#replay-what")).to_contain_text(bare)
            expect(page.locator("#cam-novideo")).to_be_visible()
            expect(page.locator("#cam-novideo")).to_have_text("no camera frames recorded for this run")
            page.evaluate(SCRUBS_JS, [5.0])
            expect(page.locator("#cam-novideo")).to_have_text("no camera frames recorded for this run")

            page.click("#replay-exit")
            expect(page.locator("#replay-bar")).to_have_attribute("data-on", "false")
            assert page.evaluate("window.auslun.state.replay") is None
            expect(page.locator("#live-t")).to_have_text("–")  # the idle live state again
            expect(page.locator("#cam-novideo")).to_contain_text("no video")  # live again: no run, no image
            expect(page.locator("#cam-state")).to_have_text("no video")
            assert page.evaluate("document.getElementById('cam-canvas').dataset.recordedT") is None
            assert not errors, errors
        finally:
            ctx.close()


@pytest.fixture
def browser_stack() -> None:
    _require_browser_stack()


def test_the_3d_view_loads_when_first_shown_full_size_with_the_last_runs_mission(
        browser_stack: None, server: tuple[str, str, Path, str]) -> None:
    from playwright.sync_api import expect, sync_playwright

    url, _, tmp, _ = server
    with sync_playwright() as pw:
        ctx = pw.chromium.launch_persistent_context(str(tmp / "chromium-3d"), executable_path=str(CHROMIUM),
                                                    headless=True, args=CHROMIUM_ARGS,
                                                    viewport={"width": 1500, "height": 950})
        try:
            page = ctx.new_page()
            errors: list[str] = []
            page.on("pageerror", lambda exc: errors.append(str(exc)))
            page.set_default_timeout(20_000)
            expect.set_options(timeout=20_000)
            page.goto(url, wait_until="domcontentloaded")
            page.wait_for_function("() => window.auslun !== undefined && window.auslun.config.modes.length > 0")
            page.wait_for_timeout(500)
            assert page.get_attribute("#viser", "src") == "about:blank"  # nothing loaded before it is shown
            page.click("#scene-open")
            # the scene comes from the other loopback name: another site, so its own renderer process
            expect(page.locator("#viser")).to_have_attribute("src", url.replace("127.0.0.1", "localhost") + "viser/")
            expect(page.locator("#scene-view-bar")).to_be_visible()
            box = page.locator("#viser").bounding_box()
            assert box is not None and box["width"] >= 1490 and box["height"] >= 800, box
            # the scene shows the last run's mission at once (its panel names it: the mission file's name)
            # at its last state, with its legend
            frame = page.frame_locator("#viser")
            expect(frame.get_by_text("Coastal corridor").first).to_be_visible()
            expect(frame.get_by_text("completed").first).to_be_visible()
            expect(frame.get_by_text("Legend").first).to_be_visible()
            assert frame.get_by_role("button", name="Start run").count() == 0  # no second control surface
            page.keyboard.press("Escape")
            expect(page.locator("#scene-view-bar")).to_be_hidden()
            assert page.evaluate("document.getElementById('scene-box').open") is False
            box = page.locator("#viser").bounding_box()
            assert box is None or box["width"] < 600
            assert not errors, errors
        finally:
            ctx.close()

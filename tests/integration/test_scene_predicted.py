"""What the operator sees of a predicted target and of the intercept point: in the viser scene
(the predicted ellipse instead of the measured one, a faded marker, the intercept marker and its
1-sigma circle, the navigation arrow to the intercept point), in the scene's panel (predicted,
moving or still, time to go) and in the browser console's text (live_panel.js, live_map.js run
under node with a stubbed DOM and Leaflet)."""

from __future__ import annotations

import json
import shutil
import subprocess
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from auslun_core.mission import load_mission
from auslun_core.planning.rings import RingPlanner
from gcs_server.scene import MissionScene
from gcs_server.scene.mission_scene import PREDICTED_OPACITY, TARGET_COLOR
from gcs_server.scene.panel import moving_text, target_text

WEB_JS = Path(__file__).resolve().parents[2] / "web" / "js"

TARGET_XY = (400.0, 50.0)
USV_XY = (20.0, -30.0)
INTERCEPT_XY = (380.0, 120.0)


def state(*, predicted: bool, intercept: bool, p_moving: float | None = 0.93, sigma: float | None = 7.5,
          run_id: str = "r1") -> dict[str, Any]:
    nav: dict[str, Any] = {"heading_deg": 45.0, "heading_sigma_deg": 2.0, "distance_m": 380.0,
                           "intercept_xy_m": list(INTERCEPT_XY) if intercept else None,
                           "time_to_go_s": 42.4 if intercept else None,
                           "intercept_sigma_m": sigma if intercept else None}
    return {"type": "state", "status": "running", "run_id": run_id, "t_s": 12.0, "mode": "GUIDE",
            "plan_progress": 1.0, "pod": {"pitch_deg": 2.0, "yaw_deg": 10.0, "hfov_deg": 6.0},
            "uav": {"x_m": 0.0, "y_m": 0.0, "z_m": 7.5},
            "target": {"x_m": TARGET_XY[0], "y_m": TARGET_XY[1], "ellipse_m": [9.0, 4.0], "ellipse_angle_deg": 30.0,
                       "predicted": predicted, "moving_probability": p_moving},
            "usv": {"x_m": USV_XY[0], "y_m": USV_XY[1], "ellipse_m": [2.0, 1.0], "ellipse_angle_deg": 0.0,
                    "predicted": False, "moving_probability": None},
            "usv_target_distance_m": 390.0, "navigation": nav, "events": []}


@pytest.fixture
def scene() -> Iterator[MissionScene]:
    s = MissionScene(0, max_rate_hz=None)
    s.start()
    try:
        m = load_mission("corridor")
        s.set_mission(m.to_dict(), RingPlanner().plan(m).to_dict())
        yield s
    finally:
        s.stop()


def node(s: MissionScene, name: str) -> Any:
    assert s.server is not None
    h = s.server.scene.get_handle_by_name(name)
    assert h is not None, name
    return h


def arrow_ends(s: MissionScene) -> tuple[np.ndarray, np.ndarray]:
    pts = np.asarray(node(s, "/live/nav").points)
    assert pts.shape == (1, 2, 3)
    return pts[0, 0, :2], pts[0, 1, :2]


def test_predicted_target_and_intercept_then_measured_without(scene: MissionScene) -> None:
    scene.update(state(predicted=False, intercept=False))
    nodes = scene.node_count

    # out of view, with an intercept point
    scene.update(state(predicted=True, intercept=True))
    measured, predicted = node(scene, "/live/target_cov"), node(scene, "/live/target_cov_predicted")
    assert predicted.visible and not measured.visible
    assert tuple(predicted.scale) == pytest.approx((9.0, 4.0, 1.0))
    np.testing.assert_allclose(np.asarray(predicted.position)[:2], TARGET_XY)
    marker = node(scene, "/live/target")
    assert marker.visible and marker.opacity == PREDICTED_OPACITY and tuple(marker.color) != TARGET_COLOR
    icpt, circle = node(scene, "/live/intercept"), node(scene, "/live/intercept_sigma")
    assert icpt.visible and circle.visible
    np.testing.assert_allclose(np.asarray(icpt.position)[:2], INTERCEPT_XY)
    np.testing.assert_allclose(np.asarray(circle.position)[:2], INTERCEPT_XY)
    assert tuple(circle.scale) == pytest.approx((7.5, 7.5, 1.0))
    start, end = arrow_ends(scene)
    assert node(scene, "/live/nav").visible
    np.testing.assert_allclose(start, USV_XY)
    np.testing.assert_allclose(end, INTERCEPT_XY)
    text = scene.panel.mode_text
    assert "predicted" in text and "moving 93 %" in text and "intercept in 42 s" in text, text
    assert not node(scene, "/live/usv_cov_predicted").visible and node(scene, "/live/usv_cov").visible
    assert scene.node_count == nodes

    # in view again, no intercept point: measured ellipse, plain marker, arrow to the target
    scene.update(state(predicted=False, intercept=False, p_moving=0.12))
    assert measured.visible and not predicted.visible
    assert tuple(measured.scale) == pytest.approx((9.0, 4.0, 1.0))
    assert marker.opacity is None and tuple(marker.color) == TARGET_COLOR
    assert not icpt.visible and not circle.visible
    _, end = arrow_ends(scene)
    np.testing.assert_allclose(end, TARGET_XY)
    text = scene.panel.mode_text
    assert "still 88 %" in text and "predicted" not in text and "intercept" not in text, text
    assert scene.node_count == nodes

    # an intercept point without a sigma: the marker, no circle; no navigation at all: neither
    scene.update(state(predicted=True, intercept=True, sigma=None, p_moving=None))
    assert icpt.visible and not circle.visible
    np.testing.assert_allclose(arrow_ends(scene)[1], INTERCEPT_XY)
    assert "moving" not in scene.panel.mode_text and "still" not in scene.panel.mode_text
    scene.update({**state(predicted=False, intercept=False), "navigation": None})
    assert not icpt.visible and not circle.visible
    np.testing.assert_allclose(arrow_ends(scene)[1], TARGET_XY)
    # no target: nothing of it, and no arrow without an intercept point
    scene.update({**state(predicted=False, intercept=False), "target": None, "navigation": None})
    assert not (marker.visible or measured.visible or predicted.visible or node(scene, "/live/nav").visible)
    assert scene.node_count == nodes


def test_node_count_constant_over_toggling(scene: MissionScene) -> None:
    scene.update(state(predicted=False, intercept=False))
    nodes = scene.node_count
    for i in range(200):
        scene.update(state(predicted=i % 3 == 0, intercept=i % 5 < 2, p_moving=(i % 11) / 10,
                           sigma=None if i % 7 == 0 else 1.0 + i % 4))
        assert scene.node_count == nodes


def test_panel_target_line() -> None:
    assert moving_text(None) == "" and moving_text(float("nan")) == ""
    assert moving_text(0.93) == "moving 93 %" and moving_text(0.5) == "moving 50 %"
    assert moving_text(0.12) == "still 88 %" and moving_text(0.0) == "still 100 %"
    nav = {"intercept_xy_m": [1.0, 2.0], "time_to_go_s": 41.6, "intercept_sigma_m": 3.25}
    assert target_text({"predicted": True, "moving_probability": 0.93}, nav) == \
        "target: moving 93 % · **predicted** (out of view) · intercept in 42 s, σ 3.2 m"
    assert target_text({"predicted": False, "moving_probability": None}, None) == ""
    assert target_text({"predicted": False}, {**nav, "intercept_xy_m": None}) == ""
    assert target_text(None, None) == ""


# ------------------------------------------------------------------------------ the browser console
_NODE_SCRIPT = r"""
const els = new Map();
globalThis.document = { getElementById(id) {
  if (!els.has(id)) {
    els.set(id, { id, textContent: '', value: null, title: '', dataset: {}, style: {}, parentElement: null,
                  classList: { toggle() {}, add() {}, remove() {}, contains() { return false; } },
                  setAttribute() {}, getAttribute() { return null; }, append() {}, querySelector() { return null; } });
  }
  return els.get(id);
} };
const glyphs = [];
class Glyph {
  constructor(kind) { this.kind = kind; this.tooltip = null; this.style = {}; glyphs.push(this); }
  setLatLngs() { return this; } setLatLng() { return this; } setRadius() { return this; }
  bindTooltip(t) { this.tooltip = t; return this; } setTooltipContent(t) { this.tooltip = t; return this; }
  setStyle(o) { Object.assign(this.style, o); return this; }
}
globalThis.L = { polyline: () => new Glyph('polyline'), polygon: () => new Glyph('polygon'),
                 circleMarker: () => new Glyph('circleMarker'), circle: () => new Glyph('circle'),
                 latLng: (lat, lng) => ({ lat, lng }) };
const { layers } = await import('./map.js');
const on = new Set();
const group = () => ({ addLayer: (g) => on.add(g), hasLayer: (g) => on.has(g), removeLayer: (g) => on.delete(g),
                       clearLayers: () => on.clear() });
for (const k of Object.keys(layers)) layers[k] = group();
const { movingText, showLiveValues } = await import('./live_panel.js');
const { drawLive } = await import('./live_map.js');
const states = JSON.parse(process.argv[2]);
const words = [0.93, 0.07, 0.5, null, undefined, NaN].map((p) => movingText(p));
const out = { words, target: [], usv: [], tooltip: [] };
for (const s of states) {
  showLiveValues(s);
  drawLive(s);
  out.target.push(document.getElementById('live-target').textContent);
  out.usv.push(document.getElementById('live-usv').textContent);
  out.tooltip.push(glyphs.find((g) => String(g.tooltip).startsWith('target (')).tooltip);
}
console.log(JSON.stringify(out));
"""


def test_console_says_whether_the_target_moves(tmp_path: Path) -> None:
    node_bin = shutil.which("node")
    if node_bin is None:
        pytest.skip("node is not installed (apt-get install -y nodejs)")
    js = tmp_path / "js"
    shutil.copytree(WEB_JS, js)
    (js / "package.json").write_text('{"type": "module"}')  # the console's files are ES modules
    (js / "check.mjs").write_text(_NODE_SCRIPT)
    states = [state(predicted=False, intercept=True, p_moving=0.93),
              state(predicted=True, intercept=False, p_moving=0.07),
              state(predicted=False, intercept=False, p_moving=None)]
    r = subprocess.run([node_bin, "check.mjs", json.dumps(states)], cwd=js, capture_output=True, text=True,
                       timeout=60, check=False)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["words"] == ["moving (93 % sure)", "still (93 % sure)", "moving (50 % sure)", "", "", ""]
    assert "· moving (93 % sure)" in out["target"][0] and "predicted" not in out["target"][0]
    assert "· still (93 % sure) · predicted" in out["target"][1]
    assert "moving" not in out["target"][2] and "still" not in out["target"][2]
    assert all("moving" not in t and "still" not in t for t in out["usv"])  # a one-model track: null
    assert out["tooltip"][0].endswith("m, moving (93 % sure)")
    assert out["tooltip"][1].endswith(", still (93 % sure) (predicted: out of view)")
    assert "moving" not in out["tooltip"][2] and "still" not in out["tooltip"][2]

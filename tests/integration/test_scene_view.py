"""The 3D scene as its own view: a read-only panel (no buttons, seed or token field: the console
is the one control surface) with a legend, screen-size labels on the live nodes, and a mission
drawn while no run is active (the newest saved mission, else the last run's at its last state)."""

from __future__ import annotations

import asyncio
import time
from pathlib import Path
from typing import Any

import viser

from auslun_core.mission import load_mission
from gcs_server.runtime import Runtime
from gcs_server.scene import MissionScene, follow_runtime, runtime_wiring
from gcs_server.settings import Settings
from gcs_server.store import Store


def _gui_handles(s: MissionScene) -> list[Any]:
    return list(s.panel.gui.values())


def test_the_panel_is_read_only_with_a_legend_and_the_live_nodes_are_labelled() -> None:
    s = MissionScene(0)
    s.start()
    try:
        handles = _gui_handles(s)
        assert handles and all(isinstance(h, (viser.GuiMarkdownHandle, viser.GuiHtmlHandle)) for h in handles)
        assert "Legend" in s.panel.gui["legend"].content and "target estimate" in s.panel.gui["legend"].content
        assert s.server is not None
        for name, text in (("uav", "UAV"), ("target", "target"), ("usv", "USV"), ("intercept", "intercept")):
            label = s.server.scene.get_handle_by_name(f"/live/{name}/label")
            assert label is not None and label.text == text
        assert s.server.scene.get_handle_by_name("/live/target_cov").thickness >= 3.0
    finally:
        s.stop()


def _wait(pred: Any, timeout_s: float = 10.0) -> Any:
    async def go() -> Any:
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout_s:
            v = pred()
            if v:
                return v
            await asyncio.sleep(0.05)
        raise AssertionError("not reached")
    return go()


def test_with_no_run_the_scene_shows_the_saved_mission_then_the_last_run(tmp_path: Path, monkeypatch: Any) -> None:
    monkeypatch.setattr(runtime_wiring, "IDLE_CHECK_S", 0.1)

    async def main() -> None:
        store = Store(tmp_path)
        runtime = Runtime(store, Settings(data_dir=tmp_path, speed=20.0))
        s = MissionScene(0, max_rate_hz=None)
        s.start()
        runtime.on_state = follow_runtime(s, runtime)
        try:
            assert "No mission" in s.panel.gui["mission"].content
            body = load_mission("corridor").to_dict()
            m = store.create_mission("saved corridor", {**body, "name": "saved corridor"})
            await _wait(lambda: "saved corridor" in s.panel.gui["mission"].content)
            assert s.server is not None and s.server.scene.get_handle_by_name("/plan/sweeps") is not None
            # a finished run (after the save) with its record: its mission at its last state
            rid = store.create_run(m["id"], 3, None)
            store.add_state(rid, 12.5, {"t_s": 12.5, "mode": "GUIDE", "uav": {"x_m": 0.0, "y_m": 0.0, "z_m": 7.5},
                                        "target": {"x_m": 500.0, "y_m": 100.0, "z_m": 0.0, "vx_m_s": 0.0,
                                                   "vy_m_s": 0.0, "sigma_xy_m": 5.0, "ellipse_m": [6.0, 3.0],
                                                   "ellipse_angle_deg": 10.0}})
            store.finish_run(rid, "completed", "handoff", {})
            await _wait(lambda: s.run_id == rid)
            assert "GUIDE" in s.panel.mode_text and "completed" in s.panel.mode_text
            assert s.server.scene.get_handle_by_name("/live/target").visible
            # an edit saved after the run: that mission again
            store.update_mission(m["id"], "edited corridor", {**body, "name": "edited corridor"})
            await _wait(lambda: "edited corridor" in s.panel.gui["mission"].content)
        finally:
            await runtime.shutdown()
            s.stop()
            store.close()

    asyncio.run(main())

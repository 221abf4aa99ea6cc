"""The scene's panel (viser GUI), read-only: the mission and mode lines and a legend of what the
scene draws.  The console is the one control surface: the panel has no buttons, seed or token
field, and the scene no actions of its own (start, abort and the recovery test are the REST
endpoints the console calls).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import viser


class ControlPanel:
    """The read-only GUI of a :class:`~gcs_server.scene.mission_scene.MissionScene`."""

    def __init__(self) -> None:
        self.gui: dict[str, Any] = {}
        self.mode_text = ""

    def build(self, server: viser.ViserServer, legend_html: str = "") -> None:
        """Add the read-only panel to ``server``."""
        gui = self.gui
        gui["mission"] = server.gui.add_markdown("**No mission yet**: save one in the console", order=0)
        gui["mode"] = server.gui.add_markdown("Mode: idle", order=1)
        if legend_html:
            gui["legend"] = server.gui.add_html(legend_html, order=30)

    def clear(self) -> None:
        self.gui.clear()

    # -------------------------------------------------------------------- text
    def show_mission(self, mission: Mapping[str, Any], plan: Mapping[str, Any] | None) -> None:
        n_rings = len((plan or {}).get("rings", []))
        scan = (plan or {}).get("total_time_s")
        self.gui["mission"].content = (f"**{mission.get('name', 'mission')}** · {n_rings} ring(s)"
                                       + (f" · plan {float(scan):.0f} s" if scan is not None else ""))

    def show_state(self, state: Mapping[str, Any]) -> None:
        """The mode line: mode, status, run, plan progress and the USV-to-target distance; then
        the target (predicted out of view, moving or still) and the intercept's time to go."""
        mode, status = state.get("mode"), state.get("status", "idle")
        text = f"Mode: **{mode}** · {status}" if mode else f"Mode: {status}"
        if state.get("run_id"):
            text += f" · run `{state['run_id']}`"
        prog, dist = state.get("plan_progress"), state.get("usv_target_distance_m")
        extra = []
        if prog is not None:
            extra.append(f"plan {100 * float(prog):.0f} %")
        if dist is not None:
            extra.append(f"USV→target {float(dist):.0f} m")
        if extra:
            text += "  \n" + " · ".join(extra)
        target = target_text(state.get("target"), state.get("navigation"))
        if target:
            text += "  \n" + target
        if text != self.mode_text:
            self.mode_text = text
            self.gui["mode"].content = text


def moving_text(p: float | None) -> str:
    """The target's moving probability in words: ``moving 93 %`` or ``still 88 %`` ('' without one)."""
    if p is None or not math.isfinite(float(p)):
        return ""
    p = min(1.0, max(0.0, float(p)))
    return f"moving {100 * p:.0f} %" if p >= 0.5 else f"still {100 * (1 - p):.0f} %"


def target_text(target: Mapping[str, Any] | None, nav: Mapping[str, Any] | None) -> str:
    """The panel's target line: moving or still, predicted out of view, the intercept's time to go
    and sigma ('' when there is nothing to say)."""
    parts = []
    if target:
        if moving := moving_text(target.get("moving_probability")):
            parts.append(moving)
        if target.get("predicted"):
            parts.append("**predicted** (out of view)")
    ttg, sigma = (nav or {}).get("time_to_go_s"), (nav or {}).get("intercept_sigma_m")
    if (nav or {}).get("intercept_xy_m") is not None and ttg is not None and math.isfinite(float(ttg)):
        icpt = f"intercept in {float(ttg):.0f} s"
        if sigma is not None and math.isfinite(float(sigma)):
            icpt += f", σ {float(sigma):.1f} m"
        parts.append(icpt)
    if not parts:
        return ""
    return ("target: " if target else "") + " · ".join(parts)

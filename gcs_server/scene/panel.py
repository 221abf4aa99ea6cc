"""The scene's panel (viser GUI), read-only: the mission and mode lines, a legend of what the
scene draws, and the outcome of the last action.  The console is the one control surface: the
panel has no buttons, seed or token field.

The actions (start, abort, recovery test) stay callable from the server's own code through
:meth:`ControlPanel.trigger` (with the operator token when one is set); they run their callbacks
in the app's loop (given to :meth:`ControlPanel.build`), where the runtime lives.
"""

from __future__ import annotations

import asyncio
import hmac
import math
from collections.abc import Awaitable, Callable, Mapping
from typing import Any

import viser

StartCallback = Callable[[int], Awaitable[object]]
AbortCallback = Callable[[], Awaitable[object]]
RecoveryCallback = Callable[[float], Awaitable[object]]

_LABELS = {"start": "Start", "abort": "Abort", "recovery": "Recovery test"}


class ControlPanel:
    """The read-only GUI of a :class:`~gcs_server.scene.mission_scene.MissionScene`, and its
    actions for the server's code (no GUI control calls them).

    Args:
        on_start: ``await on_start(seed)`` for :meth:`trigger` ``("start")`` (seed 1).
        on_abort: ``await on_abort()`` for abort.
        on_recovery_test: ``await on_recovery_test(duration_s)`` for the forced visual loss (8 s).
        token: if set, :meth:`trigger` needs this operator token (the bearer token of the REST
            control endpoints); the scene itself stays viewable.
    """

    def __init__(self, *, on_start: StartCallback | None = None, on_abort: AbortCallback | None = None,
                 on_recovery_test: RecoveryCallback | None = None, token: str | None = None) -> None:
        self.on_start, self.on_abort, self.on_recovery_test = on_start, on_abort, on_recovery_test
        self.token = token
        self.gui: dict[str, Any] = {}
        self.status_text = ""
        self.mode_text = ""
        self._loop: asyncio.AbstractEventLoop | None = None

    def build(self, server: viser.ViserServer, loop: asyncio.AbstractEventLoop | None,
              legend_html: str = "") -> None:
        """Add the read-only panel to ``server``; actions will run in ``loop`` (None: the caller's)."""
        self._loop = loop
        gui = self.gui
        gui["mission"] = server.gui.add_markdown("**No mission yet**: save one in the console", order=0)
        gui["mode"] = server.gui.add_markdown("Mode: idle", order=1)
        gui["status"] = server.gui.add_markdown("", order=20)
        if legend_html:
            gui["legend"] = server.gui.add_html(legend_html, order=30)

    def clear(self) -> None:
        self.gui.clear()

    # -------------------------------------------------------------------- actions
    def _callback(self, action: str) -> Callable[[], Awaitable[object]] | None:
        if action == "start" and self.on_start is not None:
            on_start = self.on_start
            return lambda: on_start(1)
        if action == "abort" and self.on_abort is not None:
            return self.on_abort
        if action == "recovery" and self.on_recovery_test is not None:
            on_rec = self.on_recovery_test
            return lambda: on_rec(8.0)
        return None

    async def trigger(self, action: str, *, token: str | None = None) -> str:
        """Run one action (``start``, ``abort``, ``recovery``) through its callback in the app's
        loop; the outcome (or the callback's error) is shown in the panel and returned."""
        label = _LABELS[action]
        cb = self._callback(action)
        if cb is None:
            msg = f"{label}: not available on this server"
        elif self.token is not None and not hmac.compare_digest((token or "").encode(), self.token.encode()):
            msg = f"{label} refused: wrong or missing operator token"
        else:
            try:
                await self._in_app_loop(cb)
                msg = f"{label}: done"
            except Exception as exc:
                msg = f"{label} failed: {exc or type(exc).__name__}"
        self.status_text = msg
        if "status" in self.gui:
            self.gui["status"].content = msg.replace("`", "'")
        return msg

    async def _in_app_loop(self, cb: Callable[[], Awaitable[object]]) -> None:
        loop = self._loop
        if loop is None or loop is asyncio.get_running_loop():
            await cb()
            return

        async def call() -> None:
            await cb()
        fut = asyncio.run_coroutine_threadsafe(call(), loop)
        await asyncio.wait_for(asyncio.wrap_future(fut), timeout=10.0)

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

"""The scene on the runtime: the state callback that draws a run's mission and moves the live
nodes (:func:`follow_runtime`).

While no run is active the scene is never empty: it shows the newest saved mission if it was
saved (or edited) after the last run started, else the last run's mission at that run's last
recorded state (:func:`idle_mission`), looked at again every ``IDLE_CHECK_S``."""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from gcs_server.runtime import Runtime
    from gcs_server.scene.mission_scene import MissionScene
    from gcs_server.store import Store

log = logging.getLogger(__name__)

IDLE_CHECK_S = 2.0  # while no run is active, how often the scene looks for a newer mission to show


def idle_mission(store: Store) -> tuple[tuple[Any, ...], dict[str, Any], str | None] | None:
    """What the scene shows with no run active: ``(key, mission body, run id)``: the newest saved
    mission if it was saved after the last run started (run id None), else the last run's mission
    (if it still exists); None when there is neither.  The key changes when the choice does."""
    missions = store.list_missions()
    runs = store.list_runs()
    last = runs[-1] if runs else None
    newest = max(missions, key=lambda m: m["updated_at"]) if missions else None
    if newest is not None and (last is None or newest["updated_at"] > last["started_at"]):
        m = store.get_mission(newest["id"])
        return None if m is None else (("mission", m["id"], m["updated_at"]), m["mission"], None)
    if last is not None:
        m = store.get_mission(last["mission_id"])
        if m is not None:
            return ("run", last["id"], m["updated_at"]), m["mission"], last["id"]
    return None


def _plan_of(body: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any] | None]:
    """A stored mission body's mission document and its plan (the run's planner); no plan for a
    valid mission the planner cannot plan (it is drawn without rings)."""
    from auslun_core.mission import Mission
    from auslun_core.planning.rings import PlanningError, RingPlanner

    mission = Mission.from_dict(body)
    try:
        return mission.to_dict(), RingPlanner("auto").plan(mission).to_dict()
    except PlanningError as exc:
        log.info("scene: mission %r has no plan (%s)", mission.name, exc)
        return mission.to_dict(), None


def follow_runtime(scene: MissionScene, runtime: Runtime) -> Callable[[dict[str, Any]], None]:
    """The runtime's ``on_state`` callback: draws a run's mission when it starts, then updates.

    Called from the app's event loop, it also starts the idle watch there: with no run active the
    scene shows :func:`idle_mission` (planned in a worker thread), drawn within moments of the
    server's start, and again whenever the choice changes."""
    shown: dict[str, Any] = {"key": None}

    def on_state(state: dict[str, Any]) -> None:
        try:
            if state.get("run_id") != scene.run_id and runtime.mission_doc is not None:
                scene.set_mission(runtime.mission_doc, runtime.plan_doc)
            shown["key"] = ("live", state.get("run_id"))
            scene.update(state)
        except Exception:  # the scene must never break a run
            log.exception("scene update failed")

    async def show_idle() -> None:
        if runtime.active or scene.server is None:
            return
        pick = await asyncio.to_thread(idle_mission, runtime.store)
        if pick is None:
            return
        key, body, run_id = pick
        if key == shown["key"] or (run_id is not None and shown["key"] == ("live", run_id)):
            return
        mission, plan = await asyncio.to_thread(_plan_of, body)
        last = (await asyncio.to_thread(runtime.store.last_state, run_id)) if run_id is not None else None
        if runtime.active or scene.server is None:
            return
        scene.set_mission(mission, plan)
        shown["key"] = key
        if last is not None and run_id is not None:
            status = (runtime.store.get_run(run_id) or {}).get("status", "completed")
            scene.update({**last, "run_id": run_id, "status": status})
        log.info("scene: showing %s", f"the last run {run_id}'s mission" if run_id else "the newest saved mission")

    async def watch() -> None:
        while scene.server is not None:
            try:
                await show_idle()
            except Exception:  # a bad stored mission must not stop the watch
                log.exception("scene: the idle mission cannot be drawn")
            await asyncio.sleep(IDLE_CHECK_S)

    try:
        scene.idle_watch = asyncio.get_running_loop().create_task(watch(), name="scene-idle-mission")
    except RuntimeError:  # no running loop: no idle watch (the runs are still followed)
        pass
    return on_state

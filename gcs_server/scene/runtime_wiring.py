"""The scene on the runtime: the panel's callbacks (:func:`runtime_controls`) and the state
callback that draws a run's mission and moves the live nodes (:func:`follow_runtime`)."""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from gcs_server.runtime import Runtime
    from gcs_server.scene.mission_scene import MissionScene
    from gcs_server.store import Store

log = logging.getLogger(__name__)


def runtime_controls(store: Store, runtime: Runtime) -> dict[str, Any]:
    """The panel's callbacks on the runtime: start the mission of the latest run (else the newest
    stored mission), abort or trigger the recovery test of the active run.  Errors (RunConflict...)
    propagate to the panel."""
    from gcs_server.runtime import RunConflict

    async def on_start(seed: int) -> None:
        runs = store.list_runs()
        m = store.get_mission(runs[-1]["mission_id"]) if runs else None
        if m is None:
            missions = store.list_missions()
            if not missions:
                raise RunConflict("no stored mission: create one in the console first")
            m = store.get_mission(missions[-1]["id"])
        assert m is not None
        runtime.start(m["id"], m["mission"], seed, None)

    def active_run() -> str:
        if runtime.run_id is None or not runtime.active:
            raise RunConflict("no active run")
        return runtime.run_id

    async def on_abort() -> None:
        runtime.abort(active_run())

    async def on_recovery_test(duration_s: float) -> None:
        runtime.recovery_test(active_run(), duration_s)

    return {"on_start": on_start, "on_abort": on_abort, "on_recovery_test": on_recovery_test}


def follow_runtime(scene: MissionScene, runtime: Runtime) -> Callable[[dict[str, Any]], None]:
    """The runtime's ``on_state`` callback: draws a run's mission when it starts, then updates."""
    def on_state(state: dict[str, Any]) -> None:
        try:
            if state.get("run_id") != scene.run_id and runtime.mission_doc is not None:
                scene.set_mission(runtime.mission_doc, runtime.plan_doc)
            scene.update(state)
        except Exception:  # the scene must never break a run
            log.exception("scene update failed")
    return on_state

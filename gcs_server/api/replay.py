"""A past (or the running) run's record for the console's replay: ``GET /api/runs/{id}/record``."""

from __future__ import annotations

import logging

from fastapi import APIRouter, HTTPException, status

from gcs_server.api.deps import StoreDep
from gcs_server.api.errors import errors
from gcs_server.schemas import RunRecord

log = logging.getLogger(__name__)

router = APIRouter(prefix="/api/runs", tags=["replay"])


@router.get("/{run_id}/record", responses=errors(404))
def record(run_id: str, store: StoreDep) -> RunRecord:
    """The run's recorded states, events and mode changes (404 for an unknown run)."""
    run = store.get_run(run_id)
    if run is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no run {run_id!r}")
    states = store.states(run_id)
    duration = float(states[-1].get("t_s") or 0.0) if states else 0.0
    rate = (len(states) - 1) / duration if len(states) > 1 and duration > 0 else 0.0
    log.debug("record of run %s: %d states over %.1f s", run_id, len(states), duration)
    return RunRecord(run_id=run_id, status=run["status"], mission_id=run["mission_id"], duration_s=duration,
                     rate_hz=round(rate, 3), states=states, events=store.events(run_id), modes=run["modes"])

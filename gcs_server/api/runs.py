"""Runs: start (one at a time), list, read, abort, recovery test, telemetry and events."""

from __future__ import annotations

import asyncio
import csv
import io
import json

from fastapi import APIRouter, HTTPException, status
from fastapi.responses import PlainTextResponse

from auslun_core.mission import MissionError
from auslun_core.planning import PlanningError
from gcs_server.api.deps import Auth, RuntimeDep, StoreDep, unprocessable
from gcs_server.api.errors import errors
from gcs_server.runtime import NoSuchRun, RunConflict
from gcs_server.schemas import RecoveryTest, RunCreate, RunPublic, StateMessage
from gcs_server.store import TELEMETRY_COLUMNS

router = APIRouter(prefix="/api/runs", tags=["runs"])


class CsvResponse(PlainTextResponse):
    media_type = "text/csv"


class NdjsonResponse(PlainTextResponse):
    media_type = "application/x-ndjson"


def _conflict(exc: Exception) -> HTTPException:
    return HTTPException(status.HTTP_409_CONFLICT, str(exc))


@router.post("", status_code=status.HTTP_201_CREATED, dependencies=[Auth],
             responses=errors(404, 409, e404="no such mission", e409="a run is already active, the vehicle is "
                              "not ready, the mission cannot be planned or lacks its templates (the reason is "
                              "given)"))
async def start(req: RunCreate, store: StoreDep, runtime: RuntimeDep) -> RunPublic:
    """Start a run (one at a time).  A stored mission the planner cannot plan (a polygon outside
    the sector or beyond the detection range, ...) is a 409 naming the field: the request is
    well formed, the mission it names cannot be flown; a bad scenario is a 422."""
    if req.scenario is not None and "mission" in req.scenario:
        raise unprocessable("scenario.mission", "not taken: the run flies the stored mission of mission_id")
    m = await asyncio.to_thread(store.get_mission, req.mission_id)
    if m is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no mission {req.mission_id!r}")
    try:
        rid = await runtime.start(req.mission_id, m["mission"], req.seed, req.scenario)
    except RunConflict as exc:
        raise _conflict(exc) from exc
    except MissionError as exc:
        if isinstance(exc, PlanningError) or exc.field == "mission" or exc.field.startswith("mission."):
            field = exc.field.removeprefix("mission.")
            raise HTTPException(status.HTTP_409_CONFLICT, f"mission {req.mission_id!r} cannot be flown: {field}: "
                                f"{exc.reason}") from exc
        raise unprocessable(f"scenario.{exc.field}", exc.reason) from exc
    return await get(rid, store, runtime)


@router.get("")
def list_(store: StoreDep) -> list[RunPublic]:
    return [RunPublic(**r) for r in store.list_runs()]


@router.get("/{run_id}", responses=errors(404))
async def get(run_id: str, store: StoreDep, runtime: RuntimeDep) -> RunPublic:
    # the store in a worker thread: its lock may be held by the writer through a WAL checkpoint
    # (130 ms measured, more on a busy disk), and the event loop that streams the state must not wait
    r = await asyncio.to_thread(store.get_run, run_id)
    if r is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no run {run_id!r}")
    snap = runtime.state if runtime.run_id == run_id else None
    if snap is not None and snap.get("mode"):
        r["mode"] = snap["mode"]
    return RunPublic(**r, snapshot=None if snap is None else StateMessage.model_validate(snap))


@router.post("/{run_id}/abort", dependencies=[Auth], responses=errors(404, 409, e409="the run has ended"))
async def abort(run_id: str, runtime: RuntimeDep) -> dict[str, str]:
    try:
        runtime.abort(run_id)
    except NoSuchRun as exc:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no run {run_id!r}") from exc
    except RunConflict as exc:
        raise _conflict(exc) from exc
    return {"status": "abort requested"}


@router.post("/{run_id}/recovery-test", dependencies=[Auth],
             responses=errors(404, 409, e409="the run has ended or is not in GUIDE (the reason is given)"))
async def recovery_test(run_id: str, req: RecoveryTest, runtime: RuntimeDep) -> dict[str, str]:
    try:
        runtime.recovery_test(run_id, req.duration_s)
    except NoSuchRun as exc:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no run {run_id!r}") from exc
    except RunConflict as exc:
        raise _conflict(exc) from exc
    return {"status": f"forced visual loss of {req.duration_s:g} s requested"}


@router.get("/{run_id}/telemetry.csv", response_class=CsvResponse,
            responses={200: {"content": {"text/csv": {"schema": {"type": "string"}}}}, **errors(404)})
def telemetry(run_id: str, store: StoreDep) -> PlainTextResponse:
    if store.get_run(run_id) is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no run {run_id!r}")
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(TELEMETRY_COLUMNS)
    w.writerows(store.telemetry(run_id))
    return CsvResponse(buf.getvalue())


@router.get("/{run_id}/events.jsonl", response_class=NdjsonResponse,
            responses={200: {"content": {"application/x-ndjson": {"schema": {"type": "string"}}}}, **errors(404)})
def events(run_id: str, store: StoreDep) -> PlainTextResponse:
    if store.get_run(run_id) is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no run {run_id!r}")
    text = "".join(json.dumps(e, default=float) + "\n" for e in store.events(run_id))
    return NdjsonResponse(text)

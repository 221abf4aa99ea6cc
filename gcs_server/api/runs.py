"""Runs: start (one at a time), list, read, abort, recovery test, telemetry and events."""

from __future__ import annotations

import asyncio
import csv
import io
import json

from fastapi import APIRouter, HTTPException, status
from fastapi.responses import PlainTextResponse

from auslun_core.mission import MissionError
from gcs_server.api.deps import Auth, RuntimeDep, StoreDep, unprocessable
from gcs_server.runtime import NoSuchRun, RunConflict
from gcs_server.schemas import RecoveryTest, RunCreate, RunPublic, StateMessage
from gcs_server.store import TELEMETRY_COLUMNS

router = APIRouter(prefix="/api/runs", tags=["runs"])


def _conflict(exc: Exception) -> HTTPException:
    return HTTPException(status.HTTP_409_CONFLICT, str(exc))


@router.post("", status_code=status.HTTP_201_CREATED, dependencies=[Auth])
async def start(req: RunCreate, store: StoreDep, runtime: RuntimeDep) -> RunPublic:
    m = await asyncio.to_thread(store.get_mission, req.mission_id)
    if m is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no mission {req.mission_id!r}")
    try:
        rid = await runtime.start(req.mission_id, m["mission"], req.seed, req.scenario)
    except RunConflict as exc:
        raise _conflict(exc) from exc
    except MissionError as exc:
        raise unprocessable(f"scenario.{exc.field}", exc.reason) from exc
    return await get(rid, store, runtime)


@router.get("")
def list_(store: StoreDep) -> list[RunPublic]:
    return [RunPublic(**r) for r in store.list_runs()]


@router.get("/{run_id}")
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


@router.post("/{run_id}/abort", dependencies=[Auth])
async def abort(run_id: str, runtime: RuntimeDep) -> dict[str, str]:
    try:
        runtime.abort(run_id)
    except NoSuchRun as exc:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no run {run_id!r}") from exc
    except RunConflict as exc:
        raise _conflict(exc) from exc
    return {"status": "abort requested"}


@router.post("/{run_id}/recovery-test", dependencies=[Auth])
async def recovery_test(run_id: str, req: RecoveryTest, runtime: RuntimeDep) -> dict[str, str]:
    try:
        runtime.recovery_test(run_id, req.duration_s)
    except NoSuchRun as exc:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no run {run_id!r}") from exc
    except RunConflict as exc:
        raise _conflict(exc) from exc
    return {"status": f"forced visual loss of {req.duration_s:g} s requested"}


@router.get("/{run_id}/telemetry.csv", response_class=PlainTextResponse)
def telemetry(run_id: str, store: StoreDep) -> PlainTextResponse:
    if store.get_run(run_id) is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no run {run_id!r}")
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(TELEMETRY_COLUMNS)
    w.writerows(store.telemetry(run_id))
    return PlainTextResponse(buf.getvalue(), media_type="text/csv")


@router.get("/{run_id}/events.jsonl", response_class=PlainTextResponse)
def events(run_id: str, store: StoreDep) -> PlainTextResponse:
    if store.get_run(run_id) is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no run {run_id!r}")
    text = "".join(json.dumps(e, default=float) + "\n" for e in store.events(run_id))
    return PlainTextResponse(text, media_type="application/x-ndjson")

"""A MAVLink run's files (:mod:`gcs_server.records`): ``GET /api/runs/{id}/link.tlog`` (the link,
for ``auslun replay``, ``mavlogdump.py`` or MAVExplorer), ``run.json`` (the manifest the replay
needs beside it) and ``video.ts`` (the video as received).  404 for an unknown run or one without
that file (a simulator run, a MAVLink run without video)."""

from __future__ import annotations

from pathlib import Path

from fastapi import APIRouter, HTTPException, Request, status
from fastapi.responses import FileResponse

from gcs_server.api.deps import StoreDep
from gcs_server.api.errors import errors
from gcs_server.records import RunFiles, run_files

router = APIRouter(prefix="/api/runs", tags=["runs"])


def _files(request: Request, store: StoreDep, run_id: str) -> RunFiles:
    if store.get_run(run_id) is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no run {run_id!r}")
    return run_files(request.app.state.settings.data_dir, run_id)  # a stored id is a valid one


def _file(path: Path, run_id: str, what: str, media_type: str) -> FileResponse:
    if not path.is_file():
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"run {run_id!r} has no {what}")
    return FileResponse(path, media_type=media_type, filename=f"{run_id}{path.suffix}")


@router.get("/{run_id}/link.tlog", response_class=FileResponse,
            responses={200: {"content": {"application/octet-stream": {}}, "description": "the run's .tlog"},
                       **errors(404, e404="unknown run, or a run without a MAVLink record")})
def link_tlog(run_id: str, request: Request, store: StoreDep) -> FileResponse:
    """The run's MAVLink telemetry log (both directions, MAVProxy's format; while the run goes,
    what was written so far)."""
    return _file(_files(request, store, run_id).tlog, run_id, "MAVLink record (.tlog)", "application/octet-stream")


@router.get("/{run_id}/run.json", response_class=FileResponse,
            responses={200: {"content": {"application/json": {}}, "description": "the run's manifest"},
                       **errors(404, e404="unknown run, or a run without a MAVLink record")})
def run_manifest(run_id: str, request: Request, store: StoreDep) -> FileResponse:
    """What ``auslun replay`` needs beside the tlog: save it as the tlog's name with ``.json``."""
    return _file(_files(request, store, run_id).manifest, run_id, "run manifest", "application/json")


@router.get("/{run_id}/video.ts", response_class=FileResponse,
            responses={200: {"content": {"video/mp2t": {}}, "description": "the run's video"},
                       **errors(404, e404="unknown run, or no video was received")})
def video_ts(run_id: str, request: Request, store: StoreDep) -> FileResponse:
    """The video as received during the run (MPEG-TS, up to the server's ``record_video_mb``)."""
    return _file(_files(request, store, run_id).video, run_id, "video recording", "video/mp2t")

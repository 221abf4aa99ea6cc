"""A past (or the running) run's record for the console's replay: ``GET /api/runs/{id}/record``
(states, events, modes), and its camera-view frames: ``GET /api/runs/{id}/frames`` (their index)
and ``GET /api/runs/{id}/frames/{t_s}`` (one frame).

A frame is addressed by mission time, not by its place in the list: the record of a running run
grows and a long one is thinned (:class:`gcs_server.camera_feed.FrameRecorder`), which would move
the places, while a frame's time stays its key.  ``/frames/{t_s}`` answers the frame recorded at
or just before ``t_s`` (its exact time from the index gives that very frame), as the same packed
message the live view's socket sends (:func:`gcs_server.camera_feed.pack`: 4-byte big-endian
header length, the JSON header, the JPEG), so that the console's camera view draws it unchanged;
``?format=jpeg`` gives the bare JPEG with the header as JSON in the ``X-Frame-Header`` response
header (to look at one in a browser or with curl).
"""

from __future__ import annotations

import json
import logging
from typing import Annotated, Literal

from fastapi import APIRouter, HTTPException, Path, Query, Response, status

from gcs_server.api.deps import StoreDep
from gcs_server.api.errors import errors
from gcs_server.camera_feed import pack
from gcs_server.schemas import FrameIndex, RunRecord

log = logging.getLogger(__name__)

router = APIRouter(prefix="/api/runs", tags=["replay"])

#: the packed frame's media type (a header length, the JSON header, the JPEG)
FRAME_MEDIA_TYPE = "application/vnd.auslun.frame"


def _no_run(run_id: str) -> HTTPException:
    return HTTPException(status.HTTP_404_NOT_FOUND, f"no run {run_id!r}")


@router.get("/{run_id}/record", responses=errors(404))
def record(run_id: str, store: StoreDep) -> RunRecord:
    """The run's recorded states, events and mode changes (404 for an unknown run)."""
    run = store.get_run(run_id)
    if run is None:
        raise _no_run(run_id)
    states = store.states(run_id)
    duration = float(states[-1].get("t_s") or 0.0) if states else 0.0
    rate = (len(states) - 1) / duration if len(states) > 1 and duration > 0 else 0.0
    log.debug("record of run %s: %d states over %.1f s", run_id, len(states), duration)
    return RunRecord(run_id=run_id, status=run["status"], mission_id=run["mission_id"], duration_s=duration,
                     rate_hz=round(rate, 3), states=states, events=store.events(run_id), modes=run["modes"])


@router.get("/{run_id}/frames", responses=errors(404))
def frames(run_id: str, store: StoreDep) -> FrameIndex:
    """The run's recorded camera frames: mission time and frame id of each (404 for an unknown run;
    an empty index for a run recorded without them)."""
    if store.get_run(run_id) is None:
        raise _no_run(run_id)
    index = store.frame_index(run_id)
    return FrameIndex(run_id=run_id, count=len(index), t_s=[t for t, _, _ in index],
                      frame_id=[f for _, f, _ in index], bytes_total=sum(n for _, _, n in index))


@router.get("/{run_id}/frames/{t_s}", response_class=Response,
            responses={200: {"content": {FRAME_MEDIA_TYPE: {}, "image/jpeg": {}},
                             "description": "the packed frame (or, with format=jpeg, its JPEG)"},
                       **errors(404, 422, e404="no such run, or no frame recorded by then")})
def frame(run_id: str, store: StoreDep,
          t_s: Annotated[float, Path(ge=0, allow_inf_nan=False,
                                     description="mission time, s: the frame recorded at or just before it")],
          format: Annotated[Literal["packed", "jpeg"], Query(  # noqa: A002 - the query's name
              description="packed (default): header length, JSON header, JPEG; jpeg: the JPEG, the header in "
                          "X-Frame-Header")] = "packed") -> Response:
    """The run's camera frame recorded at or just before mission time ``t_s`` (404 for an unknown
    run, or none recorded by then; 422 for a bad ``t_s`` or ``format``)."""
    if store.get_run(run_id) is None:
        raise _no_run(run_id)
    got = store.frame_at(run_id, t_s)
    if got is None:
        n = store.frame_count(run_id)
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"run {run_id!r} has no camera frame recorded at or before "
                            f"t = {t_s:g} s" + ("" if n else " (no camera frames were recorded for this run)"))
    header, jpeg = got
    if format == "jpeg":
        return Response(jpeg, media_type="image/jpeg",
                        headers={"X-Frame-Header": json.dumps(header, separators=(",", ":"))})
    return Response(pack(header, jpeg), media_type=FRAME_MEDIA_TYPE)

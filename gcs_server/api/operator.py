"""The operator's actions through the camera view (token-protected, each an event of the run):
designate the target or the USV by a box drawn on a frame, manual pod control, resume.

Degrees at this edge; boxes normalised as in :class:`~auslun_core.observation.Detection`
(``u`` right and ``v`` down in [-1, 1], centre of the box; ``width``, ``height`` fractions of the
image's).  A designation names the camera-view frame it was drawn on (``frame_id`` of
``/ws/video``); the server resolves that frame's mission time and pose (409 if the frame is too
old or unknown).

On the video link (the GCS's template detector), a designation also crops the box's pixels from
the frame it was drawn on (the JPEG the console showed) and makes it that identity's template for
the rest of the run (:meth:`gcs_server.runtime.Runtime.designate`; 422 naming ``box`` for a box
smaller than 16 px a side or flat inside); the answer then says the template's size
(``template_px``).  On the simulator the detections are the simulated detector's: no template.
"""

from __future__ import annotations

import math
from typing import Literal

from fastapi import APIRouter, HTTPException, Request, status
from pydantic import BaseModel, Field

from gcs_server.api.deps import Auth, RuntimeDep, unprocessable
from gcs_server.api.errors import errors
from gcs_server.api.templates import crop_template
from gcs_server.camera_feed import CameraFeed
from gcs_server.runtime import NoSuchRun, RunConflict

router = APIRouter(prefix="/api/runs", tags=["operator"])

#: the largest rate (deg/s) the API takes; the supervisor limits it to the pod's slew rate
MAX_RATE_DEG_S = 360.0


class Box(BaseModel):
    u: float = Field(ge=-1.0, le=1.0, description="box centre, right positive, normalised [-1, 1]")
    v: float = Field(ge=-1.0, le=1.0, description="box centre, down positive, normalised [-1, 1]")
    width: float = Field(gt=0.0, le=2.0, description="box width, fraction of the image width")
    height: float = Field(gt=0.0, le=2.0, description="box height, fraction of the image height")


class Designate(BaseModel):
    frame_id: int = Field(ge=0, description="the /ws/video frame the box was drawn on")
    identity: Literal["target", "usv"]
    box: Box
    reason: str = Field("", max_length=200, description="the operator's words, for the event")


class PodControl(BaseModel):
    pitch_rate_deg_s: float = Field(0.0, ge=-MAX_RATE_DEG_S, le=MAX_RATE_DEG_S, description="positive down")
    yaw_rate_deg_s: float = Field(0.0, ge=-MAX_RATE_DEG_S, le=MAX_RATE_DEG_S, description="positive left")
    hfov_rate_deg_s: float = Field(0.0, ge=-MAX_RATE_DEG_S, le=MAX_RATE_DEG_S, description="positive wider")
    pitch_deg: float | None = Field(None, ge=-90.0, le=90.0)
    yaw_deg: float | None = Field(None, ge=-360.0, le=360.0)
    hfov_deg: float | None = Field(None, gt=0.0, le=180.0)
    reason: str = Field("", max_length=200)


class Resume(BaseModel):
    reason: str = Field("", max_length=200)


def _call(run_id: str, fn: object, *args: object, **kw: object) -> None:
    try:
        fn(run_id, *args, **kw)  # type: ignore[operator]
    except NoSuchRun as exc:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no run {run_id!r}") from exc
    except RunConflict as exc:
        raise HTTPException(status.HTTP_409_CONFLICT, str(exc)) from exc


def _rad(x: float | None) -> float | None:
    return None if x is None else math.radians(x)


@router.post("/{run_id}/designate", dependencies=[Auth],
             responses=errors(404, 409, e409="the frame is unknown, too old or another run's; the run is not active "
                              "or not in a mode that takes a designation (the reason is given)"))
async def designate(run_id: str, req: Designate, request: Request, runtime: RuntimeDep) -> dict[str, object]:
    feed: CameraFeed = request.app.state.camera_feed
    frame = feed.frame(req.frame_id)
    if frame is None:
        held = feed.frame_ids
        raise HTTPException(status.HTTP_409_CONFLICT, f"frame {req.frame_id} is unknown or too old: the server holds "
                            + ("no frame" if held is None else f"frames {held[0]}-{held[1]}"))
    if frame.get("run_id") not in (None, run_id):
        raise HTTPException(status.HTTP_409_CONFLICT, f"frame {req.frame_id} belongs to run {frame['run_id']}")
    b = req.box
    template = None
    try:
        if frame.get("source") == "video" and runtime.run_id == run_id and runtime.template_detector:
            img = feed.frame_image(req.frame_id)
            if img is None:
                raise HTTPException(status.HTTP_409_CONFLICT, f"frame {req.frame_id}: its image is no longer held")
            template = crop_template(img, b.u, b.v, b.width, b.height)
        _call(run_id, runtime.designate, float(frame["t_s"]), req.identity, (b.u, b.v, b.width, b.height),
              reason=req.reason, template=template, frame_id=req.frame_id)
    except ValueError as exc:
        field, _, reason = str(exc).partition(": ")
        raise unprocessable(field, reason) from exc
    out: dict[str, object] = {"status": f"{req.identity} designation on frame {req.frame_id} requested",
                              "t_s": frame["t_s"]}
    if template is not None:
        out["template_px"] = [int(template.shape[1]), int(template.shape[0])]
    return out


@router.post("/{run_id}/pod", dependencies=[Auth], responses=errors(404, 409, e409="the run is not active"))
async def pod(run_id: str, req: PodControl, runtime: RuntimeDep) -> dict[str, str]:
    _call(run_id, runtime.pod,
          (math.radians(req.pitch_rate_deg_s), math.radians(req.yaw_rate_deg_s), math.radians(req.hfov_rate_deg_s)),
          (_rad(req.pitch_deg), _rad(req.yaw_deg), _rad(req.hfov_deg)), reason=req.reason)
    return {"status": "manual pod command queued"}


@router.post("/{run_id}/resume", dependencies=[Auth],
             responses=errors(404, 409, e409="the run is not active or not in MANUAL"))
async def resume(run_id: str, runtime: RuntimeDep, req: Resume | None = None) -> dict[str, str]:
    _call(run_id, runtime.resume, reason="" if req is None else req.reason)
    return {"status": "resume requested"}


__all__ = ["router"]

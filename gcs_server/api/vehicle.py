"""The vehicle's pod on a MAVLink link: who holds it, and the operator taking it back."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, HTTPException, Request, status

from gcs_server.api.deps import Auth
from gcs_server.api.errors import errors

NO_POD = errors(409, e409="the server runs the embedded simulator: no pod to contest")

router = APIRouter(prefix="/api/vehicle", tags=["vehicle"])


def _pod(request: Request) -> Any:
    vehicle = getattr(request.app.state, "vehicle", None)
    pod = None if vehicle is None else vehicle.pod
    if pod is None:
        raise HTTPException(status.HTTP_409_CONFLICT, "the server runs the embedded simulator (--link sim): "
                            "its pod has no other controller to take it")
    return pod


@router.get("/pod", responses=NO_POD)
def pod_status(request: Request) -> dict[str, Any]:
    """Who holds the gimbal (``ours``, ``taken`` with ``taken_by``, ``not yet``), the contests seen,
    the pod fault and the last notices (another GCS's commands, moves, zooms)."""
    return dict(_pod(request).status())


@router.post("/pod/take-control", dependencies=[Auth], responses=NO_POD)
def take_control(request: Request) -> dict[str, Any]:
    """Take the gimbal back from another controller (MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE with our
    ids, re-sent until the gimbal manager names us).  ``sent`` is false when it is ours already."""
    pod = _pod(request)
    sent = pod.take_control()
    return {"sent": sent, "pod": pod.status()}

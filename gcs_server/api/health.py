"""GET /api/health: the server's status, its link and what has been heard from the vehicle."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, HTTPException, Request, status

from auslun_core import __version__
from gcs_server.access import Principal
from gcs_server.api.deps import BearerDep
from gcs_server.schemas import Health

router = APIRouter(prefix="/api", tags=["health"])


@router.get("/health")
def health(request: Request) -> Health:
    """Server status, the link, and on a MAVLink link what has been heard from the vehicle (open,
    like the other read-only routes); the store's write failures (``status`` is ``degraded``
    while writes fail) and the state stream's counters."""
    vehicle = getattr(request.app.state, "vehicle", None)
    status = vehicle.status() if vehicle is not None else None
    if vehicle is not None and status is not None:
        status["link_errors"] = vehicle.link.errors.as_dict()  # what the link received and could not use
    storage = request.app.state.store.health.as_dict()
    storage["pending_writes"] = request.app.state.runtime.writer.pending
    storage["writer_errors"] = request.app.state.runtime.writer.errors
    return Health(status="ok" if storage["ok"] else "degraded", version=__version__,
                  link=request.app.state.settings.link, vehicle=status,
                  storage=storage, stream=request.app.state.broadcaster.stats())


@router.get("/auth")
def auth_check(request: Request, _cred: BearerDep) -> dict[str, Any]:
    """The role of the credential (the bearer token, else the console's session cookie): 200 with
    ``role`` ``operator`` or ``viewer`` (read-only), 401 without a valid one.  ``commands``: whether
    this credential commands (the operator's bearer token only); ``reads_need_token``: whether
    reads need a token here (off loopback)."""
    who: Principal | None = getattr(request.state, "principal", None)
    if who is None or who.role is None:
        raise HTTPException(status.HTTP_401_UNAUTHORIZED, "missing or wrong bearer token (see the token and "
                            "viewer-token files in the data directory)", headers={"WWW-Authenticate": "Bearer"})
    return {"status": "ok", "role": who.role, "via": who.via, "commands": who.operator,
            "reads_need_token": request.app.state.settings.reads_need_token}

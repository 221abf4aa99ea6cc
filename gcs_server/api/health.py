"""GET /api/health: the server's status, its link and what has been heard from the vehicle."""

from __future__ import annotations

from fastapi import APIRouter, Request

from auslun_core import __version__
from gcs_server.api.deps import Auth
from gcs_server.schemas import Health

router = APIRouter(prefix="/api", tags=["health"])


@router.get("/health")
def health(request: Request) -> Health:
    """Server status, the link, and on a MAVLink link what has been heard from the vehicle (open,
    like the other read-only routes); the store's write failures (``status`` is ``degraded``
    while writes fail) and the state stream's counters."""
    vehicle = getattr(request.app.state, "vehicle", None)
    status = vehicle.status() if vehicle is not None else None
    if status is not None:
        status["link_errors"] = vehicle.link.errors.as_dict()  # what the link received and could not use
    storage = request.app.state.store.health.as_dict()
    storage["pending_writes"] = request.app.state.runtime.writer.pending
    storage["writer_errors"] = request.app.state.runtime.writer.errors
    return Health(status="ok" if storage["ok"] else "degraded", version=__version__,
                  link=request.app.state.settings.link, vehicle=status,
                  storage=storage, stream=request.app.state.broadcaster.stats())


@router.get("/auth", dependencies=[Auth])
def auth_check() -> dict[str, str]:
    """Whether the bearer token is the operator's: 200 if it is, 401 otherwise (the console's
    token field says at once whether the token is right, not at the first action)."""
    return {"status": "ok", "role": "operator"}

"""GET /api/health: the server's status, its link and what has been heard from the vehicle."""

from __future__ import annotations

from fastapi import APIRouter, Request

from auslun_core import __version__
from gcs_server.schemas import Health

router = APIRouter(prefix="/api", tags=["health"])


@router.get("/health")
def health(request: Request) -> Health:
    """Server status, the link, and on a MAVLink link what has been heard from the vehicle (open,
    like the other read-only routes)."""
    vehicle = getattr(request.app.state, "vehicle", None)
    return Health(status="ok", version=__version__, link=request.app.state.settings.link,
                  vehicle=vehicle.status() if vehicle is not None else None)

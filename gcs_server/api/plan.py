"""POST /api/plan: the planner's output for a mission body (nothing saved)."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Body

from auslun_core.mission import MissionError
from gcs_server.api.deps import unprocessable, validated_mission

router = APIRouter(prefix="/api", tags=["plan"])


def plan_document(body: Any) -> dict[str, Any]:
    from auslun_core.cli import _jsonable, _plan_document

    mission = validated_mission(body)
    try:
        doc = _plan_document(mission, "auto", True)
    except MissionError as exc:
        raise unprocessable(exc.field, exc.reason) from exc
    doc.pop("_plan", None)
    doc.pop("_baseline_plan", None)
    out: dict[str, Any] = _jsonable(doc)
    return out


@router.post("/plan")
def plan(
    body: Annotated[dict[str, Any], Body(description="a mission-file object (degrees, metres)")],
) -> dict[str, Any]:
    """The output of `auslun plan --json --baseline` for this mission."""
    return plan_document(body)

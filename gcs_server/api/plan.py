"""POST /api/plan: the planner's output for a mission body (nothing saved)."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Body

from auslun_core.mission import MissionError
from auslun_core.planning.report import jsonable, plan_document
from gcs_server.api.deps import unprocessable, validated_mission

router = APIRouter(prefix="/api", tags=["plan"])


def plan_response(body: Any) -> dict[str, Any]:
    """The plan document of ``auslun plan --json --baseline`` for a mission-file object; 422
    naming the field when the body is not a valid mission."""
    mission = validated_mission(body)
    try:
        doc = plan_document(mission, "auto", with_baseline=True)
    except MissionError as exc:
        raise unprocessable(exc.field, exc.reason) from exc
    out: dict[str, Any] = jsonable(doc)
    return out


@router.post("/plan")
def plan(
    body: Annotated[dict[str, Any], Body(description="a mission-file object (degrees, metres)")],
) -> dict[str, Any]:
    """The output of `auslun plan --json --baseline` for this mission."""
    return plan_response(body)

"""POST /api/plan: the planner's output for a mission body (nothing saved), with the ground
footprint of each of its segments for the map.

It takes the very bodies ``POST /api/missions`` takes (the mission file as it is; a GeoJSON or
KML polygon by content type, with the origin as query parameters): one reader,
:func:`gcs_server.api.missions.mission_document`.  A valid mission the planner cannot plan (the
polygon outside the admissible sector, beyond the detection range, ...) is a 422 naming the
field like a validation error, with the type ``planning_error``."""

from __future__ import annotations

import math
from typing import Any, cast

import numpy as np
from fastapi import APIRouter, Request
from starlette.concurrency import run_in_threadpool

from auslun_core.camera import vfov_from_hfov
from auslun_core.mission import MissionError
from auslun_core.planning.plan import ScanPlan
from auslun_core.planning.report import jsonable, plan_report
from gcs_server.api.deps import unprocessable, validated_mission
from gcs_server.api.errors import errors
from gcs_server.api.missions import MISSION_BODY, AltQuery, LatQuery, LonQuery, media_type, mission_document, read_body
from gcs_server.scene.geometry import capped_range_m, footprint_band_m, sector_outline_xy
from gcs_server.schemas import FootprintOut, PlanOut

router = APIRouter(prefix="/api", tags=["plan"])

#: the far edge of a footprint is cut at this multiple of the polygon's farthest range (+ 1 m),
#: as the coverage figures are (auslun_core.planning.coverage)
FAR_CAP_FACTOR = 1.05
#: outline points along the arcs, at most this far apart in yaw
OUTLINE_STEP_RAD = math.radians(1.0)


def footprints(plan: ScanPlan) -> list[FootprintOut]:
    """The annular-sector footprint of every segment of ``plan``, in flown order (degrees here)."""
    m = plan.mission
    ux, uy = m.uav_xy_m
    verts = np.asarray(m.polygon_xy_m, dtype=float) - (ux, uy)
    cap_m = FAR_CAP_FACTOR * float(np.hypot(verts[:, 0], verts[:, 1]).max()) + 1.0
    out: list[FootprintOut] = []
    for i, ring in enumerate(plan.rings):
        for k, sweep in enumerate(ring.sweeps):
            for seg in sweep.segments:
                vfov = vfov_from_hfov(seg.hfov_rad, m.pod.aspect_ratio)
                near, far, capped = footprint_band_m(m.altitude_m, seg.pitch_rad, vfov, cap_m)
                outline = sector_outline_xy((ux, uy), near, far, seg.yaw_start_rad, seg.yaw_end_rad,
                                            step_rad=OUTLINE_STEP_RAD)
                out.append(FootprintOut(
                    segment=len(out), ring=i, chain=k, near_m=near, far_m=far, far_capped=capped,
                    axis_m=min(max(capped_range_m(m.altitude_m, seg.pitch_rad, cap_m), near), far),
                    yaw_start_deg=math.degrees(seg.yaw_start_rad), yaw_end_deg=math.degrees(seg.yaw_end_rad),
                    pitch_deg=math.degrees(seg.pitch_rad), hfov_deg=math.degrees(seg.hfov_rad),
                    vfov_deg=math.degrees(vfov), polygon_xy_m=np.round(outline, 2).tolist()))
    return out


def plan_response(body: Any) -> dict[str, Any]:
    """The plan document of ``auslun plan --json --baseline`` for a mission-file object, plus
    ``footprints``; 422 naming the field when the body is not a valid mission or cannot be
    planned."""
    mission = validated_mission(body)
    try:
        report = plan_report(mission, "auto", with_baseline=True)
    except MissionError as exc:
        err = unprocessable(exc.field, exc.reason)
        cast(list[dict[str, Any]], err.detail)[0]["type"] = "planning_error"
        raise err from exc
    out: dict[str, Any] = jsonable(report.document)
    out["footprints"] = [f.model_dump() for f in footprints(report.plan)]
    return out


def _plan_sync(raw: bytes, ctype: str, origin: tuple[float, float, float] | None) -> dict[str, Any]:
    return plan_response(mission_document(raw, ctype, None, origin))


@router.post("/plan", response_model=PlanOut, openapi_extra=MISSION_BODY,
             responses=errors(415, 422, e422="bad input, or a valid mission the planner cannot plan (type "
                                            "'planning_error'): each field and the reason"))
async def plan(request: Request, origin_lat: LatQuery = None, origin_lon: LonQuery = None,
               origin_alt: AltQuery = 0.0) -> dict[str, Any]:
    """The output of `auslun plan --json --baseline` for this mission, and each segment's
    footprint on the water (``footprints``) for the map.  The same bodies as ``POST
    /api/missions``."""
    raw = await read_body(request)
    origin = None if origin_lat is None or origin_lon is None else (origin_lat, origin_lon, origin_alt)
    # planning takes up to seconds: off the event loop
    return await run_in_threadpool(_plan_sync, raw, media_type(request.headers.get("content-type")), origin)

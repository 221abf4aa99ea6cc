"""Missions: create, list, read, replace, delete, import a file."""

from __future__ import annotations

import json
from typing import Annotated, Any

from fastapi import APIRouter, File, HTTPException, Query, UploadFile, status

from auslun_core.mission import MissionError
from gcs_server.api.deps import Auth, StoreDep, unprocessable, validated_mission
from gcs_server.geo import mission_from_geo
from gcs_server.schemas import MissionCreate, MissionPublic, MissionSummary

router = APIRouter(prefix="/api/missions", tags=["missions"])


def _body(req: MissionCreate) -> dict[str, Any]:
    if req.mission is not None:
        body = dict(req.mission)
        if req.name:
            body["name"] = req.name
    else:
        o = req.origin
        try:
            body = mission_from_geo(req.geojson, req.kml, None if o is None else (o.lat, o.lon, o.alt), req.name)
        except MissionError as exc:
            raise unprocessable(exc.field, exc.reason) from exc
    mission = validated_mission(body)
    return mission.to_dict()


@router.post("", status_code=status.HTTP_201_CREATED, dependencies=[Auth])
def create(req: MissionCreate, store: StoreDep) -> MissionPublic:
    body = _body(req)
    return MissionPublic(**store.create_mission(body["name"], body))


@router.get("")
def list_(store: StoreDep) -> list[MissionSummary]:
    return [MissionSummary(**m) for m in store.list_missions()]


@router.get("/{mission_id}")
def get(mission_id: str, store: StoreDep) -> MissionPublic:
    m = store.get_mission(mission_id)
    if m is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no mission {mission_id!r}")
    return MissionPublic(**m)


@router.put("/{mission_id}", dependencies=[Auth])
def replace(mission_id: str, req: MissionCreate, store: StoreDep) -> MissionPublic:
    body = _body(req)
    m = store.update_mission(mission_id, body["name"], body)
    if m is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no mission {mission_id!r}")
    return MissionPublic(**m)


@router.delete("/{mission_id}", status_code=status.HTTP_204_NO_CONTENT, dependencies=[Auth])
def delete(mission_id: str, store: StoreDep) -> None:
    if not store.delete_mission(mission_id):
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no mission {mission_id!r}")


@router.post("/import", status_code=status.HTTP_201_CREATED, dependencies=[Auth])
async def import_file(store: StoreDep, file: Annotated[UploadFile, File()],
                      origin_lat: float | None = Query(None, ge=-90, le=90),
                      origin_lon: float | None = Query(None, ge=-180, le=180),
                      origin_alt: float = Query(0.0)) -> MissionPublic:
    """A mission file (.json), a GeoJSON (.geojson) or a KML (.kml) polygon; geographic ones
    need ``origin_lat`` and ``origin_lon``."""
    raw = await file.read()
    if len(raw) > 5_000_000:
        raise unprocessable("file", "larger than 5 MB")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise unprocessable("file", "not UTF-8 text") from exc
    name = (file.filename or "").lower()
    origin = None if origin_lat is None or origin_lon is None else {"lat": origin_lat, "lon": origin_lon,
                                                                      "alt": origin_alt}
    if name.endswith(".kml"):
        req = MissionCreate(kml=text, origin=origin)  # type: ignore[arg-type]
    else:
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise unprocessable("file", f"not valid JSON: {exc.msg} at line {exc.lineno}") from exc
        if not isinstance(data, dict):
            raise unprocessable("file", "expected a JSON object")
        if data.get("type") in ("Feature", "FeatureCollection", "Polygon"):
            req = MissionCreate(geojson=data, origin=origin)  # type: ignore[arg-type]
        else:
            req = MissionCreate(mission=data)
    return create(req, store)

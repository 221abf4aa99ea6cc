"""Missions: create, list, read, replace, delete, import a file.

One mission document: ``POST /api/missions`` and ``PUT /api/missions/{id}`` take the mission
file as it is (what ``auslun plan`` and ``POST /api/plan`` take), with the command line's
rules: unknown top-level keys kept and ignored, the same validation and the same errors
(:meth:`auslun_core.mission.Mission.from_dict`, 422 naming the field).  A geographic polygon
comes by its content type instead, ``application/geo+json`` or
``application/vnd.google-earth.kml+xml``, with the geodetic origin of the local frame as the
query parameters ``origin_lat``, ``origin_lon`` (and ``origin_alt``); or as a file through
``POST /api/missions/import``.

Decisions:

* The mission's name is the ``name`` query parameter when given, else the document's ``name``
  (else ``mission``; a geographic polygon's own name, else ``imported polygon``).
* The envelope of earlier releases, ``{"mission": {...}, "name": ...}``, is still read for one
  release (deprecated): a JSON object whose keys are ``mission`` (an object) and optionally
  ``name``, and no ``polygon``, is that envelope.  The console sends the bare document.
* ``curl -d @file`` sends ``application/x-www-form-urlencoded``; such a body, and one without a
  content type, is read as JSON (a mission is never form-encoded).  Other content types are
  refused with 415.  JSON's non-standard ``NaN`` and ``Infinity`` are refused (422): they could
  not be sent back.
* What is stored is the validated document in file form (defaults filled in, degrees chosen to
  convert back to the same radians): ``GET`` returns a document that reads back as the same
  mission.
"""

from __future__ import annotations

import json
from typing import Annotated, Any

from fastapi import APIRouter, HTTPException, Query, Request, status
from starlette.datastructures import UploadFile

from auslun_core.mission import NAME_MAX_CHARS, NAME_PATTERN, MissionError
from gcs_server.api.deps import Auth, StoreDep, unprocessable, validated_mission
from gcs_server.api.errors import errors
from gcs_server.geo import mission_from_geo
from gcs_server.schemas import MissionPublic, MissionSummary

router = APIRouter(prefix="/api/missions", tags=["missions"])

#: the largest body or file taken
MAX_BODY_BYTES = 5_000_000
JSON_TYPES = frozenset({"application/json", "application/x-www-form-urlencoded", ""})
GEOJSON_TYPE = "application/geo+json"
KML_TYPE = "application/vnd.google-earth.kml+xml"
GEO_KEYS = frozenset({"geojson", "kml", "origin"})

MISSION_REF = "#/components/schemas/MissionDocument"
ENVELOPE_REF = "#/components/schemas/MissionEnvelope"
GEOJSON_REF = "#/components/schemas/GeoJsonPolygon"

#: the request body of POST and PUT, by content type (the OpenAPI document's)
MISSION_BODY: dict[str, Any] = {
    "requestBody": {
        "required": True,
        "description": "The mission file as it is (application/json; `curl -d @file` is read as JSON too), or a "
                       "geographic polygon by its content type with the origin as query parameters. The envelope "
                       "{\"mission\": {...}, \"name\": ...} of earlier releases is still read (deprecated).",
        "content": {
            "application/json": {"schema": {"anyOf": [{"$ref": MISSION_REF}, {"$ref": ENVELOPE_REF}]}},
            GEOJSON_TYPE: {"schema": {"$ref": GEOJSON_REF}},
            KML_TYPE: {"schema": {"type": "string", "format": "binary",
                                  "description": "a KML document (the raw file): its first <coordinates> "
                                                 "(lon,lat[,alt]) and <name>"}},
        },
    },
}

#: the multipart body of /import (a file part typed by its content)
IMPORT_BODY: dict[str, Any] = {
    "requestBody": {
        "required": True,
        "content": {
            "multipart/form-data": {
                "schema": {
                    "type": "object", "required": ["file"],
                    "properties": {"file": {
                        "description": "the file: a mission file (.json), a GeoJSON (.geojson) or a KML (.kml, not "
                                       "in this schema: XML); the part's content type says which, else the file "
                                       "name's extension, else its content (XML is KML; JSON holding GeoJSON, "
                                       "without a 'polygon', is GeoJSON)",
                        "anyOf": [{"$ref": MISSION_REF}, {"$ref": ENVELOPE_REF}, {"$ref": GEOJSON_REF}]}},
                },
                # the part's type as the document states it; a client may also send a .geojson part as
                # application/geo+json and a .kml part (KML) as application/vnd.google-earth.kml+xml
                "encoding": {"file": {"contentType": "application/json"}},
            },
        },
    },
}

NameQuery = Annotated[str | None, Query(min_length=1, max_length=NAME_MAX_CHARS, pattern=NAME_PATTERN,
                                        description="the mission's name (else the document's)")]
LatQuery = Annotated[float | None, Query(ge=-90, le=90, description="geographic bodies: the origin's latitude, "
                                                                    "deg (required with them)")]
LonQuery = Annotated[float | None, Query(ge=-180, le=180, description="geographic bodies: the origin's longitude, "
                                                                      "deg (required with them)")]
AltQuery = Annotated[float, Query(ge=-1000, le=10_000, description="geographic bodies: the origin's altitude "
                                                                   "(the water's), m")]


def media_type(header: str | None) -> str:
    """The media type of a Content-Type header, lower case, without its parameters."""
    return (header or "").split(";", 1)[0].strip().lower()


def parse_json(raw: bytes, field: str) -> Any:
    """Strict JSON (UTF-8, no NaN or Infinity) or a 422 naming ``field``."""
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise unprocessable(field, "not UTF-8 text") from exc

    def refuse(const: str) -> Any:
        raise ValueError(f"{const} is not a JSON number")

    try:
        return json.loads(text, parse_constant=refuse)
    except json.JSONDecodeError as exc:
        raise unprocessable(field, f"not valid JSON: {exc.msg} at line {exc.lineno} column {exc.colno}") from exc
    except ValueError as exc:
        raise unprocessable(field, f"not valid JSON: {exc}") from exc


def unwrap(data: Any) -> dict[str, Any]:
    """The mission document of a JSON body: the body itself, or the deprecated envelope's
    ``mission`` (with the envelope's ``name``)."""
    if not isinstance(data, dict):
        raise unprocessable("mission", "expected a JSON object (the mission file)")
    if "polygon" not in data and isinstance(data.get("mission"), dict) and set(data) <= {"mission", "name"}:
        body = dict(data["mission"])
        name = data.get("name")
        if name is not None:
            body["name"] = name
        return body
    if "polygon" not in data and set(data) & GEO_KEYS:
        raise unprocessable("polygon", f"missing: send a GeoJSON polygon as {GEOJSON_TYPE} and a KML one as "
                                       f"{KML_TYPE}, with the origin_lat and origin_lon query parameters")
    return data


def is_geojson(data: Any) -> bool:
    """A JSON object that is GeoJSON rather than a mission file (no ``polygon``)."""
    return isinstance(data, dict) and "polygon" not in data and \
        data.get("type") in ("Feature", "FeatureCollection", "Polygon")


def mission_document(raw: bytes, ctype: str, name: str | None, origin: tuple[float, float, float] | None,
                     where: str = "body") -> dict[str, Any]:
    """The validated mission document (file form) of a body of content type ``ctype``; 422
    naming the field, 415 for a content type that is none of the mission's."""
    if len(raw) > MAX_BODY_BYTES:
        raise unprocessable(where, f"larger than {MAX_BODY_BYTES // 1_000_000} MB")
    try:
        if ctype == KML_TYPE:
            try:
                text = raw.decode("utf-8")
            except UnicodeDecodeError as exc:
                raise unprocessable(where, "not UTF-8 text") from exc
            body = mission_from_geo(None, text, origin, name)
        elif ctype == GEOJSON_TYPE:
            body = mission_from_geo(parse_json(raw, where), None, origin, name)
        elif ctype in JSON_TYPES or ctype.endswith("+json"):
            data = parse_json(raw, where)
            if where == "file" and is_geojson(data):
                body = mission_from_geo(data, None, origin, name)
            else:
                body = unwrap(data)
                if name is not None:
                    body = {**body, "name": name}
        else:
            raise HTTPException(status.HTTP_415_UNSUPPORTED_MEDIA_TYPE,
                                f"content type {ctype!r}: send application/json (the mission file), {GEOJSON_TYPE} "
                                f"or {KML_TYPE}")
    except MissionError as exc:
        raise unprocessable(exc.field, exc.reason) from exc
    return validated_mission(body).to_dict()


def _origin(lat: float | None, lon: float | None, alt: float) -> tuple[float, float, float] | None:
    return None if lat is None or lon is None else (lat, lon, alt)


async def read_body(request: Request, limit: int = MAX_BODY_BYTES) -> bytes:
    """The request's body, read up to ``limit`` + 1 bytes (the caller refuses more)."""
    chunks: list[bytes] = []
    size = 0
    async for chunk in request.stream():
        chunks.append(chunk)
        size += len(chunk)
        if size > limit:
            break
    return b"".join(chunks)


async def _request_document(request: Request, name: str | None, origin: tuple[float, float, float] | None
                            ) -> dict[str, Any]:
    raw = await read_body(request)
    return mission_document(raw, media_type(request.headers.get("content-type")), name, origin)


@router.post("", status_code=status.HTTP_201_CREATED, dependencies=[Auth], openapi_extra=MISSION_BODY,
             responses=errors(415, 422))
async def create(request: Request, store: StoreDep, name: NameQuery = None, origin_lat: LatQuery = None,
                 origin_lon: LonQuery = None, origin_alt: AltQuery = 0.0) -> MissionPublic:
    """Store a mission: the mission file as it is, or a GeoJSON / KML polygon by content type."""
    body = await _request_document(request, name, _origin(origin_lat, origin_lon, origin_alt))
    return MissionPublic(**store.create_mission(body["name"], body))


@router.get("")
def list_(store: StoreDep) -> list[MissionSummary]:
    return [MissionSummary(**m) for m in store.list_missions()]


@router.get("/{mission_id}", responses=errors(404))
def get(mission_id: str, store: StoreDep) -> MissionPublic:
    """The stored mission; ``mission`` is its document in file form (defaults filled in)."""
    m = store.get_mission(mission_id)
    if m is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no mission {mission_id!r}")
    return MissionPublic(**m)


@router.put("/{mission_id}", dependencies=[Auth], openapi_extra=MISSION_BODY, responses=errors(404, 415, 422))
async def replace(mission_id: str, request: Request, store: StoreDep, name: NameQuery = None,
                  origin_lat: LatQuery = None, origin_lon: LonQuery = None,
                  origin_alt: AltQuery = 0.0) -> MissionPublic:
    """Replace a mission's document (the same bodies as POST)."""
    if store.get_mission(mission_id) is None:  # a missing mission is 404 whatever the body
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no mission {mission_id!r}")
    body = await _request_document(request, name, _origin(origin_lat, origin_lon, origin_alt))
    m = store.update_mission(mission_id, body["name"], body)
    if m is None:  # deleted in between
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no mission {mission_id!r}")
    return MissionPublic(**m)


@router.delete("/{mission_id}", status_code=status.HTTP_204_NO_CONTENT, dependencies=[Auth],
               responses=errors(404))
def delete(mission_id: str, store: StoreDep) -> None:
    if not store.delete_mission(mission_id):
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no mission {mission_id!r}")


@router.post("/import", status_code=status.HTTP_201_CREATED, dependencies=[Auth], openapi_extra=IMPORT_BODY,
             responses=errors(415, 422))
async def import_file(request: Request, store: StoreDep, name: NameQuery = None, origin_lat: LatQuery = None,
                      origin_lon: LonQuery = None, origin_alt: AltQuery = 0.0) -> MissionPublic:
    """A mission file, a GeoJSON or a KML polygon as a file (multipart part ``file``): the part's
    content type says which, else the file name's extension (``.json``, ``.geojson``, ``.kml``),
    else its content (XML is KML; JSON with a GeoJSON ``type`` and no ``polygon`` is GeoJSON);
    geographic ones need ``origin_lat`` and ``origin_lon``."""
    ctype = media_type(request.headers.get("content-type"))
    if ctype != "multipart/form-data":
        raise HTTPException(status.HTTP_415_UNSUPPORTED_MEDIA_TYPE,
                            f"content type {ctype!r}: send multipart/form-data with the file in the part 'file'")
    # other parts are ignored (up to 100); a malformed body is a 422 (gcs_server.app)
    async with request.form(max_files=100, max_fields=100) as form:
        part = form.get("file")
        if isinstance(part, UploadFile):
            raw = await part.read(MAX_BODY_BYTES + 1)
            fname, ptype = (part.filename or "").lower(), media_type(part.content_type)
        elif isinstance(part, str):  # a part without a file name
            raw, fname, ptype = part.encode("utf-8"), "", ""
        else:
            raise unprocessable("file", "missing: the multipart part 'file' holding the file")
    if ptype == KML_TYPE or (ptype not in (GEOJSON_TYPE, "application/json") and fname.endswith(".kml")):
        kind = KML_TYPE
    elif ptype == GEOJSON_TYPE or (ptype != "application/json" and fname.endswith(".geojson")):
        kind = GEOJSON_TYPE
    elif not ptype and not fname and raw.lstrip()[:1] == b"<":
        kind = KML_TYPE  # neither type nor name: XML is KML
    else:
        kind = "application/json"  # a .json file, or a part of any other type: read as JSON
    body = mission_document(raw, kind, name, _origin(origin_lat, origin_lon, origin_alt), where="file")
    return MissionPublic(**store.create_mission(body["name"], body))

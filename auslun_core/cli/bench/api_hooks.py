"""Schemathesis hooks for the GCS API: the rules its bodies have beyond what a JSON Schema
states (:mod:`auslun_core.cli.bench.api_contract`), taught to the generator.

Importing this module registers them with schemathesis (globally): ``schemathesis.toml`` at the
repository's root names it, so ``st run http://127.0.0.1:8000/openapi.json --checks all`` run
from there loads it; ``auslun bench api`` and the CI test pass it through
``SCHEMATHESIS_HOOKS``.

* ``map_case`` mends the *positive* cases only (schema-valid requests, which the server must
  accept): a mission document's cross-field rules, a geographic body's origin and polygon, a
  KML document, a scenario's drift range.  Negative cases are left as generated: the server
  must refuse them, and does.  A template upload's bytes become an image in every mode (its
  schema says only "binary": a negative case breaks it otherwise).
* ``filter_failure`` drops one kind of report: a "schema-valid request rejected" on
  ``POST /api/plan`` whose 422 is the planner's (``planning_error``: a valid mission the
  planner cannot plan, e.g. a polygon outside the admissible sector, which no schema can tell).
  Every other failure stands.
"""

from __future__ import annotations

from typing import Any

import schemathesis
from schemathesis import GenerationMode
from schemathesis.openapi.checks import RejectedPositiveData
from schemathesis.transport.serialization import Binary

from auslun_core.cli.bench.api_contract import (
    geojson_near,
    kml_near,
    repair_mission,
    repair_scenario,
    safe_origin,
    template_png,
)

GEOJSON_TYPE = "application/geo+json"
KML_TYPE = "application/vnd.google-earth.kml+xml"
MISSION_BODY_PATHS = {("POST", "/api/missions"), ("PUT", "/api/missions/{mission_id}"), ("POST", "/api/plan")}
TEMPLATE_PUT = ("PUT", "/api/missions/{mission_id}/templates/{identity}")



def _with_origin(query: dict[str, Any] | None) -> tuple[dict[str, Any], float, float]:
    """``query`` with a usable origin, each value of the type it was generated as (the coverage
    phase sends query values as strings)."""
    q = dict(query or {})
    safe = safe_origin({k: None if q.get(k) is None else float(q[k]) for k in ("origin_lat", "origin_lon")})
    for k in ("origin_lat", "origin_lon"):
        q[k] = str(safe[k]) if isinstance(q.get(k), str) else safe[k]
    return q, safe["origin_lat"], safe["origin_lon"]


def _is_envelope(body: Any) -> bool:
    return isinstance(body, dict) and "polygon" not in body and isinstance(body.get("mission"), dict)


def _is_geojson(body: Any) -> bool:
    return isinstance(body, dict) and "polygon" not in body and body.get("type") in (
        "Polygon", "Feature", "FeatureCollection")


def _mission_json(body: Any) -> Any:
    if _is_envelope(body):
        return {**body, "mission": repair_mission(body["mission"])}
    if isinstance(body, dict) and "polygon" in body:
        return repair_mission(body)
    return body


def mend(method: str, path: str, media_type: str | None, body: Any, query: dict[str, Any] | None
         ) -> tuple[Any, dict[str, Any] | None]:
    """(body, query) of a positive case, meeting the rules the schema cannot state."""
    key = (method.upper(), path)
    if key in MISSION_BODY_PATHS:
        if media_type == GEOJSON_TYPE and isinstance(body, dict):
            q, lat, lon = _with_origin(query)
            return geojson_near(body, lat, lon), q
        if media_type == KML_TYPE:  # the raw document (its schema: a binary string): a str goes out as is
            q, lat, lon = _with_origin(query)
            return kml_near(lat, lon, repr(body)), q
        return _mission_json(body), query
    if key == ("POST", "/api/missions/import") and isinstance(body, dict) and "file" in body:
        part = body["file"]
        if _is_geojson(part):
            q, lat, lon = _with_origin(query)
            return {**body, "file": geojson_near(part, lat, lon)}, q
        return {**body, "file": _mission_json(part)}, query
    if key == ("POST", "/api/runs") and isinstance(body, dict) and isinstance(body.get("scenario"), dict):
        return {**body, "scenario": repair_scenario(body["scenario"])}, query
    return body, query


#: the operations ``map_case`` mends (a map hook on an operation makes schemathesis filter its
#: cases: applied elsewhere, it fails the health check of operations with few distinct inputs)
MENDED = (r"^/api/(missions|missions/\{mission_id\}|missions/import|missions/\{mission_id\}/templates/\{identity\}"
          r"|plan|runs)$")


@schemathesis.hook.apply_to(method=["POST", "PUT"], path_regex=MENDED)  # type: ignore[attr-defined]
def map_case(context: Any, case: Any) -> Any:
    meta = case.meta
    if meta is None or meta.generation.mode != GenerationMode.POSITIVE:
        return case
    if (case.method.upper(), case.operation.path) == TEMPLATE_PUT and isinstance(case.body, dict) \
            and isinstance(case.body.get("file"), Binary):
        # the generated file (any bytes) becomes an image the server takes.  In place: a binary
        # body set anew reads as a schema violation to schemathesis's revalidation of the case.
        case.body["file"].data = template_png(case.body["file"].data)
        return case
    body, query = mend(case.method, case.operation.path, case.media_type, case.body, case.query)
    # only what changed is set: schemathesis revalidates a container that is set
    if body is not case.body:
        case.body = body
    if query is not case.query and query is not None:
        case.query = query
    return case


@schemathesis.hook
def filter_failure(context: Any, failure: Any, case: Any, response: Any) -> bool:
    """False (drop it) only for the planner's refusal of a valid mission on POST /api/plan."""
    if not isinstance(failure, RejectedPositiveData) or case.operation.path != "/api/plan":
        return True
    try:
        detail = response.json().get("detail")
    except Exception:  # not JSON: a real failure
        return True
    return not (isinstance(detail, list) and detail and all(d.get("type") == "planning_error" for d in detail))


__all__ = ["filter_failure", "map_case", "mend"]

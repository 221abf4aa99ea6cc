"""The OpenAPI document of the server (``/openapi.json``), made exact: what a client generated
from it may send is what the server takes, and every answer it can get is in it.

On top of what FastAPI derives from the routes:

* the mission document's JSON Schema (``MissionDocument``, with ``LensRecord``), the deprecated
  envelope (``MissionEnvelope``), the GeoJSON the server reads (``GeoJsonPolygon``) and a run's
  simulated world (``ScenarioWorld``), built from the validation's own constants
  (:mod:`auslun_core.mission_schema`, :mod:`gcs_server.geo`, :mod:`auslun_core.sim.scenario_schema`);
* every 422 carries the server's error shape (``ValidationErrors``: field and reason), not
  FastAPI's default one;
* every operation that declares the bearer scheme documents its 401.  (A new way to refuse a
  caller, e.g. 403 for a role, belongs here too.)

Undeclared methods answer 405 with ``Allow`` (:func:`allowed_methods`, used where no route
matched: the console's mount in :mod:`gcs_server.app`).
"""

from __future__ import annotations

from typing import Any

from fastapi import FastAPI
from fastapi.openapi.utils import get_openapi

from auslun_core.mission import NAME_MAX_CHARS, NAME_PATTERN
from auslun_core.mission_schema import LENS_SCHEMA_NAME, MISSION_SCHEMA_NAME, lens_record_schema, mission_json_schema
from auslun_core.sim.scenario_schema import SCENARIO_SCHEMA_NAME, scenario_json_schema
from gcs_server.api.errors import MEANING, ErrorMessage, ValidationErrors
from gcs_server.geo import GEOJSON_SCHEMA

REF = "#/components/schemas/{model}"


def _ref(name: str) -> dict[str, str]:
    return {"$ref": REF.format(model=name)}


def envelope_schema() -> dict[str, Any]:
    """The envelope of earlier releases, still read for one release."""
    return {
        "type": "object", "deprecated": True,
        "description": "Deprecated (read for one release): {\"mission\": <the mission file>, \"name\": ...}; send "
                       "the mission file itself.",
        "required": ["mission"], "additionalProperties": False,
        "properties": {
            "mission": _ref(MISSION_SCHEMA_NAME),
            "name": {"anyOf": [{"type": "string", "minLength": 1, "maxLength": NAME_MAX_CHARS,
                                "pattern": NAME_PATTERN}, {"type": "null"}],
                     "description": "replaces the document's name"},
        },
    }


def _models(*models: type[Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for m in models:
        schema = m.model_json_schema(ref_template=REF)
        out.update(schema.pop("$defs", {}))
        out[m.__name__] = schema
    return out


def _replace_refs(node: Any, old: str, new: str) -> None:
    if isinstance(node, dict):
        if node.get("$ref") == old:
            node["$ref"] = new
        for v in node.values():
            _replace_refs(v, old, new)
    elif isinstance(node, list):
        for v in node:
            _replace_refs(v, old, new)


def build_openapi(app: FastAPI) -> dict[str, Any]:
    """The document of ``app`` (cached on it, as FastAPI does)."""
    if app.openapi_schema:
        return app.openapi_schema
    doc = get_openapi(title=app.title, version=app.version, description=app.description, routes=app.routes)
    schemas: dict[str, Any] = doc.setdefault("components", {}).setdefault("schemas", {})
    schemas[MISSION_SCHEMA_NAME] = mission_json_schema(lens_ref=REF.format(model=LENS_SCHEMA_NAME))
    schemas[LENS_SCHEMA_NAME] = lens_record_schema()
    schemas["MissionEnvelope"] = envelope_schema()
    schemas["GeoJsonPolygon"] = GEOJSON_SCHEMA
    schemas[SCENARIO_SCHEMA_NAME] = scenario_json_schema()
    schemas.update(_models(ErrorMessage, ValidationErrors))
    _replace_refs(doc["paths"], REF.format(model="HTTPValidationError"), REF.format(model="ValidationErrors"))
    for name in ("HTTPValidationError", "ValidationError"):
        schemas.pop(name, None)
    _add_links(doc)
    for item in doc["paths"].values():
        for op in item.values():
            if isinstance(op, dict) and op.get("security"):
                op.setdefault("responses", {}).setdefault("401", {
                    "description": MEANING[401],
                    "content": {"application/json": {"schema": _ref("ErrorMessage")}}})
    app.openapi_schema = doc
    return doc


#: the OpenAPI links: what a created resource's id opens (a client, or schemathesis's stateful
#: tests, follows them): (method, path of the creation, its status) -> (method, path, parameter)
_MISSION_TARGETS = [("get", "/api/missions/{mission_id}"), ("put", "/api/missions/{mission_id}"),
                    ("delete", "/api/missions/{mission_id}"), ("get", "/api/missions/{mission_id}/templates"),
                    ("put", "/api/missions/{mission_id}/templates/{identity}"),
                    ("get", "/api/missions/{mission_id}/templates/{identity}"),
                    ("delete", "/api/missions/{mission_id}/templates/{identity}")]
_RUN_TARGETS = [("get", "/api/runs/{run_id}"), ("post", "/api/runs/{run_id}/abort"),
                ("post", "/api/runs/{run_id}/recovery-test"), ("get", "/api/runs/{run_id}/telemetry.csv"),
                ("get", "/api/runs/{run_id}/events.jsonl"), ("get", "/api/runs/{run_id}/record"),
                ("post", "/api/runs/{run_id}/designate"), ("post", "/api/runs/{run_id}/pod"),
                ("post", "/api/runs/{run_id}/resume")]
LINKS: dict[tuple[str, str, str], list[tuple[str, str, str]]] = {
    ("post", "/api/missions", "201"): [(m, p, "mission_id") for m, p in _MISSION_TARGETS]
    + [("post", "/api/runs", "body.mission_id")],
    ("post", "/api/missions/import", "201"): [(m, p, "mission_id") for m, p in _MISSION_TARGETS]
    + [("post", "/api/runs", "body.mission_id")],
    ("post", "/api/runs", "201"): [(m, p, "run_id") for m, p in _RUN_TARGETS],
}


def _add_links(doc: dict[str, Any]) -> None:
    paths = doc["paths"]
    for (method, path, status), targets in LINKS.items():
        response = paths.get(path, {}).get(method, {}).get("responses", {}).get(status)
        if response is None:
            continue
        links = response.setdefault("links", {})
        for t_method, t_path, param in targets:
            target = paths.get(t_path, {}).get(t_method)
            if target is None:
                continue
            op_id = target["operationId"]
            if param.startswith("body."):
                links[op_id] = {"operationId": op_id, "requestBody": {param[5:]: "$response.body#/id"}}
            else:
                links[op_id] = {"operationId": op_id, "parameters": {param: "$response.body#/id"}}


HTTP_METHODS = frozenset({"get", "put", "post", "delete", "options", "head", "patch", "trace"})


def allowed_methods(app: Any, scope: Any) -> set[str]:
    """The methods the OpenAPI document of ``app`` gives the path of the HTTP request ``scope``
    (empty when it has no such path).  As OpenAPI matches paths, a literal one wins over a
    templated one: ``/api/missions/import`` is not ``/api/missions/{mission_id}``."""
    openapi = getattr(app, "openapi", None)
    if openapi is None:
        return set()
    parts = scope["path"].rstrip("/").split("/") if scope["path"] != "/" else [""]
    best: tuple[int, set[str]] | None = None
    for template, item in openapi()["paths"].items():
        tparts = template.split("/")
        if len(tparts) != len(parts):
            continue
        params = 0
        for t, p in zip(tparts, parts, strict=True):
            if t.startswith("{") and t.endswith("}"):
                if not p:
                    break
                params += 1
            elif t != p:
                break
        else:
            methods = {m.upper() for m in item if m in HTTP_METHODS}
            if best is None or params < best[0]:
                best = (params, methods)
    return best[1] if best else set()


__all__ = ["allowed_methods", "build_openapi", "envelope_schema"]

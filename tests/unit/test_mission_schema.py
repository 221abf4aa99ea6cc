"""The mission file's JSON Schema (auslun_core/mission_schema.py, the OpenAPI document's
MissionDocument) says what Mission.from_dict enforces, in both directions:

* every shipped case validates against it;
* a document generated from the schema (schemathesis's positive generation) is accepted exactly
  when it breaks none of the cross-field rules the schema lists but cannot state
  (auslun_core/cli/bench/api_contract.cross_field_problems), and the mended one always is;
  what is stored (to_dict) validates again and reads back as the same mission;
* a document that violates the schema (schemathesis's negative generation, checked against
  the schema by jsonschema-rs) is refused with a MissionError naming a field.

The same for a run's scenario world (ScenarioWorld) and for the GeoJSON the server reads."""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

import jsonschema_rs
import numpy as np
import pytest
import schemathesis
from hypothesis import HealthCheck, assume, given, settings
from schemathesis import GenerationMode

from auslun_core.cli.bench.api_contract import cross_field_problems, geojson_near, repair_mission, repair_scenario
from auslun_core.mission import CROSS_FIELD_RULES, FIELD_LIMITS, Mission, MissionError, load_mission
from auslun_core.mission_schema import mission_json_schema
from auslun_core.sim.scenario import ScenarioError, scenario_from_dict
from auslun_core.sim.scenario_schema import scenario_json_schema
from gcs_server.geo import GEOJSON_SCHEMA, mission_from_geo

ROOT = Path(__file__).resolve().parents[2]
CASE_FILES = sorted((ROOT / "auslun_core" / "cases").glob("*.json")) + sorted(
    Path("/work/shared/cases").glob("*.json") if Path("/work/shared/cases").is_dir() else [])
SETTINGS = settings(max_examples=150, deadline=None, derandomize=True, database=None,
                    suppress_health_check=list(HealthCheck))


def _json(value: Any) -> bool:
    """A JSON value (negative generation also makes raw bytes: the HTTP layer's business)."""
    return not isinstance(value, bytes | bytearray) and type(value).__name__ != "Binary"


def _strategy(schema: dict[str, Any], mode: GenerationMode, media_type: str = "application/json") -> Any:
    doc = {"openapi": "3.1.0", "info": {"title": "t", "version": "1"},
           "paths": {"/b": {"post": {"requestBody": {"required": True, "content": {media_type: {"schema": schema}}},
                                     "responses": {"200": {"description": "ok"}}}}}}
    return schemathesis.openapi.from_dict(doc)["/b"]["POST"].as_strategy(generation_mode=mode)


MISSION = jsonschema_rs.Draft202012Validator(mission_json_schema())
SCENARIO = jsonschema_rs.Draft202012Validator(scenario_json_schema())
GEOJSON = jsonschema_rs.Draft202012Validator(GEOJSON_SCHEMA)


@pytest.mark.parametrize("path", CASE_FILES, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_every_shipped_case_validates_against_the_schema(path: Path) -> None:
    doc = json.loads(path.read_text())
    assert MISSION.is_valid(doc), list(MISSION.iter_errors(doc))[:3]
    assert cross_field_problems(doc) == []
    m = Mission.from_dict(doc)
    assert MISSION.is_valid(m.to_dict())
    assert Mission.from_dict(m.to_dict()) == m


def test_the_schema_states_every_interval_and_lists_the_rules_it_cannot() -> None:
    schema = mission_json_schema()
    text = json.dumps(schema)
    for name, lim in FIELD_LIMITS.items():
        key = "exclusiveMinimum" if lim.lo_open else "minimum"
        assert f'"{key}": {json.dumps(lim.lo)}' in text or f'"{key}": {json.dumps(int(lim.lo))}' in text, name
    assert schema["required"] == ["polygon"] and schema["properties"]["polygon"]["minItems"] == 3
    for rule in CROSS_FIELD_RULES:
        assert rule in schema["description"]


@SETTINGS
@given(case=_strategy(mission_json_schema(), GenerationMode.POSITIVE))
def test_a_schema_valid_document_is_accepted_unless_it_breaks_a_listed_rule(case: Any) -> None:
    doc = case.body
    assert MISSION.is_valid(doc)
    problems = cross_field_problems(doc)
    try:
        Mission.from_dict(doc)
        accepted = True
    except MissionError as exc:
        accepted = False
        refusal = f"{exc.field}: {exc.reason}"
    assert accepted == (not problems), (problems, None if accepted else refusal)
    mended = repair_mission(doc)
    assert MISSION.is_valid(mended) and cross_field_problems(mended) == []
    m = Mission.from_dict(mended)
    stored = m.to_dict()
    assert MISSION.is_valid(stored), list(MISSION.iter_errors(stored))[:3]
    assert Mission.from_dict(stored) == m


@SETTINGS
@given(case=_strategy(mission_json_schema(), GenerationMode.NEGATIVE))
def test_a_schema_violating_document_is_refused_naming_a_field(case: Any) -> None:
    doc = case.body
    assume(_json(doc) and not MISSION.is_valid(doc))
    with pytest.raises(MissionError) as info:
        Mission.from_dict(doc)
    assert info.value.field and info.value.reason


def _scenario(world: Any) -> Any:
    return scenario_from_dict({**world, "mission": load_mission("corridor").to_dict()}, np.random.default_rng(1))


@SETTINGS
@given(case=_strategy(scenario_json_schema(), GenerationMode.POSITIVE))
def test_a_schema_valid_scenario_world_is_accepted_once_its_drift_is_in_order(case: Any) -> None:
    world = case.body
    assert SCENARIO.is_valid(world)
    drift = (world.get("target") or {}).get("drift_m_s") if isinstance(world.get("target"), dict) else None
    if drift is not None and drift[0] > drift[1]:
        with pytest.raises(ScenarioError) as info:
            _scenario(world)
        assert info.value.field == "target.drift_m_s"
    assert _scenario(repair_scenario(world)).duration_s > 0


@SETTINGS
@given(case=_strategy(scenario_json_schema(), GenerationMode.NEGATIVE))
def test_a_schema_violating_scenario_world_is_refused(case: Any) -> None:
    world = case.body
    assume(_json(world) and isinstance(world, dict) and not SCENARIO.is_valid(world) and "mission" not in world)
    with pytest.raises(ScenarioError):
        _scenario(world)


@SETTINGS
@given(case=_strategy(GEOJSON_SCHEMA, GenerationMode.POSITIVE, "application/geo+json"))
def test_schema_valid_geojson_near_its_origin_makes_a_valid_mission(case: Any) -> None:
    gj = case.body
    assert GEOJSON.is_valid(gj)
    near = geojson_near(gj, 24.45, 54.6)
    assert GEOJSON.is_valid(near)
    body = mission_from_geo(copy.deepcopy(near), None, (24.45, 54.6, 0.0), None)
    assert Mission.from_dict(body).polygon.is_valid


@SETTINGS
@given(case=_strategy(GEOJSON_SCHEMA, GenerationMode.NEGATIVE, "application/geo+json"))
def test_schema_violating_geojson_is_refused_naming_a_field(case: Any) -> None:
    gj = case.body
    assume(_json(gj) and not GEOJSON.is_valid(gj))
    with pytest.raises(MissionError) as info:
        Mission.from_dict(mission_from_geo(gj, None, (24.45, 54.6, 0.0), None))
    assert info.value.field

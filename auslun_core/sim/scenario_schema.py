"""The JSON Schema (2020-12) of a scenario file's world (what ``POST /api/runs`` takes as its
``scenario``: everything but the mission), built from the constants
:func:`auslun_core.sim.scenario.scenario_from_dict` validates with (:data:`SCENARIO_LIMITS`).

What a JSON Schema cannot state: a drift range's ``lo <= hi``.  Metres, seconds, m/s, deg/s.
Pure: builds dictionaries.
"""

from __future__ import annotations

from typing import Any

from auslun_core.mission import NAME_MAX_CHARS, NAME_PATTERN
from auslun_core.mission_schema import number_schema
from auslun_core.sim.scenario import MAX_FAULTS, MAX_TRAFFIC, SCENARIO_LIMITS, FaultKind

SCENARIO_SCHEMA_NAME = "ScenarioWorld"


def _n(name: str, description: str, integer: bool = False) -> dict[str, Any]:
    return number_schema(SCENARIO_LIMITS[name], description, integer=integer)


def scenario_json_schema() -> dict[str, Any]:
    """The scenario without its ``mission`` (a run's mission is the stored one)."""
    target = {
        "type": "object", "additionalProperties": False,
        "description": "x, y at t = 0 (required, unless drift_m_s is given without either: then a random point of "
                       "the polygon); vx, vy or drift_m_s; turn_deg_s",
        "properties": {
            "x": _n("target.x", "m"), "y": _n("target.y", "m"),
            "vx": _n("target.vx", "m/s"), "vy": _n("target.vy", "m/s"),
            "drift_m_s": {"type": "array", "minItems": 2, "maxItems": 2,
                          "items": _n("target.drift_m_s[]", "m/s"),
                          "description": "[lo, hi] (lo <= hi): a drift at a speed uniform in it, random heading"},
            "turn_deg_s": _n("target.turn_deg_s", "deg/s, counter-clockwise positive"),
        },
        "allOf": [
            {"not": {"anyOf": [{"required": ["drift_m_s", "vx"]}, {"required": ["drift_m_s", "vy"]}]}},
            {"anyOf": [{"required": ["x", "y"]},
                       {"required": ["drift_m_s"], "not": {"anyOf": [{"required": ["x"]}, {"required": ["y"]}]}}]},
        ],
    }
    vessel = {
        "type": "object", "required": ["x", "y"], "additionalProperties": False,
        "properties": {"x": _n("traffic[].x", "m"), "y": _n("traffic[].y", "m"),
                       "vx": _n("traffic[].vx", "m/s"), "vy": _n("traffic[].vy", "m/s"),
                       "length_m": _n("traffic[].length_m", "m")},
    }
    fault = {
        "type": "object", "required": ["kind", "t_start_s", "duration_s"], "additionalProperties": False,
        "properties": {"kind": {"type": "string", "enum": [k.value for k in FaultKind]},
                       "t_start_s": _n("faults[].t_start_s", "s of mission time"),
                       "duration_s": _n("faults[].duration_s", "s")},
    }
    return {
        "type": "object", "additionalProperties": False,
        "title": "Scenario world",
        "description": "The simulated world of a run (the scenario file without its mission): target, USV dock and "
                       "speed, traffic, faults, duration. Validation also enforces drift_m_s lo <= hi.",
        "properties": {
            "name": {"type": "string", "minLength": 1, "maxLength": NAME_MAX_CHARS, "pattern": NAME_PATTERN},
            "note": {"description": "free text, ignored"},
            "target": {"anyOf": [{"const": "random"}, target], "default": "random"},
            "usv": {
                "type": "object", "additionalProperties": False,
                "properties": {
                    "dock": {"type": "object", "required": ["x", "y"], "additionalProperties": False,
                             "properties": {"x": _n("usv.dock.x", "m"), "y": _n("usv.dock.y", "m"),
                                            "radius_m": _n("usv.dock.radius_m", "m")}},
                    "cruise_speed_m_s": _n("usv.cruise_speed_m_s", "m/s"),
                },
            },
            "traffic": {
                "anyOf": [
                    {"type": "object", "required": ["count"], "additionalProperties": False,
                     "properties": {"count": _n("traffic.count", "vessels drawn in the polygon", integer=True)}},
                    {"type": "array", "maxItems": MAX_TRAFFIC, "items": vessel},
                ],
            },
            "faults": {"type": "array", "maxItems": MAX_FAULTS, "items": fault},
            "duration_s": _n("duration_s", "mission time at which the run stops, s"),
        },
    }


__all__ = ["SCENARIO_SCHEMA_NAME", "scenario_json_schema"]

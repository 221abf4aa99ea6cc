"""The JSON Schema (2020-12, as OpenAPI 3.1 takes it) of the mission file, built from the
constants :meth:`auslun_core.mission.Mission.from_dict` validates with.

What it states is what validation enforces, field by field: the required polygon and its vertex
count, every number's interval (:data:`~auslun_core.mission.FIELD_LIMITS`), the name and
aspect-ratio patterns, the shipped lens names, the lens record's keys, which keys may be null.
Unknown keys are allowed: at the top level they are kept and ignored, inside the sections
ignored.  What a JSON Schema cannot state (a simple polygon, one value bounded by another) is
listed in its ``description`` (:data:`~auslun_core.mission.CROSS_FIELD_RULES`); validation
refuses those with the field named as well.  ``tests/unit/test_mission_schema.py`` holds the
two to each other in both directions.

Degrees, metres and seconds, as in the file.  Pure: builds dictionaries.
"""

from __future__ import annotations

from typing import Any

from auslun_core import params
from auslun_core.lens import HFOV_MIN_DEG, MAX_TABLE_ROWS, NON_BLANK_PATTERN, ZOOM_MAX_LIMIT, load_lenses
from auslun_core.mission import (
    ASPECT_PATTERN,
    CROSS_FIELD_RULES,
    FIELD_LIMITS,
    MAX_POLYGON_VERTICES,
    MAX_ZOOM_STEPS,
    NAME_MAX_CHARS,
    NAME_PATTERN,
    Interval,
)

#: the schema's names (OpenAPI components)
MISSION_SCHEMA_NAME = "MissionDocument"
LENS_SCHEMA_NAME = "LensRecord"


def number_schema(lim: Interval, description: str, default: float | None = None,
                  integer: bool = False) -> dict[str, Any]:
    """A JSON number (or integer) within ``lim``."""
    out: dict[str, Any] = {"type": "integer" if integer else "number", "description": description}
    out["exclusiveMinimum" if lim.lo_open else "minimum"] = lim.lo
    out["exclusiveMaximum" if lim.hi_open else "maximum"] = lim.hi
    if default is not None:
        out["default"] = default
    return out


def _field(name: str, description: str, default: float | None = None) -> dict[str, Any]:
    return number_schema(FIELD_LIMITS[name], description, default)


def lens_record_schema() -> dict[str, Any]:
    """A lens record of its own (``pod.lens`` as an object; the keys of ``lenses.json``)."""
    hfov = {"type": "number", "minimum": HFOV_MIN_DEG, "exclusiveMaximum": 180.0}
    zoom = {"type": "number", "minimum": 1.0, "maximum": ZOOM_MAX_LIMIT}
    return {
        "type": "object",
        "description": "a zoom lens: HFOV at 1x and the multiplier MAVLink RANGE 100 % maps onto (degrees)",
        "required": ["name", "hfov_wide_deg", "zoom_max"],
        "additionalProperties": False,
        "properties": {
            "name": {"type": "string", "minLength": 1, "pattern": NON_BLANK_PATTERN},
            "hfov_wide_deg": {**hfov, "description": "HFOV at 1x, deg"},
            "zoom_max": {**zoom, "description": "the multiplier RANGE 100 % maps onto"},
            "zoom_step": {"type": "number", "minimum": 0.0, "exclusiveMaximum": ZOOM_MAX_LIMIT - 1.0,
                          "description": "multiplier resolution of the absolute zoom, 0 = continuous "
                                         "(else below zoom_max - 1)", "default": 0.0},
            "table": {
                "description": "measured [zoom, hfov_deg] pairs from zoom 1 (at hfov_wide_deg) to zoom_max, zoom "
                               "increasing and HFOV decreasing; replaces the pinhole model",
                "anyOf": [
                    {"type": "array", "minItems": 2, "maxItems": MAX_TABLE_ROWS,
                     "items": {"type": "array", "minItems": 2, "maxItems": 2,
                               "prefixItems": [zoom, hfov]}},
                    {"type": "null"},
                ],
            },
            "model": {"type": "string"},
            "source": {"anyOf": [{"type": "string"}, {"type": "object"}]},
            "notes": {"type": "string"},
        },
    }


def mission_json_schema(lens_ref: str | None = None) -> dict[str, Any]:
    """The mission file's schema.  ``lens_ref``: a ``$ref`` for the lens record (OpenAPI puts it
    among its components), else the record's schema inline."""
    coord = _field("polygon[][]", "m")
    lens_names = sorted(load_lenses())
    lens_record = {"$ref": lens_ref} if lens_ref else lens_record_schema()
    rules = "; ".join(CROSS_FIELD_RULES)
    return {
        "type": "object",
        "title": "Mission file",
        "description": "A mission, as `auslun plan` reads it (local ENU metres, degrees). Only `polygon` is "
                       "required; other keys are kept and ignored. Validation also enforces what this schema "
                       f"cannot state: {rules}.",
        "required": ["polygon"],
        "additionalProperties": True,
        "properties": {
            "name": {"type": "string", "minLength": 1, "maxLength": NAME_MAX_CHARS, "pattern": NAME_PATTERN,
                     "description": "label (not only white space)", "default": "mission"},
            "polygon": {
                "type": "array", "minItems": 3, "maxItems": MAX_POLYGON_VERTICES,
                "description": "search polygon vertices [x east, y north] in metres, local frame; simple, "
                               "non-zero area; a closed ring (first vertex repeated) is accepted",
                "items": {"type": "array", "minItems": 2, "maxItems": 2, "items": coord},
            },
            "uav": {
                "type": "object", "description": "fixed hover point (m); z is the altitude above the water",
                "properties": {
                    "x": _field("uav.x", "m, east", params.UAV_POSITION_M[0]),
                    "y": _field("uav.y", "m, north", params.UAV_POSITION_M[1]),
                    "z": _field("uav.z", "m, altitude above the water", params.UAV_POSITION_M[2]),
                },
            },
            "search": {
                "type": "object", "description": "search design (degrees, metres, seconds)",
                "properties": {
                    "yaw_center_deg": _field("search.yaw_center_deg", "centre of the admissible pod yaw sector, "
                                             "deg counter-clockwise from +x", 0.0),
                    "yaw_span_deg": _field("search.yaw_span_deg", "width of the sector, deg", params.YAW_SPAN_DEG),
                    "target_length_m": _field("search.target_length_m", "nominal target length L_tar, m",
                                              params.TARGET_LENGTH_M),
                    "min_width_fraction": _field("search.min_width_fraction", "gamma_w: least fraction of the "
                                                 "image width the target spans", params.MIN_WIDTH_FRACTION),
                    "ring_overlap": _field("search.ring_overlap", "eta: vertical overlap of adjacent rings",
                                           params.RING_OVERLAP),
                    "in_view_time_s": _field("search.in_view_time_s", "T_s: time a point stays in one HFOV "
                                             "during a sweep, s", params.IN_VIEW_TIME_S),
                    "pointing_margin_deg": _field("search.pointing_margin_deg", "pod pointing error allowed "
                                                  "for, deg", 0.25),
                    "pitch_max_deg": _field("search.pitch_max_deg", "steepest admissible pod pitch, deg down "
                                            "(90 = nadir)", 90.0),
                },
            },
            "pod": {
                "type": "object", "description": "pod limits (degrees, seconds)",
                "not": {"required": ["zoom_steps_deg", "zoom_step_count"]},
                "properties": {
                    "hfov_min_deg": _field("pod.hfov_min_deg", "narrowest HFOV, deg (default: the lens's, else "
                                           f"{params.HFOV_MIN_DEG})"),
                    "hfov_max_deg": _field("pod.hfov_max_deg", "widest HFOV, deg (default: the lens's, else "
                                           f"{params.HFOV_MAX_DEG})"),
                    "zoom_steps_deg": {
                        "description": "discrete zoom: the HFOVs, deg (not with zoom_step_count)",
                        "anyOf": [{"type": "array", "minItems": 1, "maxItems": MAX_ZOOM_STEPS,
                                   "items": _field("pod.zoom_steps_deg[]", "deg")},
                                  {"type": "null"}],
                    },
                    "zoom_step_count": {
                        "description": "discrete zoom: N steps spaced geometrically between the limits "
                                       "(not with zoom_steps_deg)",
                        "anyOf": [number_schema(FIELD_LIMITS["pod.zoom_step_count"], "steps", integer=True),
                                  {"type": "null"}],
                    },
                    "aspect_ratio": {
                        "description": "image width / height: a number, or a string 'W:H' or a decimal",
                        "default": params.ASPECT_RATIO,
                        "anyOf": [_field("pod.aspect_ratio", "width / height"),
                                  {"type": "string", "pattern": ASPECT_PATTERN}],
                    },
                    "max_rate_deg_s": _field("pod.max_rate_deg_s", "slew rate for repositioning, deg/s", 20.0),
                    "zoom_full_range_s": _field("pod.zoom_full_range_s", "time to zoom from the widest to the "
                                                "narrowest HFOV, s", 4.0),
                    "lens": {
                        "description": "the camera's zoom lens: a shipped record's name or a record of its own",
                        "anyOf": [{"type": "string", "enum": lens_names}, lens_record, {"type": "null"}],
                    },
                },
            },
            "vessels": {
                "type": "object", "description": "the vessels' speed bounds (m/s)",
                "properties": {
                    "usv_max_speed_m_s": _field("vessels.usv_max_speed_m_s", "the USV's top speed, m/s",
                                                params.USV_MAX_SPEED_M_S),
                    "target_max_speed_m_s": _field("vessels.target_max_speed_m_s", "the target's largest speed, "
                                                   "m/s", params.TARGET_MAX_SPEED_M_S),
                    "usv_cruise_speed_m_s": _field("vessels.usv_cruise_speed_m_s", "the USV's guided speed, m/s "
                                                   "(at most its top speed)", params.USV_CRUISE_SPEED_M_S),
                },
            },
        },
    }


__all__ = ["LENS_SCHEMA_NAME", "MISSION_SCHEMA_NAME", "lens_record_schema", "mission_json_schema", "number_schema"]

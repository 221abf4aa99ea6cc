"""Scenarios: named scenarios over the shipped missions, the JSON form, validation naming the
field, round trips."""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest
import shapely

from auslun_core.mission import CASE_NAMES, MissionError, load_mission
from auslun_core.sim.scenario import (
    DockRegion,
    FaultKind,
    FaultSpec,
    Scenario,
    ScenarioError,
    VesselSpec,
    load_scenario,
    scenario_from_dict,
)


def _explicit() -> dict:
    return {
        "name": "explicit",
        "mission": "yas",
        "target": {"x": 900.0, "y": -100.0, "vx": 0.3, "vy": 0.0},
        "usv": {"dock": {"x": 50.0, "y": -30.0, "radius_m": 10.0}, "cruise_speed_m_s": 2.5},
        "traffic": [{"x": 700.0, "y": 100.0, "vx": 0.5, "vy": 0.0, "length_m": 12.0},
                    {"x": 1200.0, "y": -500.0}],
        "faults": [{"kind": "visual_loss", "t_start_s": 400.0, "duration_s": 8.0},
                   {"kind": "datalink_gap", "t_start_s": 100.0, "duration_s": 3.0}],
        "duration_s": 900.0,
    }


def _field_of(data) -> str:
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(data)
    assert isinstance(info.value, MissionError) and info.value.reason
    return info.value.field


# --------------------------------------------------------------------------- named scenarios
@pytest.mark.parametrize("name", CASE_NAMES)
def test_named_scenario_is_deterministic_and_well_placed(name):
    a, b = load_scenario(name), load_scenario(name)
    assert a == b
    assert a.mission == load_mission(name) and a.mission_ref == name
    poly = a.mission.polygon
    assert shapely.contains_xy(poly, *a.target_xy_m)
    assert a.target_velocity_m_s == (0.0, 0.0)
    # dock: 60 m from the UAV along the sector centre rotated by -30 deg, radius 15 m, outside the polygon
    ux, uy = a.mission.uav_xy_m
    assert math.hypot(a.dock.x_m - ux, a.dock.y_m - uy) == pytest.approx(60.0)
    ang = math.atan2(a.dock.y_m - uy, a.dock.x_m - ux)
    assert ang == pytest.approx(a.mission.search.yaw_center_rad - math.radians(30.0))
    assert a.dock.radius_m == 15.0
    assert not shapely.intersects(poly, shapely.Point(a.dock.x_m, a.dock.y_m).buffer(a.dock.radius_m))
    assert len(a.traffic) == 3
    for v in a.traffic:
        assert shapely.contains_xy(poly, v.x_m, v.y_m)
        assert 8.0 <= v.length_m <= 20.0
        assert 0.0 < math.hypot(v.vx_m_s, v.vy_m_s) <= 1.0
    assert a.faults == () and a.duration_s == 1800.0 and a.usv_cruise_speed_m_s == 3.0


def test_named_scenario_uses_the_generator():
    a = load_scenario("yas", np.random.default_rng(1))
    b = load_scenario("yas", np.random.default_rng(1))
    c = load_scenario("yas", np.random.default_rng(2))
    assert a == b and a.target_xy_m != c.target_xy_m


def test_unknown_name_or_missing_file():
    with pytest.raises(ScenarioError) as info:
        load_scenario("atlantis")
    assert info.value.field == "file" and "yas" in info.value.reason


@pytest.mark.parametrize("name", CASE_NAMES)
def test_named_round_trip(name):
    s = load_scenario(name)
    assert scenario_from_dict(s.to_dict()) == s
    assert json.loads(json.dumps(s.to_dict())) == s.to_dict()


# --------------------------------------------------------------------------- JSON form
def test_explicit_file(tmp_path):
    path = tmp_path / "s.json"
    path.write_text(json.dumps(_explicit()))
    s = load_scenario(path)
    assert s.name == "explicit" and s.mission_ref == "yas"
    assert s.target_xy_m == (900.0, -100.0) and s.target_velocity_m_s == (0.3, 0.0)
    assert s.dock == DockRegion(50.0, -30.0, 10.0) and s.usv_cruise_speed_m_s == 2.5
    assert s.traffic == (VesselSpec(700.0, 100.0, 0.5, 0.0, 12.0), VesselSpec(1200.0, -500.0, 0.0, 0.0, 12.0))
    assert s.faults == (FaultSpec(FaultKind.VISUAL_LOSS, 400.0, 8.0), FaultSpec(FaultKind.DATALINK_GAP, 100.0, 3.0))
    assert s.duration_s == 900.0
    assert scenario_from_dict(s.to_dict()) == s
    assert load_scenario(str(path)) == s


def test_defaults_and_random_parts(tmp_path):
    s = scenario_from_dict({"mission": "corridor"}, np.random.default_rng(3))
    assert shapely.contains_xy(s.mission.polygon, *s.target_xy_m)
    assert s.traffic == () and s.faults == () and s.duration_s == 1800.0
    assert s.dock == load_scenario("corridor").dock
    t = scenario_from_dict({"mission": "corridor", "target": "random", "traffic": {"count": 5}},
                           np.random.default_rng(3))
    assert t.target_xy_m == s.target_xy_m and len(t.traffic) == 5
    assert scenario_from_dict({"mission": "corridor", "traffic": {"count": 5}}) == \
        scenario_from_dict({"mission": "corridor", "traffic": {"count": 5}})


def test_embedded_and_relative_mission(tmp_path):
    mission = load_mission("bay").to_dict()
    (tmp_path / "m.json").write_text(json.dumps(mission))
    data = _explicit()
    data["mission"] = "m.json"
    (tmp_path / "s.json").write_text(json.dumps(data))
    s = load_scenario(tmp_path / "s.json")
    assert s.mission.name == "Offshore bay" and s.mission_ref is None
    data["mission"] = mission
    e = scenario_from_dict(data)
    assert e.mission.polygon_xy_m == s.mission.polygon_xy_m
    again = scenario_from_dict(e.to_dict())
    assert again.mission.polygon_xy_m == e.mission.polygon_xy_m and again.traffic == e.traffic
    assert again.mission.search.yaw_span_rad == pytest.approx(e.mission.search.yaw_span_rad, rel=1e-15)


# --------------------------------------------------------------------------- validation
def _set(path: str, value):
    def mutate(d: dict) -> dict:
        keys = path.replace("[", ".").replace("]", "").split(".")
        node = d
        for k in keys[:-1]:
            node = node[int(k)] if k.isdigit() else node[k]
        last = keys[-1]
        if value is _DELETE:
            del node[last]
        elif last.isdigit():
            node[int(last)] = value
        else:
            node[last] = value
        return d
    return mutate


_DELETE = object()

BAD = [
    ("faults[0].kind", "meteor", "faults[0].kind"),
    ("faults[1].kind", _DELETE, "faults[1].kind"),
    ("faults[0].t_start_s", -1.0, "faults[0].t_start_s"),
    ("faults[0].duration_s", 0.0, "faults[0].duration_s"),
    ("faults[1].duration_s", "3", "faults[1].duration_s"),
    ("faults[0].extra", 1, "faults[0].extra"),
    ("faults", {"kind": "visual_loss"}, "faults"),
    ("faults[0]", 3, "faults[0]"),
    ("target.x", "east", "target.x"),
    ("target.y", _DELETE, "target.y"),
    ("target.vx", math.inf, "target.vx"),
    ("target", "bogus", "target"),
    ("target", [1, 2], "target"),
    ("usv.dock.radius_m", -1.0, "usv.dock.radius_m"),
    ("usv.dock.x", None, "usv.dock.x"),
    ("usv.dock", 5, "usv.dock"),
    ("usv.cruise_speed_m_s", 0.0, "usv.cruise_speed_m_s"),
    ("usv.speed", 1.0, "usv.speed"),
    ("traffic", "many", "traffic"),
    ("traffic", {"count": -1}, "traffic.count"),
    ("traffic", {"count": 1.5}, "traffic.count"),
    ("traffic[1].length_m", 0.0, "traffic[1].length_m"),
    ("traffic[0].x", True, "traffic[0].x"),
    ("duration_s", 0.0, "duration_s"),
    ("duration_s", "long", "duration_s"),
    ("mission", _DELETE, "mission"),
    ("mission", 7, "mission"),
    ("mission", "no-such-mission.json", "mission.file"),
    ("mission", {"polygon": [[0, 0], [1, 0]]}, "mission.polygon"),
    ("mission", {"polygon": [[0, 0], [100, 0], [0, 100]], "search": {"ring_overlap": 2}},
     "mission.search.ring_overlap"),
    ("fualts", [], "fualts"),
    ("name", "", "name"),
]


@pytest.mark.parametrize(("path", "value", "field"), BAD, ids=[b[0] + "=" + repr(b[1])[:12] for b in BAD])
def test_validation_names_the_field(path, value, field):
    data = _set(path, value)(copy.deepcopy(_explicit()))
    assert _field_of(data) == field


def test_file_errors(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ScenarioError) as info:
        load_scenario(bad)
    assert info.value.field == "file" and "line 1" in info.value.reason
    with pytest.raises(ScenarioError) as info:
        load_scenario(tmp_path / "missing.json")
    assert info.value.field == "file"
    assert _field_of([1, 2]) == "scenario"


def test_dataclass_validation_names_the_field():
    m = load_mission("yas")
    dock = DockRegion(50.0, -30.0)
    with pytest.raises(ScenarioError, match="duration_s"):
        Scenario(mission=m, target_xy_m=(1.0, 2.0), dock=dock, duration_s=0.0)
    with pytest.raises(ScenarioError, match="target_xy_m"):
        Scenario(mission=m, target_xy_m=(math.nan, 2.0), dock=dock)
    with pytest.raises(ScenarioError, match="usv_cruise_speed_m_s"):
        Scenario(mission=m, target_xy_m=(1.0, 2.0), dock=dock, usv_cruise_speed_m_s=-1.0)
    with pytest.raises(ScenarioError, match="mission_ref"):
        Scenario(mission=m, target_xy_m=(1.0, 2.0), dock=dock, mission_ref="atlantis")
    with pytest.raises(ScenarioError, match="radius_m"):
        DockRegion(0.0, 0.0, -1.0)
    with pytest.raises(ScenarioError, match="length_m"):
        VesselSpec(0.0, 0.0, length_m=0.0)
    with pytest.raises(ScenarioError, match="kind"):
        FaultSpec("meteor", 0.0, 1.0)
    with pytest.raises(ScenarioError, match="duration_s"):
        FaultSpec(FaultKind.VISUAL_LOSS, 0.0, 0.0)
    assert FaultSpec("visual_loss", 1.0, 2.0).kind is FaultKind.VISUAL_LOSS
    assert FaultSpec(FaultKind.VISUAL_LOSS, 1.0, 2.0).t_end_s == 3.0

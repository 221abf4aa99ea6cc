"""Drifting targets: the file's ``target.drift_m_s`` and ``target.turn_deg_s``, the
``target_drift_m_s`` override of :func:`load_scenario` on its own generator stream, and the
world's target following the drawn velocity and the arc of a turn."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from auslun_core.mission import CASE_NAMES, load_mission
from auslun_core.sim.scenario import (
    DockRegion,
    Scenario,
    ScenarioError,
    load_scenario,
    scenario_from_dict,
)
from auslun_core.sim.world import World, WorldParams

CLEAN = WorldParams(random_faults=())
SEEDS = range(120)


def _rng(seed: int) -> np.random.Generator:
    return np.random.default_rng([seed, 1])  # as the campaign and `auslun simulate` build it


def _file(target, traffic=None) -> dict:
    d = {"mission": "corridor", "target": target}
    if traffic is not None:
        d["traffic"] = traffic
    return d


def _speed(s: Scenario) -> float:
    return math.hypot(*s.target_velocity_m_s)


def _heading(s: Scenario) -> float:
    return math.atan2(s.target_velocity_m_s[1], s.target_velocity_m_s[0]) % (2 * math.pi)


def _field_of(data) -> tuple[str, str]:
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(data, np.random.default_rng(0))
    return info.value.field, info.value.reason


def _assert_spread(headings: list[float]) -> None:
    """Headings cover the circle: every quadrant holds a fair share, the mean vector is short."""
    n = len(headings)
    quadrants = np.bincount((np.asarray(headings) // (math.pi / 2)).astype(int), minlength=4)
    assert len(quadrants) == 4 and quadrants.min() >= n // 8, quadrants
    resultant = math.hypot(sum(math.cos(h) for h in headings), sum(math.sin(h) for h in headings)) / n
    assert resultant < 0.25


# --------------------------------------------------------------------------- the file form
def test_drift_range_with_position_and_turn_parses_and_round_trips():
    s = scenario_from_dict(_file({"x": 900.0, "y": -100.0, "drift_m_s": [0.2, 1.0], "turn_deg_s": 0.5}),
                           _rng(4))
    assert s.target_xy_m == (900.0, -100.0)
    assert 0.2 <= _speed(s) <= 1.0
    assert s.target_turn_rate_rad_s == math.radians(0.5)
    t = s.to_dict()["target"]
    assert set(t) == {"x", "y", "vx", "vy", "turn_deg_s"}
    assert (t["vx"], t["vy"]) == s.target_velocity_m_s and t["turn_deg_s"] == pytest.approx(0.5, rel=1e-15)
    assert scenario_from_dict(s.to_dict()) == s
    assert scenario_from_dict(json.loads(json.dumps(s.to_dict()))) == s


@pytest.mark.parametrize("turn_deg_s", [0.1, -0.37, 1.3, 2.9, -7.7, 9.99, 10.0])
def test_turn_round_trips_exactly_through_degrees(turn_deg_s):
    s = scenario_from_dict(_file({"x": 1.0, "y": 2.0, "vx": 0.5, "turn_deg_s": turn_deg_s}))
    assert s.target_turn_rate_rad_s == math.radians(turn_deg_s)
    assert scenario_from_dict(json.loads(json.dumps(s.to_dict()))) == s


def test_turn_with_an_explicit_velocity_and_the_default_turn():
    s = scenario_from_dict(_file({"x": 1.0, "y": 2.0, "vx": 0.5, "vy": -0.25, "turn_deg_s": -2.0}))
    assert s.target_velocity_m_s == (0.5, -0.25) and s.target_turn_rate_rad_s == math.radians(-2.0)
    still = scenario_from_dict(_file({"x": 1.0, "y": 2.0}))
    assert still.target_turn_rate_rad_s == 0.0 and still.to_dict()["target"]["turn_deg_s"] == 0.0


def test_drift_without_position_draws_it_as_random_and_keeps_the_traffic():
    for seed in range(5):
        drifting = scenario_from_dict(_file({"drift_m_s": [0.5, 0.5]}, {"count": 3}), _rng(seed))
        random = scenario_from_dict(_file("random", {"count": 3}), _rng(seed))
        assert drifting.target_xy_m == random.target_xy_m
        assert drifting.traffic == random.traffic and len(drifting.traffic) == 3
        assert _speed(drifting) == pytest.approx(0.5, abs=1e-12)
        assert random.target_velocity_m_s == (0.0, 0.0)


def test_file_drift_speed_within_the_range_heading_spread_over_seeds():
    drawn = [scenario_from_dict(_file({"x": 0.0, "y": 0.0, "drift_m_s": [0.3, 0.7]}), _rng(seed))
             for seed in SEEDS]
    speeds = [_speed(s) for s in drawn]
    assert all(0.3 <= v <= 0.7 for v in speeds)
    assert min(speeds) < 0.35 and max(speeds) > 0.65  # the whole range, not one value
    _assert_spread([_heading(s) for s in drawn])


def test_file_drift_is_deterministic_for_a_seed():
    data = _file({"drift_m_s": [0.1, 2.0], "turn_deg_s": 1.0}, {"count": 2})
    a, b = scenario_from_dict(data, _rng(7)), scenario_from_dict(data, _rng(7))
    c = scenario_from_dict(data, _rng(8))
    assert a == b
    assert a.target_velocity_m_s != c.target_velocity_m_s
    assert scenario_from_dict(data) == scenario_from_dict(data)  # no generator: the default seed


BAD = [
    ({"x": 0, "y": 0, "drift_m_s": [1.0, 0.5]}, "target.drift_m_s", "lo must be <= hi"),
    ({"x": 0, "y": 0, "drift_m_s": [-0.1, 0.5]}, "target.drift_m_s", ">= 0"),
    ({"x": 0, "y": 0, "drift_m_s": [0.1, math.inf]}, "target.drift_m_s", "finite"),
    ({"x": 0, "y": 0, "drift_m_s": [math.nan, 0.5]}, "target.drift_m_s", "finite"),
    ({"x": 0, "y": 0, "drift_m_s": [0.5]}, "target.drift_m_s", "[lo, hi]"),
    ({"x": 0, "y": 0, "drift_m_s": [0.1, 0.2, 0.3]}, "target.drift_m_s", "[lo, hi]"),
    ({"x": 0, "y": 0, "drift_m_s": 0.5}, "target.drift_m_s", "[lo, hi]"),
    ({"x": 0, "y": 0, "drift_m_s": {"lo": 0, "hi": 1}}, "target.drift_m_s", "[lo, hi]"),
    ({"x": 0, "y": 0, "drift_m_s": ["slow", 1.0]}, "target.drift_m_s", "number"),
    ({"x": 0, "y": 0, "drift_m_s": [True, 1.0]}, "target.drift_m_s", "number"),
    ({"x": 0, "y": 0, "drift_m_s": [0.5, 6.0]}, "target.drift_m_s", "at most 5 m/s"),
    ({"x": 0, "y": 0, "vx": 0.2, "drift_m_s": [0.1, 0.5]}, "target.drift_m_s", "not both"),
    ({"x": 0, "y": 0, "vy": 0.2, "drift_m_s": [0.1, 0.5]}, "target.drift_m_s", "not both"),
    ({"x": 0, "y": 0, "vx": 0.2, "turn_deg_s": "fast"}, "target.turn_deg_s", "number"),
    ({"x": 0, "y": 0, "vx": 0.2, "turn_deg_s": math.inf}, "target.turn_deg_s", "finite"),
    ({"x": 0, "y": 0, "vx": 0.2, "turn_deg_s": 45.0}, "target.turn_deg_s", "at most 10 deg/s"),
    ({"x": 0, "y": 0, "drift_m_s": [0.1, 0.5], "turn_deg_s": -10.5}, "target.turn_deg_s", "at most 10 deg/s"),
    ({"x": 0, "drift_m_s": [0.1, 0.5]}, "target.y", "missing"),
    ({"drift": [0.1, 0.5]}, "target.drift", "unknown key"),
    ({"vx": 0.1}, "target.x", "missing"),
]


@pytest.mark.parametrize(("target", "field", "reason"), BAD, ids=[f"{b[1]}-{i}" for i, b in enumerate(BAD)])
def test_validation_names_the_field(target, field, reason):
    got_field, got_reason = _field_of(_file(target))
    assert got_field == field
    assert reason in got_reason


def test_scenario_turn_rate_is_validated_in_radians():
    m = load_mission("yas")
    dock = DockRegion(50.0, -30.0)
    for bad in (math.nan, math.inf, math.radians(11.0), -math.radians(11.0)):
        with pytest.raises(ScenarioError) as info:
            Scenario(mission=m, target_xy_m=(1.0, 2.0), dock=dock, target_turn_rate_rad_s=bad)
        assert info.value.field == "target_turn_rate_rad_s"
    assert Scenario(mission=m, target_xy_m=(1.0, 2.0), dock=dock,
                    target_turn_rate_rad_s=math.radians(10.0)).target_turn_rate_rad_s == math.radians(10.0)


# --------------------------------------------------------------------------- the override
@pytest.mark.parametrize("bad", [-0.1, math.nan, math.inf, 5.5, "1"])
def test_override_validation_names_it(bad):
    with pytest.raises(ScenarioError) as info:
        load_scenario("corridor", _rng(1), target_drift_m_s=bad)
    assert info.value.field == "target_drift_m_s"


@pytest.mark.parametrize("name", CASE_NAMES)
def test_override_keeps_the_start_position_and_the_traffic(name):
    for seed in range(6):
        still = load_scenario(name, _rng(seed))
        drifting = load_scenario(name, _rng(seed), target_drift_m_s=1.5)
        assert still.target_velocity_m_s == (0.0, 0.0) and drifting.target_velocity_m_s != (0.0, 0.0)
        assert drifting.target_xy_m == still.target_xy_m
        assert drifting.traffic == still.traffic and len(still.traffic) == 3
        assert replace(drifting, target_velocity_m_s=(0.0, 0.0)) == still
        # the world's own draws (the USV's start in its dock region) do not depend on the drift
        w_still = World(still, CLEAN, np.random.default_rng(seed))
        w_drift = World(drifting, CLEAN, np.random.default_rng(seed))
        assert np.array_equal(w_still.usv_position_m, w_drift.usv_position_m)
        assert w_still.usv_heading_rad == w_drift.usv_heading_rad


def test_override_of_a_file_scenario_keeps_its_random_parts(tmp_path):
    path = tmp_path / "s.json"
    path.write_text(json.dumps({"mission": "bay", "target": "random", "traffic": {"count": 4}}))
    for seed in range(4):
        still = load_scenario(path, _rng(seed))
        drifting = load_scenario(path, _rng(seed), target_drift_m_s=0.6)
        assert drifting.target_xy_m == still.target_xy_m and drifting.traffic == still.traffic
        assert 0.0 < _speed(drifting) <= 0.6


def test_override_drift_comes_from_a_stream_of_its_own(tmp_path):
    """The override does not continue the scenario's stream: how many draws the scenario made
    (here, its traffic count) does not change the drift a seed gets."""
    velocities = []
    for count in (0, 1, 5):
        path = tmp_path / f"s{count}.json"
        path.write_text(json.dumps({"mission": "yas", "traffic": {"count": count}}))
        velocities.append(load_scenario(path, _rng(9), target_drift_m_s=1.0).target_velocity_m_s)
    assert velocities[0] == velocities[1] == velocities[2] != (0.0, 0.0)
    assert load_scenario("yas", _rng(9), target_drift_m_s=1.0).target_velocity_m_s == velocities[0]


def test_override_replaces_a_file_velocity_and_keeps_its_turn(tmp_path):
    data = _file({"x": 10.0, "y": 20.0, "vx": 3.0, "vy": 0.0, "turn_deg_s": 2.0})
    assert scenario_from_dict(data, _rng(2)).target_velocity_m_s == (3.0, 0.0)
    path = tmp_path / "s.json"
    path.write_text(json.dumps(data))
    o = load_scenario(path, _rng(2), target_drift_m_s=0.4)
    assert o.target_xy_m == (10.0, 20.0) and _speed(o) <= 0.4
    assert o.target_turn_rate_rad_s == math.radians(2.0)


def test_override_speed_within_the_range_heading_spread_over_seeds():
    drawn = [load_scenario("yas", _rng(seed), target_drift_m_s=0.8) for seed in SEEDS]
    speeds = [_speed(s) for s in drawn]
    assert all(0.0 <= v <= 0.8 for v in speeds)
    assert min(speeds) < 0.1 and max(speeds) > 0.7
    _assert_spread([_heading(s) for s in drawn])


def test_override_is_deterministic_for_a_seed_and_zero_is_stationary():
    a = load_scenario("bay", _rng(3), target_drift_m_s=2.0)
    b = load_scenario("bay", _rng(3), target_drift_m_s=2.0)
    c = load_scenario("bay", _rng(4), target_drift_m_s=2.0)
    assert a == b and a.target_velocity_m_s != c.target_velocity_m_s
    assert load_scenario("bay", target_drift_m_s=2.0) == load_scenario("bay", target_drift_m_s=2.0)
    assert load_scenario("bay", _rng(3), target_drift_m_s=0.0).target_velocity_m_s == (0.0, 0.0)
    assert scenario_from_dict(a.to_dict()) == a


# --------------------------------------------------------------------------- the world
def _advance(world: World, seconds: float, dt: float) -> None:
    for _ in range(round(seconds / dt)):
        world.advance(dt)


def test_world_target_moves_at_the_drawn_velocity():
    s = load_scenario("corridor", _rng(5), target_drift_m_s=2.0)
    assert _speed(s) > 0.1
    w = World(s, CLEAN, np.random.default_rng(5))
    start = np.array(s.target_xy_m)
    _advance(w, 30.0, 0.1)
    expected = start + 30.0 * np.array(s.target_velocity_m_s)
    assert w.t_s == pytest.approx(30.0)
    assert w.target_position_m[:2] == pytest.approx(expected, abs=1e-6)
    assert w.vessel_positions_m[0, :2] == pytest.approx(expected, abs=1e-6)
    assert np.linalg.norm(w.target_position_m[:2] - start) == pytest.approx(30.0 * _speed(s), rel=1e-6)
    usv = w.usv_position_m[:2]
    assert w.distance_usv_target_m == pytest.approx(float(np.hypot(*(usv - expected))), abs=1e-6)
    assert w.target_velocity_m_s == pytest.approx(s.target_velocity_m_s)


@pytest.mark.parametrize("turn_deg_s", [3.0, -3.0])
def test_world_target_follows_the_arc_of_a_turn(turn_deg_s):
    s = scenario_from_dict(_file({"x": 500.0, "y": 100.0, "vx": 0.8, "vy": 0.6, "turn_deg_s": turn_deg_s},
                                 {"count": 2}), _rng(1))
    w = World(s, CLEAN, np.random.default_rng(1))
    omega = math.radians(turn_deg_s)
    p0, v0 = np.array([500.0, 100.0]), np.array([0.8, 0.6])
    radius = 1.0 / abs(omega)  # speed 1 m/s
    # centre of the circle: a quarter turn of the velocity toward the turn, at the radius
    left = np.array([-v0[1], v0[0]])
    centre = p0 + math.copysign(radius, omega) * left
    traffic0 = [np.array([v.x_m, v.y_m]) for v in s.traffic]
    period = 2 * math.pi / abs(omega)  # 120 s
    dt = 0.5
    for k in range(1, round(period / dt) + 1):
        w.advance(dt)
        t = k * dt
        ang = omega * t
        rot = np.array([[math.cos(ang), -math.sin(ang)], [math.sin(ang), math.cos(ang)]])
        expected = centre + rot @ (p0 - centre)
        pos = w.target_position_m[:2]
        assert pos == pytest.approx(expected, abs=1e-9)
        assert w.vessel_positions_m[0, :2] == pytest.approx(expected, abs=1e-9)
        assert np.linalg.norm(pos - centre) == pytest.approx(radius, rel=1e-12)
        assert w.target_velocity_m_s == pytest.approx(rot @ v0, abs=1e-12)
        if k == round(period / (4 * dt)):  # a quarter of the way round: the velocity turned 90 deg
            assert w.target_velocity_m_s == pytest.approx(math.copysign(1.0, omega) * left, abs=1e-9)
    assert w.target_position_m[:2] == pytest.approx(p0, abs=1e-9)  # a full circle: back at the start
    # the traffic still moves in straight lines
    for k, v in enumerate(s.traffic, start=2):
        assert w.vessel_positions_m[k, :2] == pytest.approx(traffic0[k - 2] + period * np.array([v.vx_m_s, v.vy_m_s]))


def test_world_arc_does_not_depend_on_the_step():
    s = scenario_from_dict(_file({"x": 0.0, "y": 0.0, "drift_m_s": [1.0, 1.0], "turn_deg_s": 5.0}), _rng(2))
    coarse, fine = World(s, CLEAN, np.random.default_rng(0)), World(s, CLEAN, np.random.default_rng(0))
    _advance(coarse, 20.0, 2.0)
    _advance(fine, 20.0, 0.1)
    assert coarse.target_position_m == pytest.approx(fine.target_position_m, abs=1e-9)
    straight = np.array(s.target_xy_m) + 20.0 * np.array(s.target_velocity_m_s)
    assert np.linalg.norm(coarse.target_position_m[:2] - straight) > 1.0  # it did turn

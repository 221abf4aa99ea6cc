"""Simulation scenarios: the mission plus the world it is flown in (target, USV dock region,
traffic, fault schedule, duration).

A scenario comes from a shipped mission by name (``yas``, ``corridor``, ``bay``: target,
USV start and traffic drawn with a seeded generator) or from a JSON file of the form::

    {
      "name": "yas, drifting target",                 # optional
      "mission": "yas" | {mission-file object} | "path/to/mission.json",
      "target": {"x": 900, "y": -100, "vx": 0.3, "vy": 0, "turn_deg_s": 0}
              | {"drift_m_s": [0.2, 1.0], "x": 900, "y": -100, "turn_deg_s": 0.5} | "random",
      "usv": {"dock": {"x": 52, "y": -30, "radius_m": 15}, "cruise_speed_m_s": 3.0},
      "traffic": {"count": 3} | [{"x": .., "y": .., "vx": .., "vy": .., "length_m": ..}],
      "faults": [{"kind": "visual_loss", "t_start_s": 400, "duration_s": 8}],
      "duration_s": 1800
    }

Everything but ``mission`` is optional (defaults: random target, the default dock region,
cruise 3 m/s, no traffic, no faults, 1800 s).  Metres, seconds, local ENU.  Every number has
its interval (:data:`SCENARIO_LIMITS`: positions within the mission's coordinate bound,
speeds within 50 m/s, durations up to 24 h; at most 20 vessels and 100 faults), which the
JSON Schema of :mod:`auslun_core.sim.scenario_schema` states too.  Every validation error is a
:class:`ScenarioError` naming the field in the file's dotted form (``faults[0].kind``,
``target.x``, ``usv.dock.radius_m``).

The target object:

* ``x``, ``y``: its position at t = 0 (required unless ``drift_m_s`` is given; with
  ``drift_m_s`` and neither of them, a random point in the polygon as for ``"random"``).
* ``vx``, ``vy``: its velocity at t = 0 (m/s, default 0: stationary).
* ``drift_m_s``: ``[lo, hi]``, instead of ``vx``/``vy`` (giving both is an error): the target
  drifts at a speed drawn uniformly in [lo, hi] m/s (0 <= lo <= hi <= 5) with a heading drawn
  uniformly in [0, 2 pi), from the scenario's generator after the traffic (so the position and
  the traffic are those of the same file without ``drift_m_s``).
* ``turn_deg_s``: its velocity vector turns at this constant rate (deg/s, counter-clockwise
  positive, |turn| <= 10, default 0): the target moves along a circular arc.

:func:`load_scenario` can also override the target's velocity of any scenario
(``target_drift_m_s``: a speed uniform in [0, max] m/s, a uniform heading) from a generator
stream of its own, so that the target's start position and the traffic stay those of the
stationary scenario for the same seed.  :meth:`Scenario.to_dict` writes the drawn velocity
(``vx``, ``vy``) and the turn (``turn_deg_s``).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, replace
from enum import StrEnum
from pathlib import Path
from typing import Any

import numpy as np
import shapely

from auslun_core.mission import (
    CASE_NAMES,
    COORD_LIMIT_M,
    NAME_MAX_CHARS,
    NAME_PATTERN,
    Interval,
    Mission,
    MissionError,
    json_integer,
    load_mission,
    read_json_file,
)

#: Seed used when a scenario is built by name without a generator (a name alone is deterministic).
DEFAULT_SCENARIO_SEED = 20240607

#: Default dock region: this far from the UAV ...
DOCK_DISTANCE_M = 60.0
#: ... along the sector centre rotated by this angle (outside the polygon, in view of the UAV).
DOCK_ROTATION_RAD = math.radians(-30.0)
DOCK_RADIUS_M = 15.0
#: Distractors of a named scenario.
NAMED_TRAFFIC_COUNT = 3
#: Generated distractors: length and speed ranges.
TRAFFIC_LENGTH_RANGE_M = (8.0, 20.0)
TRAFFIC_SPEED_RANGE_M_S = (0.2, 1.0)
#: Fastest drift of a target (file ``target.drift_m_s``, override ``target_drift_m_s``): a
#: drifting vessel, not one under way.
MAX_TARGET_DRIFT_M_S = 5.0
#: Fastest turn of the target's velocity vector (file ``target.turn_deg_s``): a slow turn.
MAX_TARGET_TURN_DEG_S = 10.0
#: Most vessels of a scenario's traffic (listed, or ``count``), and most faults.
MAX_TRAFFIC = 20
MAX_FAULTS = 100
#: The keys of a scenario file.
SCENARIO_KEYS = frozenset({"name", "note", "mission", "target", "usv", "traffic", "faults", "duration_s"})

_COORD = Interval(-COORD_LIMIT_M, COORD_LIMIT_M)
_VELOCITY = Interval(-50.0, 50.0)
_TIME = Interval(0.0, 86_400.0)
#: every number of the scenario file with its interval (m, m/s, s, deg/s), by dotted field name
#: (``traffic[]``: each listed vessel, ``faults[]``: each fault); like the mission's, engineering
#: bounds (24 h, 50 m/s, the mission's coordinate bound) that keep the simulation finite
SCENARIO_LIMITS: dict[str, Interval] = {
    "duration_s": Interval(0.0, _TIME.hi, lo_open=True),
    "target.x": _COORD, "target.y": _COORD, "target.vx": _VELOCITY, "target.vy": _VELOCITY,
    "target.drift_m_s[]": Interval(0.0, MAX_TARGET_DRIFT_M_S),
    "target.turn_deg_s": Interval(-MAX_TARGET_TURN_DEG_S, MAX_TARGET_TURN_DEG_S),
    "usv.dock.x": _COORD, "usv.dock.y": _COORD, "usv.dock.radius_m": Interval(0.0, 5000.0),
    "usv.cruise_speed_m_s": Interval(0.0, 50.0, lo_open=True),
    "traffic.count": Interval(0, MAX_TRAFFIC),
    "traffic[].x": _COORD, "traffic[].y": _COORD, "traffic[].vx": _VELOCITY, "traffic[].vy": _VELOCITY,
    "traffic[].length_m": Interval(0.0, 500.0, lo_open=True),
    "faults[].t_start_s": _TIME,
    "faults[].duration_s": Interval(0.0, _TIME.hi, lo_open=True),
}


class ScenarioError(MissionError):
    """Invalid scenario input; ``field`` is the dotted path, ``reason`` what is wrong."""


class FaultKind(StrEnum):
    """Fault modes of the simulated world."""

    VISUAL_LOSS = "visual_loss"  # USV detections suppressed (forced recovery test)
    DETECTOR_DROPOUT = "detector_dropout"  # all detections suppressed
    LASER_NO_RETURN = "laser_no_return"  # no laser returns
    DATALINK_GAP = "datalink_gap"  # no USV ranges, no commands delivered, LiDAR flag stale
    OUTLIER_BEARING = "outlier_bearing"  # pod-angle feedback offset by several degrees


@dataclass(frozen=True)
class FaultSpec:
    """One fault interval ``[t_start_s, t_start_s + duration_s)``."""

    kind: FaultKind
    t_start_s: float
    duration_s: float

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "kind", FaultKind(self.kind))
        except ValueError:
            raise ScenarioError("kind", f"unknown fault kind {self.kind!r}") from None
        _check(math.isfinite(self.t_start_s) and self.t_start_s >= 0, "t_start_s",
               f"must be a finite number >= 0, got {self.t_start_s!r}")
        _check(math.isfinite(self.duration_s) and self.duration_s > 0, "duration_s",
               f"must be a finite number > 0, got {self.duration_s!r}")

    @property
    def t_end_s(self) -> float:
        return self.t_start_s + self.duration_s

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind.value, "t_start_s": self.t_start_s, "duration_s": self.duration_s}


@dataclass(frozen=True)
class VesselSpec:
    """A vessel moving at constant velocity from ``(x_m, y_m)`` at t = 0."""

    x_m: float
    y_m: float
    vx_m_s: float = 0.0
    vy_m_s: float = 0.0
    length_m: float = 10.0

    def __post_init__(self) -> None:
        for name in ("x_m", "y_m", "vx_m_s", "vy_m_s"):
            _check(math.isfinite(getattr(self, name)), name, f"must be finite, got {getattr(self, name)!r}")
        _check(math.isfinite(self.length_m) and self.length_m > 0, "length_m",
               f"must be a finite number > 0, got {self.length_m!r}")

    def to_dict(self) -> dict[str, Any]:
        return {"x": self.x_m, "y": self.y_m, "vx": self.vx_m_s, "vy": self.vy_m_s, "length_m": self.length_m}


@dataclass(frozen=True)
class DockRegion:
    """Disk where the USV starts (at rest, at a seeded point)."""

    x_m: float
    y_m: float
    radius_m: float = DOCK_RADIUS_M

    def __post_init__(self) -> None:
        _check(math.isfinite(self.x_m), "x_m", f"must be finite, got {self.x_m!r}")
        _check(math.isfinite(self.y_m), "y_m", f"must be finite, got {self.y_m!r}")
        _check(math.isfinite(self.radius_m) and self.radius_m >= 0, "radius_m",
               f"must be a finite number >= 0, got {self.radius_m!r}")

    def to_dict(self) -> dict[str, Any]:
        return {"x": self.x_m, "y": self.y_m, "radius_m": self.radius_m}


@dataclass(frozen=True)
class Scenario:
    """A mission and the world it is flown in.

    Attributes:
        mission: search polygon, hover point, search and pod parameters.
        target_xy_m: target position at t = 0 (m, local frame).
        target_velocity_m_s: its velocity at t = 0 (zero: stationary).
        target_turn_rate_rad_s: constant turn rate of its velocity vector (counter-clockwise
            positive; zero: straight line, otherwise a circular arc of radius speed / rate).
        dock: USV start region.
        usv_cruise_speed_m_s: USV speed once it is guided.
        traffic: distractor vessels (identity OTHER).
        faults: scheduled fault intervals.
        duration_s: longest run.
        name: label.
        mission_ref: name of the shipped mission the scenario uses (written by :meth:`to_dict`
            instead of the mission object); None to embed the mission.
    """

    mission: Mission
    target_xy_m: tuple[float, float]
    dock: DockRegion
    target_velocity_m_s: tuple[float, float] = (0.0, 0.0)
    target_turn_rate_rad_s: float = 0.0
    usv_cruise_speed_m_s: float = 3.0
    traffic: tuple[VesselSpec, ...] = ()
    faults: tuple[FaultSpec, ...] = ()
    duration_s: float = 1800.0
    name: str = "scenario"
    mission_ref: str | None = None

    def __post_init__(self) -> None:
        _check(len(self.target_xy_m) == 2 and all(math.isfinite(v) for v in self.target_xy_m), "target_xy_m",
               f"must be two finite numbers, got {self.target_xy_m!r}")
        _check(len(self.target_velocity_m_s) == 2 and all(math.isfinite(v) for v in self.target_velocity_m_s),
               "target_velocity_m_s", f"must be two finite numbers, got {self.target_velocity_m_s!r}")
        max_turn = math.radians(MAX_TARGET_TURN_DEG_S)
        _check(math.isfinite(self.target_turn_rate_rad_s) and abs(self.target_turn_rate_rad_s) <= max_turn,
               "target_turn_rate_rad_s",
               f"must be a finite number within +-{max_turn:g} rad/s, got {self.target_turn_rate_rad_s!r}")
        _check(math.isfinite(self.usv_cruise_speed_m_s) and self.usv_cruise_speed_m_s > 0, "usv_cruise_speed_m_s",
               f"must be a finite number > 0, got {self.usv_cruise_speed_m_s!r}")
        _check(math.isfinite(self.duration_s) and self.duration_s > 0, "duration_s",
               f"must be a finite number > 0, got {self.duration_s!r}")
        _check(self.mission_ref is None or self.mission_ref in CASE_NAMES, "mission_ref",
               f"unknown shipped mission {self.mission_ref!r} (one of {', '.join(CASE_NAMES)})")

    @property
    def target_position_m(self) -> tuple[float, float, float]:
        return (self.target_xy_m[0], self.target_xy_m[1], 0.0)

    @property
    def dock_xy_m(self) -> tuple[float, float]:
        """Centre of the USV dock region."""
        return (self.dock.x_m, self.dock.y_m)

    @property
    def dock_radius_m(self) -> float:
        return self.dock.radius_m

    def to_dict(self) -> dict[str, Any]:
        """The explicit file form; ``scenario_from_dict(s.to_dict()) == s``."""
        return {
            "name": self.name,
            "mission": self.mission_ref if self.mission_ref is not None else self.mission.to_dict(),
            "target": {"x": self.target_xy_m[0], "y": self.target_xy_m[1],
                       "vx": self.target_velocity_m_s[0], "vy": self.target_velocity_m_s[1],
                       "turn_deg_s": _degrees_exact(self.target_turn_rate_rad_s)},
            "usv": {"dock": self.dock.to_dict(), "cruise_speed_m_s": self.usv_cruise_speed_m_s},
            "traffic": [v.to_dict() for v in self.traffic],
            "faults": [f.to_dict() for f in self.faults],
            "duration_s": self.duration_s,
        }


# --------------------------------------------------------------------------- building
def default_dock(mission: Mission) -> DockRegion:
    """Dock region 60 m from the UAV along the sector centre rotated by -30 deg, radius 15 m."""
    ang = mission.search.yaw_center_rad + DOCK_ROTATION_RAD
    x, y = mission.uav_xy_m
    return DockRegion(x + DOCK_DISTANCE_M * math.cos(ang), y + DOCK_DISTANCE_M * math.sin(ang), DOCK_RADIUS_M)


def random_point_in_polygon(mission: Mission, rng: np.random.Generator) -> tuple[float, float]:
    """A uniformly drawn point inside the mission polygon (rejection sampling in its bounds)."""
    poly = mission.polygon
    x0, y0, x1, y1 = poly.bounds
    for _ in range(1000):
        xs = rng.uniform(x0, x1, 32)
        ys = rng.uniform(y0, y1, 32)
        inside = np.flatnonzero(shapely.contains_xy(poly, xs, ys))
        if inside.size:
            k = int(inside[0])
            return float(xs[k]), float(ys[k])
    raise ScenarioError("mission.polygon", "could not draw a point inside the polygon")


def random_traffic(mission: Mission, count: int, rng: np.random.Generator) -> tuple[VesselSpec, ...]:
    """``count`` distractors at random points of the polygon, slow constant velocity, 8-20 m long."""
    out = []
    for _ in range(count):
        x, y = random_point_in_polygon(mission, rng)
        speed = rng.uniform(*TRAFFIC_SPEED_RANGE_M_S)
        course = rng.uniform(-math.pi, math.pi)
        length = rng.uniform(*TRAFFIC_LENGTH_RANGE_M)
        out.append(VesselSpec(x, y, speed * math.cos(course), speed * math.sin(course), length))
    return tuple(out)


def draw_drift_velocity(lo_m_s: float, hi_m_s: float, rng: np.random.Generator) -> tuple[float, float]:
    """A drift velocity (m/s): speed uniform in [lo, hi], heading uniform in [0, 2 pi) (two draws)."""
    speed = float(rng.uniform(lo_m_s, hi_m_s))
    heading = float(rng.uniform(0.0, 2.0 * math.pi))
    return (speed * math.cos(heading), speed * math.sin(heading))


def drift_stream(rng: np.random.Generator) -> np.random.Generator:
    """The generator of a drift override: a child spawned from ``rng``'s seed sequence, so the
    draws of ``rng`` itself (target position, traffic) are untouched.  A generator without a
    spawnable seed sequence seeds the child with one draw of its own."""
    try:
        return rng.spawn(1)[0]
    except TypeError:
        return np.random.default_rng(int(rng.integers(2**63)))


def named_scenario(name: str, rng: np.random.Generator | None = None) -> Scenario:
    """Scenario over a shipped mission: seeded target in the polygon, default dock, 3 distractors."""
    if name not in CASE_NAMES:
        raise ScenarioError("scenario", f"unknown scenario {name!r} (one of {', '.join(CASE_NAMES)}, or a JSON file)")
    gen = rng if rng is not None else np.random.default_rng(DEFAULT_SCENARIO_SEED)
    mission = load_mission(name)
    target = random_point_in_polygon(mission, gen)
    traffic = random_traffic(mission, NAMED_TRAFFIC_COUNT, gen)
    return Scenario(mission=mission, target_xy_m=target, dock=default_dock(mission), traffic=traffic,
                    name=name, mission_ref=name)


def load_scenario(name_or_path: str | Path, rng: np.random.Generator | None = None, *,
                  target_drift_m_s: float | None = None) -> Scenario:
    """A scenario by name (``yas``, ``corridor``, ``bay``) or from a JSON file.

    The random parts of a scenario (a ``"random"`` target, generated traffic, a file's
    ``target.drift_m_s``) use ``rng``; with None a fixed default seed makes a name or a file
    alone deterministic.  (The USV's start point in its dock region is drawn by the world.)

    ``target_drift_m_s`` (m/s, 0 to :data:`MAX_TARGET_DRIFT_M_S`) replaces the target's velocity
    with a drift at a speed uniform in [0, target_drift_m_s] and a uniform heading (its turn rate
    stays the scenario's), drawn from :func:`drift_stream` of the generator after the scenario is
    built: the target's start position and the traffic are exactly those without the override.
    None: the target moves as the scenario says.

    Raises:
        ScenarioError: unknown name, unreadable file, bad JSON or invalid content, or a bad
            ``target_drift_m_s`` (named so).
    """
    if target_drift_m_s is not None:
        _check_drift_max(target_drift_m_s, "target_drift_m_s")
    gen = rng if rng is not None else np.random.default_rng(DEFAULT_SCENARIO_SEED)
    if isinstance(name_or_path, str) and name_or_path in CASE_NAMES:
        scenario = named_scenario(name_or_path, gen)
    else:
        path = Path(name_or_path)
        data = read_json_file(path, ScenarioError, "named scenarios")
        scenario = scenario_from_dict(data, gen, base_dir=path.parent)
    if target_drift_m_s is None:
        return scenario
    return replace(scenario, target_velocity_m_s=draw_drift_velocity(0.0, target_drift_m_s, drift_stream(gen)))


def scenario_from_dict(data: Any, rng: np.random.Generator | None = None, *,
                       base_dir: Path | None = None) -> Scenario:
    """Build from the file form; raises :class:`ScenarioError` naming the field."""
    if not isinstance(data, Mapping):
        raise ScenarioError("scenario", "expected a JSON object")
    unknown = sorted(set(data) - SCENARIO_KEYS)
    if unknown:
        raise ScenarioError(unknown[0], "unknown key")
    gen = rng if rng is not None else np.random.default_rng(DEFAULT_SCENARIO_SEED)
    mission, ref = _mission(data.get("mission"), base_dir)
    name = data.get("name", mission.name)
    if not isinstance(name, str) or not re.search(NAME_PATTERN, name) or len(name) > NAME_MAX_CHARS:
        raise ScenarioError("name", f"must be a non-empty string (not only white space) of at most {NAME_MAX_CHARS} "
                                    "characters")
    target, velocity, drift, turn = _target(data.get("target", "random"), mission, gen)
    dock, cruise = _usv(data.get("usv", {}), mission)
    traffic = _traffic(data.get("traffic", []), mission, gen)
    if drift is not None:  # after the traffic: the same draws as the file without drift_m_s
        velocity = draw_drift_velocity(*drift, gen)
    faults = _faults(data.get("faults", []))
    duration = _ranged(data, "", "duration_s", 1800.0)
    return Scenario(mission=mission, target_xy_m=target, dock=dock, target_velocity_m_s=velocity,
                    target_turn_rate_rad_s=turn, usv_cruise_speed_m_s=cruise, traffic=traffic, faults=faults,
                    duration_s=duration, name=name, mission_ref=ref)


# --------------------------------------------------------------------------- file helpers
def _check(ok: bool, field_name: str, reason: str) -> None:
    if not ok:
        raise ScenarioError(field_name, reason)


def _num(sec: Mapping[str, Any], where: str, key: str, default: float | None = None) -> float:
    name = f"{where}.{key}" if where else key
    if key not in sec and default is None:
        raise ScenarioError(name, "missing")
    v = sec.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ScenarioError(name, f"expected a number, got {v!r}")
    try:
        v = float(v)
    except OverflowError:
        raise ScenarioError(name, f"must be finite, got {v}") from None
    if not math.isfinite(v):
        raise ScenarioError(name, f"must be finite, got {v}")
    return v


def _ranged(sec: Mapping[str, Any], where: str, key: str, default: float | None = None, *,
            limit: str | None = None) -> float:
    """``_num`` within its :data:`SCENARIO_LIMITS` interval (``limit``: the table's key, when
    ``where`` is an indexed path such as ``traffic[2]``)."""
    v = _num(sec, where, key, default)
    lim = SCENARIO_LIMITS[limit or (f"{where}.{key}" if where else key)]
    if not lim.holds(v):
        raise ScenarioError(f"{where}.{key}" if where else key, f"must be in {lim}, got {v:g}")
    return v


def _keys(sec: Mapping[str, Any], where: str, allowed: set[str]) -> None:
    unknown = sorted(set(sec) - allowed)
    if unknown:
        raise ScenarioError(f"{where}.{unknown[0]}", "unknown key")


def _object(raw: Any, where: str) -> Mapping[str, Any]:
    if not isinstance(raw, Mapping):
        raise ScenarioError(where, f"expected an object, got {raw!r}")
    return raw


def _mission(raw: Any, base_dir: Path | None) -> tuple[Mission, str | None]:
    if raw is None:
        raise ScenarioError("mission", f"missing (one of {', '.join(CASE_NAMES)}, a mission object or a file path)")
    try:
        if isinstance(raw, str):
            if raw in CASE_NAMES:
                return load_mission(raw), raw
            path = Path(raw)
            if not path.is_absolute() and base_dir is not None:
                path = base_dir / path
            return load_mission(path), None
        if isinstance(raw, Mapping):
            return Mission.from_dict(raw), None
    except MissionError as exc:
        raise ScenarioError(f"mission.{exc.field}", exc.reason) from exc
    raise ScenarioError("mission", f"expected a name, a path or a mission object, got {raw!r}")


def _degrees_exact(rad: float) -> float:
    """``rad`` in degrees, nudged by a few ulps where that makes ``math.radians`` give ``rad``
    back exactly (a turn read from a file round-trips through :meth:`Scenario.to_dict`)."""
    deg = math.degrees(rad)
    if math.radians(deg) == rad:
        return deg
    up = down = deg
    for _ in range(4):
        up, down = math.nextafter(up, math.inf), math.nextafter(down, -math.inf)
        for cand in (up, down):
            if math.radians(cand) == rad:
                return cand
    return deg


def _check_drift_max(value: Any, name: str) -> float:
    """A drift speed bound (m/s): a finite number in [0, MAX_TARGET_DRIFT_M_S]."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ScenarioError(name, f"expected a number (m/s), got {value!r}")
    try:
        v = float(value)
    except OverflowError:
        raise ScenarioError(name, f"must be finite, got {value}") from None
    _check(math.isfinite(v), name, f"must be finite, got {v}")
    _check(v >= 0, name, f"must be >= 0 m/s, got {v:g}")
    _check(v <= MAX_TARGET_DRIFT_M_S, name,
           f"at most {MAX_TARGET_DRIFT_M_S:g} m/s (a drifting target, not a vessel under way), got {v:g}")
    return v


def _drift_range(raw: Any) -> tuple[float, float]:
    name = "target.drift_m_s"
    if not isinstance(raw, list) or len(raw) != 2:
        raise ScenarioError(name, f"expected [lo, hi] in m/s, got {raw!r}")
    lo, hi = (_check_drift_max(v, name) for v in raw)
    _check(lo <= hi, name, f"lo must be <= hi, got [{lo:g}, {hi:g}]")
    return lo, hi


_Target = tuple[tuple[float, float], tuple[float, float], tuple[float, float] | None, float]


def _target(raw: Any, mission: Mission, rng: np.random.Generator) -> _Target:
    """(position, velocity, drift range or None, turn rate in rad/s) of the file's target."""
    if raw == "random":
        return random_point_in_polygon(mission, rng), (0.0, 0.0), None, 0.0
    if isinstance(raw, str):
        raise ScenarioError("target", f"expected an object {{x, y, vx, vy}} or 'random', got {raw!r}")
    sec = _object(raw, "target")
    _keys(sec, "target", {"x", "y", "vx", "vy", "drift_m_s", "turn_deg_s"})
    drift = None
    if "drift_m_s" in sec:
        if "vx" in sec or "vy" in sec:
            raise ScenarioError("target.drift_m_s", "give either drift_m_s or vx/vy, not both")
        drift = _drift_range(sec["drift_m_s"])
    turn_deg = _num(sec, "target", "turn_deg_s", 0.0)
    _check(abs(turn_deg) <= MAX_TARGET_TURN_DEG_S, "target.turn_deg_s",
           f"at most {MAX_TARGET_TURN_DEG_S:g} deg/s either way (a slow turn), got {turn_deg:g}")
    if drift is not None and "x" not in sec and "y" not in sec:
        xy = random_point_in_polygon(mission, rng)
    else:
        xy = (_ranged(sec, "target", "x"), _ranged(sec, "target", "y"))
    v = (_ranged(sec, "target", "vx", 0.0), _ranged(sec, "target", "vy", 0.0))
    return xy, v, drift, math.radians(turn_deg)


def _usv(raw: Any, mission: Mission) -> tuple[DockRegion, float]:
    sec = _object(raw, "usv")
    _keys(sec, "usv", {"dock", "cruise_speed_m_s"})
    dock = default_dock(mission)
    if "dock" in sec:
        d = _object(sec["dock"], "usv.dock")
        _keys(d, "usv.dock", {"x", "y", "radius_m"})
        radius = _ranged(d, "usv.dock", "radius_m", DOCK_RADIUS_M)
        dock = DockRegion(_ranged(d, "usv.dock", "x"), _ranged(d, "usv.dock", "y"), radius)
    cruise = _ranged(sec, "usv", "cruise_speed_m_s", 3.0)
    return dock, cruise


def _traffic(raw: Any, mission: Mission, rng: np.random.Generator) -> tuple[VesselSpec, ...]:
    if isinstance(raw, Mapping):
        _keys(raw, "traffic", {"count"})
        count = json_integer(raw.get("count"))
        if count is None or not SCENARIO_LIMITS["traffic.count"].holds(count):
            raise ScenarioError("traffic.count", f"must be an integer in {SCENARIO_LIMITS['traffic.count']}, "
                                                 f"got {raw.get('count')!r}")
        return random_traffic(mission, count, rng)
    if not isinstance(raw, list):
        raise ScenarioError("traffic", f"expected {{\"count\": N}} or a list of vessels, got {raw!r}")
    if len(raw) > MAX_TRAFFIC:
        raise ScenarioError("traffic", f"at most {MAX_TRAFFIC} vessels, got {len(raw)}")
    out = []
    for i, item in enumerate(raw):
        where = f"traffic[{i}]"
        sec = _object(item, where)
        _keys(sec, where, {"x", "y", "vx", "vy", "length_m"})
        length = _ranged(sec, where, "length_m", 12.0, limit="traffic[].length_m")
        x, y = (_ranged(sec, where, k, limit=f"traffic[].{k}") for k in ("x", "y"))
        vx, vy = (_ranged(sec, where, k, 0.0, limit=f"traffic[].{k}") for k in ("vx", "vy"))
        out.append(VesselSpec(x, y, vx, vy, length))
    return tuple(out)


def _faults(raw: Any) -> tuple[FaultSpec, ...]:
    if not isinstance(raw, list):
        raise ScenarioError("faults", f"expected a list of {{kind, t_start_s, duration_s}}, got {raw!r}")
    if len(raw) > MAX_FAULTS:
        raise ScenarioError("faults", f"at most {MAX_FAULTS} faults, got {len(raw)}")
    kinds = {k.value for k in FaultKind}
    out = []
    for i, item in enumerate(raw):
        where = f"faults[{i}]"
        sec = _object(item, where)
        _keys(sec, where, {"kind", "t_start_s", "duration_s"})
        kind = sec.get("kind")
        if not isinstance(kind, str) or kind not in kinds:
            raise ScenarioError(f"{where}.kind", f"must be one of {', '.join(sorted(kinds))}, got {kind!r}")
        t0 = _ranged(sec, where, "t_start_s", limit="faults[].t_start_s")
        dur = _ranged(sec, where, "duration_s", limit="faults[].duration_s")
        out.append(FaultSpec(FaultKind(kind), t0, dur))
    return tuple(out)

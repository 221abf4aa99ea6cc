"""The pod command sequence of a search plan: segments, sweeps, rings, their times, and the
contract every plan meets (:func:`check_plan`); the range-from-pitch relation
(:func:`ground_range_m`).

Produced by :mod:`auslun_core.planning.rings` and :mod:`auslun_core.planning.baseline`, executed
by :mod:`auslun_core.supervision.executor`, measured by :mod:`auslun_core.planning.coverage`.
Radians inside; :meth:`ScanPlan.to_dict` gives degrees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from auslun_core.mission import Mission
from auslun_core.types import FloatArray


@dataclass(frozen=True)
class Segment:
    """One constant-zoom piece of a sweep, flown from ``yaw_start_rad`` to ``yaw_end_rad``.

    Yaws are absolute (counter-clockwise from +x), unwrapped along the sweep.
    """

    yaw_start_rad: float
    yaw_end_rad: float
    pitch_rad: float
    hfov_rad: float
    rate_rad_s: float
    far_range_m: float  # farthest polygon range this segment is sized for

    @property
    def span_rad(self) -> float:
        return abs(self.yaw_end_rad - self.yaw_start_rad)

    @property
    def time_s(self) -> float:
        return self.span_rad / self.rate_rad_s


@dataclass(frozen=True)
class Sweep:
    """A continuous yaw sweep: a chain of segments in flown order."""

    segments: tuple[Segment, ...]

    @property
    def yaw_start_rad(self) -> float:
        return self.segments[0].yaw_start_rad

    @property
    def yaw_end_rad(self) -> float:
        return self.segments[-1].yaw_end_rad

    @property
    def time_s(self) -> float:
        return sum(s.time_s for s in self.segments)


@dataclass(frozen=True)
class Ring:
    """One pitch ring: its sweeps in flown order."""

    sweeps: tuple[Sweep, ...]

    @property
    def segments(self) -> list[Segment]:
        return [s for sw in self.sweeps for s in sw.segments]

    @property
    def main_segment(self) -> Segment:
        """The segment with the narrowest HFOV (the one sized for the farthest point)."""
        return min(self.segments, key=lambda s: (s.hfov_rad, -s.span_rad))

    @property
    def time_s(self) -> float:
        return sum(sw.time_s for sw in self.sweeps)


@dataclass(frozen=True)
class ScanPlan:
    """A pod command sequence with its times; metrics come from :mod:`auslun_core.planning.coverage`.

    Attributes:
        mission: the mission planned.
        rings: far to near.
        strategy: ``fixed``, ``zoom`` or ``baseline``.
        warnings: what the operator should know (undetectable or unreachable parts...).
    """

    mission: Mission
    rings: tuple[Ring, ...]
    strategy: str
    warnings: tuple[str, ...] = ()

    @property
    def segments(self) -> list[Segment]:
        return [s for r in self.rings for s in r.segments]

    @property
    def scan_time_s(self) -> float:
        """Sweep time, eq. total_time generalised to segments: sum of span / (HFOV / T_s)."""
        return sum(r.time_s for r in self.rings)

    @property
    def reposition_time_s(self) -> float:
        """Pod moves between consecutive segments (slew at max rate, zoom at its rate);
        the move to the first segment is not counted."""
        return sum(_move_time_s(self.mission, a, b) for a, b in zip(self.segments, self.segments[1:], strict=False))

    @property
    def total_time_s(self) -> float:
        return self.scan_time_s + self.reposition_time_s

    def commands(self) -> list[dict[str, float | str]]:
        """The plan as pod commands (degrees): a slew to each segment start, then the sweep."""
        out: list[dict[str, float | str]] = []
        prev: Segment | None = None
        max_rate = math.degrees(self.mission.pod.max_rate_rad_s)
        for seg in self.segments:
            if prev is None or not _continues(prev, seg):
                out.append({
                    "kind": "slew", "pitch_deg": math.degrees(seg.pitch_rad),
                    "yaw_deg": math.degrees(seg.yaw_start_rad), "hfov_deg": math.degrees(seg.hfov_rad),
                    "max_rate_deg_s": max_rate,
                    "duration_s": 0.0 if prev is None else _move_time_s(self.mission, prev, seg),
                })
            out.append({
                "kind": "sweep", "pitch_deg": math.degrees(seg.pitch_rad),
                "yaw_deg": math.degrees(seg.yaw_end_rad), "hfov_deg": math.degrees(seg.hfov_rad),
                "max_rate_deg_s": math.degrees(seg.rate_rad_s), "duration_s": seg.time_s,
            })
            prev = seg
        return out

    def to_dict(self) -> dict[str, Any]:
        """The ``auslun plan --json`` form (degrees; see README "Plan output")."""
        h = self.mission.altitude_m
        rings = []
        for ring in self.rings:
            main = ring.main_segment
            rings.append({
                "pitch_deg": math.degrees(main.pitch_rad),
                "hfov_deg": math.degrees(main.hfov_rad),
                "range_m": ground_range_m(h, main.pitch_rad),
                "sweep_rate_deg_s": math.degrees(main.rate_rad_s),
                "time_s": ring.time_s,
                "sweeps": [
                    {
                        "yaw_start_deg": math.degrees(s.yaw_start_rad),
                        "yaw_end_deg": math.degrees(s.yaw_end_rad),
                        "pitch_deg": math.degrees(s.pitch_rad),
                        "hfov_deg": math.degrees(s.hfov_rad),
                        "sweep_rate_deg_s": math.degrees(s.rate_rad_s),
                        "far_range_m": s.far_range_m,
                        "time_s": s.time_s,
                        "chain": k,
                    }
                    for k, sw in enumerate(ring.sweeps)
                    for s in sw.segments
                ],
            })
        return {
            "mission": self.mission.name,
            "strategy": self.strategy,
            "rings": rings,
            "scan_time_s": self.scan_time_s,
            "reposition_time_s": self.reposition_time_s,
            "total_time_s": self.total_time_s,
            "warnings": list(self.warnings),
            "commands": self.commands(),
        }


# ------------------------------------------------------------------------------ geometry
def ground_range_m(h_m: float, depression_rad: float) -> float:
    """Ground range of the water point seen at ``depression_rad`` below the horizon from height
    ``h_m`` (eq. range_from_pitch: rho = h / tan(theta_p)); inf at or above the horizon, 0 at
    the nadir.  The one definition of this relation: planner, plots and scene use it."""
    if depression_rad <= 0.0:
        return math.inf
    if depression_rad >= math.pi / 2:
        return 0.0
    return h_m / math.tan(depression_rad)


def ground_ranges_m(h_m: float, depression_rad: FloatArray) -> FloatArray:
    """:func:`ground_range_m` of an array of depressions (elementwise, with numpy's tangent)."""
    with np.errstate(divide="ignore"):
        r = np.where(depression_rad <= 0, np.inf, h_m / np.tan(np.minimum(depression_rad, math.pi / 2)))
    return np.where(depression_rad >= math.pi / 2, 0.0, r)


# ------------------------------------------------------------------------------ contract
def check_plan(plan: ScanPlan, *, tol_rad: float = 1e-9) -> list[str]:
    """Contract every plan (planner or baseline) must meet; returns the violations."""
    m = plan.mission
    s = m.search
    zoom = m.pod.zoom
    problems: list[str] = []
    half = min(s.yaw_span_rad, 2 * math.pi) / 2
    for i, ring in enumerate(plan.rings):
        if not ring.sweeps:
            problems.append(f"ring {i}: no sweeps")
        for seg in ring.segments:
            for yaw in (seg.yaw_start_rad, seg.yaw_end_rad):
                rel = yaw - s.yaw_center_rad
                if s.yaw_span_rad < 2 * math.pi - 1e-9 and abs(rel) > half + tol_rad:
                    problems.append(f"ring {i}: yaw {math.degrees(yaw):.3f} deg outside the admissible sector")
            if not zoom.hfov_min_rad - tol_rad <= seg.hfov_rad <= zoom.hfov_max_rad + tol_rad:
                problems.append(f"ring {i}: hfov {math.degrees(seg.hfov_rad):.3f} deg outside the pod limits")
            if seg.pitch_rad > s.pitch_max_rad + tol_rad:
                problems.append(f"ring {i}: pitch {math.degrees(seg.pitch_rad):.3f} deg beyond pitch_max")
            if abs(seg.rate_rad_s - seg.hfov_rad / s.in_view_time_s) > 1e-12:
                problems.append(f"ring {i}: sweep rate is not HFOV / T_s")
    if plan.strategy != "zoom":  # zoom-aware rings vary their pitch along the sweep
        for i in range(1, len(plan.rings)):
            if plan.rings[i].main_segment.pitch_rad < plan.rings[i - 1].main_segment.pitch_rad - 1e-9:
                problems.append(f"ring {i}: rings are not ordered far to near")
    return problems


def _continues(a: Segment, b: Segment) -> bool:
    return abs(a.yaw_end_rad - b.yaw_start_rad) < 1e-12


def _move_time_s(mission: Mission, a: Segment, b: Segment) -> float:
    rate = mission.pod.max_rate_rad_s
    slew = max(abs(b.pitch_rad - a.pitch_rad), abs(b.yaw_start_rad - a.yaw_end_rad)) / rate
    zoom = abs(math.log(b.hfov_rad / a.hfov_rad)) / mission.pod.zoom_log_rate_per_s
    return max(slew, zoom)

"""FOV-aware annular pod search (paper section "FOV-Aware Pod Search").

The planner turns the water polygon into rings of yaw sweeps flown far to near
(eq. far_to_near_order).  Each ring has a pitch (eq. pitch_sequence, reported with its
centre range eq. range_from_pitch), the widest HFOV that keeps a target of nominal length at
>= gamma_w of the image width at the farthest polygon point the ring must show
(eq. detection_constraint), a vertical overlap eta with the previous ring
(eq. overlap_constraint, written in image angles), yaw intervals from the polygon and the
ring's band (eq. yaw_range) and the sweep rate HFOV / T_s (eq. yaw_sweep_rate).

Where the paper approximates, this module is exact on the pinhole model:

* The band of a ring is the range interval between the ground hits of its image's top and
  bottom edges; the yaw intervals are the bearings where the polygon meets the part of that
  band the ring is responsible for (not the circle at the ring's centre range), so a concave
  polygon gives several intervals per ring.  Sweep ends get a pointing-error margin.
* Detectability is judged at the farthest polygon point each sweep must show, with the
  slant range as the depth bound (depth along the optical axis never exceeds it).
* Strategy ``fixed``: one HFOV per ring (the paper's zoom schedule, made exact).  Strategy
  ``zoom``: a sweep is a chain of segments with their own pitch and HFOV that follow the
  polygon's far edge bearing by bearing.  ``auto`` plans both and keeps the faster.
* The greedy far-to-near ring stack is optimal per bearing: each ring reaches as near as
  its image allows, which makes every later ring's farthest point (hence its HFOV) as
  near (as wide) as possible.  Ring count and boundaries follow from it; segments are
  merged when a zoom/pitch change costs more time than it saves.
* Repositioning between sweeps (pod slew at max rate, zoom at its rate) is reported apart
  from the scan time.

Radians inside; :meth:`ScanPlan.to_dict` gives degrees.
"""

from __future__ import annotations

import logging
import math
from typing import Literal

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import Point

from auslun_core.mission import Mission, MissionError
from auslun_core.planning.plan import Ring, ScanPlan, Segment, Sweep, ground_range_m
from auslun_core.planning.polar import PolarProfile
from auslun_core.planning.rays import (
    Piece,
    RayState,
    RingContext,
    detection_limit_m,
    index_runs,
    max_hfov_for_range_rad,
    quantize_hfov,
    window_min,
)
from auslun_core.types import FloatArray

__all__ = ["STRATEGIES", "PlanningError", "RingPlanner", "Strategy", "plan_search"]

log = logging.getLogger(__name__)

Strategy = Literal["fixed", "zoom", "auto"]
STRATEGIES: tuple[str, ...] = ("fixed", "zoom", "auto")

_MAX_RINGS = 40
_LADDER_RATIO = 1.02  # initial zoom-aware pieces: HFOV levels 2 % apart, then merged


class PlanningError(MissionError):
    """The mission cannot be planned (names the field and the reason)."""


# ------------------------------------------------------------------------------ planner
class RingPlanner:
    """The polygon-aware ring planner.  ``plan(mission)`` returns a :class:`ScanPlan`.

    Args:
        strategy: ``fixed`` (one HFOV per ring), ``zoom`` (zoom-aware sweeps) or ``auto``
            (both, keep the one with the smaller total time).
        bearing_step_rad: ray spacing of the polar model (vertex bearings are added).
    """

    def __init__(self, strategy: Strategy = "auto", bearing_step_rad: float = math.radians(0.05)) -> None:
        if strategy not in STRATEGIES:
            raise ValueError(f"strategy: must be one of {STRATEGIES}, got {strategy!r}")
        self.strategy = strategy
        self.bearing_step_rad = bearing_step_rad

    def plan(self, mission: Mission) -> ScanPlan:
        profile, warnings, r_det = self._prepare(mission)
        if self.strategy == "auto":
            plans = [self._build(mission, profile, s, r_det, warnings) for s in ("fixed", "zoom")]
            return min(plans, key=lambda p: p.total_time_s)
        return self._build(mission, profile, self.strategy, r_det, warnings)

    # ------------------------------------------------------------------ stages
    def _prepare(self, mission: Mission) -> tuple[PolarProfile, list[str], float]:
        s = mission.search
        poly = mission.polygon
        ux, uy = mission.uav_xy_m
        profile = PolarProfile.build(poly, (ux, uy), s.yaw_center_rad, s.yaw_span_rad, self.bearing_step_rad)
        warnings: list[str] = []
        if not profile.has_polygon.any():
            raise PlanningError(
                "polygon",
                f"lies entirely outside the admissible yaw sector (centre {math.degrees(s.yaw_center_rad):g} deg, "
                f"span {math.degrees(s.yaw_span_rad):g} deg)",
            )
        if s.yaw_span_rad < 2 * math.pi - 1e-9:
            sector = _sector_polygon((ux, uy), s.yaw_center_rad, s.yaw_span_rad, _far_radius(mission) * 2)
            outside = poly.difference(sector).area
            if outside > 1e-6 * poly.area:
                warnings.append(
                    f"{outside / 1e6:.4f} km2 ({100 * outside / poly.area:.2f} %) of the polygon lies outside the "
                    f"admissible yaw sector and is not searched"
                )
        r_det = detection_limit_m(mission)
        far = float(profile.farthest().max())
        if far > r_det:
            if profile.farthest_below(r_det).max() <= 0:
                raise PlanningError(
                    "polygon",
                    f"lies entirely beyond {r_det:.0f} m, where even the narrowest HFOV "
                    f"shows a {s.target_length_m:g} m target below {s.min_width_fraction:g} of the image width",
                )
            beyond = poly.difference(Point(ux, uy).buffer(r_det, quad_segs=512)).area
            warnings.append(
                f"polygon reaches {far:.0f} m; beyond {r_det:.0f} m even the narrowest HFOV shows a "
                f"{s.target_length_m:g} m target below {s.min_width_fraction:g} of the image width: "
                f"planned for the reachable part only, {beyond / 1e6:.4f} km2 "
                f"({100 * beyond / poly.area:.2f} %) left undetectable"
            )
        return profile, warnings, r_det

    def _build(
        self, mission: Mission, profile: PolarProfile, strategy: str, r_det: float, warnings: list[str]
    ) -> ScanPlan:
        n = len(profile.bearings_rad)
        state = RayState(profile.farthest_below(r_det), np.full(n, np.nan), np.full(n, np.nan))
        ctx = RingContext(mission, profile, state, self.bearing_step_rad)
        warn = list(warnings)
        rings: list[Ring] = []
        for _ in range(_MAX_RINGS):
            active = state.far_m > 0
            if not active.any():
                break
            ctx.begin_ring()
            pieces = self._ring_pieces(ctx, active, strategy)
            progressed = False
            for pc in pieces:
                swept = np.arange(pc.lo, pc.hi + 1)[pc.swept]
                if len(swept) == 0:
                    continue
                new_far = profile.farthest_below(ground_range_m(ctx.h, pc.bottom), swept)
                progressed |= bool(np.any(new_far < state.far_m[swept]))
                state.far_m[swept] = new_far
                state.bottom_prev[swept] = pc.bottom
                state.vfov_prev[swept] = pc.vfov
            if not progressed:
                break
            rings.append(self._ring_from_pieces(ctx, [p for p in pieces if p.swept.any()], len(rings)))
        left = state.far_m > 0
        if left.any():
            near = float(profile.nearest()[left].min())
            warn.append(
                f"water nearer than the steepest admissible pitch reaches "
                f"({math.degrees(mission.search.pitch_max_rad):g} deg) is not covered: from {near:.0f} m along "
                f"{int(left.sum())} of {n} bearings"
            )
        if not rings:
            raise PlanningError("polygon", "no part of the polygon can be planned")
        return ScanPlan(mission, tuple(rings), strategy, tuple(warn))

    def _ring_pieces(self, ctx: RingContext, active: NDArray[np.bool_], strategy: str) -> list[Piece]:
        mission, state = ctx.mission, ctx.state
        bear = ctx.profile.bearings_rad
        hfov_ray = np.full(len(bear), np.inf)
        hfov_ray[active] = quantize_hfov(mission, max_hfov_for_range_rad(mission, state.far_m[active]))
        if np.isnan(hfov_ray[active]).any():
            raise PlanningError("pod.zoom_steps_deg", "no zoom step is narrow enough for the detection constraint")
        runs = index_runs(active)
        if strategy == "fixed":
            hfov = float(hfov_ray[active].min())
            pieces = [ctx.shape(Piece(lo, hi, hfov)) for lo, hi in runs]
            top = min(pc.top for pc in pieces)  # one pitch for the whole ring
            for pc in pieces:
                pc.top = top
                ctx.place(pc)
            return self._split_unswept(pieces)
        window = mission.search.pointing_margin_rad + self.bearing_step_rad
        hwin = window_min(bear, np.where(active, hfov_ray, np.inf), window)
        pieces = []
        for lo, hi in runs:
            pieces.extend(self._zoom_pieces(ctx, lo, hi, hwin))
        return pieces

    @staticmethod
    def _zoom_pieces(ctx: RingContext, lo: int, hi: int, hwin: FloatArray) -> list[Piece]:
        """Split one run of rays into constant-HFOV pieces, then merge neighbours wherever a
        change of zoom and pitch costs more time than the wider HFOV saves."""
        mission = ctx.mission
        vals = hwin[lo : hi + 1]
        level = np.floor(np.log(vals) / math.log(_LADDER_RATIO))
        cuts = np.flatnonzero(np.diff(level) != 0) + 1
        bounds = np.concatenate([[0], cuts, [len(vals)]])
        pieces = [
            ctx.shape(Piece(lo + int(b0), lo + int(b1) - 1, float(vals[b0:b1].min())))
            for b0, b1 in zip(bounds[:-1], bounds[1:], strict=True)
        ]
        T = mission.search.in_view_time_s

        def cost(p: Piece) -> float:
            return ctx.span(p) * T / p.hfov

        def switch(p: Piece, q: Piece) -> float:
            zoom = abs(math.log(p.hfov / q.hfov)) / mission.pod.zoom_log_rate_per_s
            return max(zoom, abs(p.pitch - q.pitch) / mission.pod.max_rate_rad_s)

        def gain(k: int) -> tuple[float, Piece | None]:
            p, q = pieces[k], pieces[k + 1]
            merged = ctx.shape(Piece(p.lo, q.hi, min(p.hfov, q.hfov)))
            g = cost(p) + cost(q) + switch(p, q) - cost(merged)
            if k > 0:
                g += switch(pieces[k - 1], p) - switch(pieces[k - 1], merged)
            if k + 2 < len(pieces):
                g += switch(q, pieces[k + 2]) - switch(merged, pieces[k + 2])
            return g, merged

        cand = [gain(k) for k in range(len(pieces) - 1)]
        while cand:
            k = max(range(len(cand)), key=lambda j: cand[j][0])
            g, merged = cand[k]
            if g <= 0.0 or merged is None:
                break
            pieces[k : k + 2] = [merged]
            del cand[k]
            for j in (k - 1, k, k + 1):
                if 0 <= j < len(cand):
                    cand[j] = gain(j)
        return pieces

    @staticmethod
    def _split_unswept(pieces: list[Piece]) -> list[Piece]:
        """Cut pieces at rays the ring does not need to sweep (fixed strategy)."""
        out: list[Piece] = []
        for pc in pieces:
            for lo, hi in index_runs(pc.swept):
                q = Piece(pc.lo + lo, pc.lo + hi, pc.hfov, pc.vfov, pc.top, pc.pitch, pc.bottom, pc.far_m)
                q.swept = pc.swept[lo : hi + 1]
                out.append(q)
        return out

    @staticmethod
    def _ring_from_pieces(ctx: RingContext, pieces: list[Piece], ring_index: int) -> Ring:
        """Chains of contiguous pieces become sweeps over their bearings (out to the
        neighbouring empty rays, plus the pointing margin, within the sector), flown in
        alternating direction ring to ring."""
        s = ctx.mission.search
        bear = ctx.profile.bearings_rad
        half = min(s.yaw_span_rad, 2 * math.pi) / 2
        m = s.pointing_margin_rad
        T = s.in_view_time_s
        chains: list[list[Piece]] = []
        for pc in sorted(pieces, key=lambda p: p.lo):
            if chains and chains[-1][-1].hi + 1 == pc.lo:
                chains[-1].append(pc)
            else:
                chains.append([pc])
        spans: list[list[tuple[float, float, Piece]]] = []
        for chain in chains:
            lo_b = max(bear[max(chain[0].lo - 1, 0)] - m, -half)
            hi_b = min(bear[min(chain[-1].hi + 1, len(bear) - 1)] + m, half)
            edges = [lo_b] + [0.5 * (bear[p.hi] + bear[p.hi + 1]) for p in chain[:-1]] + [hi_b]
            sp = [(edges[k], edges[k + 1], p) for k, p in enumerate(chain)]
            if spans and sp[0][0] <= spans[-1][-1][1]:
                # margins overlap: one sweep (the pod would otherwise stop and restart in place)
                last = spans[-1]
                cut = 0.5 * (last[-1][1] + sp[0][0])
                last[-1] = (last[-1][0], cut, last[-1][2])
                sp[0] = (cut, sp[0][1], sp[0][2])
                last.extend(sp)
            else:
                spans.append(sp)
        c = ctx.profile.center_rad
        forward = ring_index % 2 == 0
        sweeps: list[Sweep] = []
        for sp in spans:
            segs = [Segment(c + a0, c + a1, p.pitch, p.hfov, p.hfov / T, p.far_m) for a0, a1, p in sp if a1 > a0]
            if not forward:
                segs = [
                    Segment(g.yaw_end_rad, g.yaw_start_rad, g.pitch_rad, g.hfov_rad, g.rate_rad_s, g.far_range_m)
                    for g in reversed(segs)
                ]
            if segs:
                sweeps.append(Sweep(tuple(segs)))
        if not forward:
            sweeps.reverse()
        return Ring(tuple(sweeps))


def plan_search(mission: Mission, strategy: Strategy = "auto") -> ScanPlan:
    """Plan ``mission`` with :class:`RingPlanner`."""
    return RingPlanner(strategy).plan(mission)


def _far_radius(mission: Mission) -> float:
    ux, uy = mission.uav_xy_m
    v = np.asarray(mission.polygon_xy_m) - np.array([ux, uy])
    return float(np.hypot(v[:, 0], v[:, 1]).max())


def _sector_polygon(origin: tuple[float, float], center: float, span: float, radius: float) -> shapely.Polygon:
    n = max(8, int(math.degrees(span)))
    ang = np.linspace(center - span / 2, center + span / 2, n)
    pts = [origin] + [(origin[0] + radius * math.cos(t), origin[1] + radius * math.sin(t)) for t in ang]
    return shapely.Polygon(pts)

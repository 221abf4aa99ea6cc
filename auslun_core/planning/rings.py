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
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import Point

from auslun_core.camera import vfov_from_hfov
from auslun_core.mission import Mission, MissionError
from auslun_core.planning.plan import Ring, ScanPlan, Segment, Sweep, ground_range_m
from auslun_core.planning.polar import PolarProfile
from auslun_core.types import FloatArray

__all__ = ["STRATEGIES", "PlanningError", "Ring", "RingPlanner", "ScanPlan", "SectorBaseline", "Segment", "Sweep",
           "check_plan", "detection_limit_m", "max_hfov_for_range_rad", "plan_search"]

log = logging.getLogger(__name__)

Strategy = Literal["fixed", "zoom", "auto"]
STRATEGIES: tuple[str, ...] = ("fixed", "zoom", "auto")

_MAX_RINGS = 40
_LADDER_RATIO = 1.02  # initial zoom-aware pieces: HFOV levels 2 % apart, then merged


class PlanningError(MissionError):
    """The mission cannot be planned (names the field and the reason)."""


def _ranges_of_depression(h_m: float, dep: FloatArray) -> FloatArray:
    with np.errstate(divide="ignore"):
        r = np.where(dep <= 0, np.inf, h_m / np.tan(np.minimum(dep, math.pi / 2)))
    return np.where(dep >= math.pi / 2, 0.0, r)


def max_hfov_for_range_rad(mission: Mission, range_m: FloatArray | float) -> FloatArray:
    """Widest HFOV showing the nominal target at >= gamma_w of the width at ground range
    ``range_m`` (eq. detection_constraint, slant range as the depth bound), unquantised."""
    s = mission.search
    slant = np.hypot(np.asarray(range_m, dtype=float), mission.altitude_m)
    return 2.0 * np.arctan(s.target_length_m / (2.0 * s.min_width_fraction * slant))


def detection_limit_m(mission: Mission) -> float:
    """Farthest ground range where even the narrowest HFOV meets gamma_w."""
    s = mission.search
    hmin = mission.pod.zoom.steps_rad[0] if mission.pod.zoom.steps_rad else mission.pod.zoom.hfov_min_rad
    slant = s.target_length_m / (2.0 * s.min_width_fraction * math.tan(hmin / 2.0))
    h = mission.altitude_m
    return math.sqrt(slant * slant - h * h) * (1.0 - 1e-9) if slant > h else 0.0


def _quantize(mission: Mission, hfov: FloatArray) -> FloatArray:
    zoom = mission.pod.zoom
    hfov = np.minimum(hfov, zoom.hfov_max_rad)
    if zoom.continuous:
        return hfov
    steps = np.asarray(zoom.steps_rad)
    idx = np.searchsorted(steps, hfov * (1 + 1e-12), side="right") - 1
    return np.where(idx >= 0, steps[np.maximum(idx, 0)], np.nan)


def _window_min(bearings: FloatArray, values: FloatArray, half_width: float) -> FloatArray:
    """Minimum of ``values`` over bearings within +-half_width of each sample."""
    lo = np.searchsorted(bearings, bearings - half_width, side="left")
    hi = np.searchsorted(bearings, bearings + half_width, side="right")
    out = values.copy()
    width = int((hi - lo).max()) if len(bearings) else 0
    idx = np.arange(len(bearings))
    for k in range(1, width + 1):
        for j in (idx - k, idx + k):
            ok = (j >= lo) & (j < hi) & (j >= 0) & (j < len(bearings))
            out[ok] = np.minimum(out[ok], values[j[ok]])
    return out


def _runs(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """Inclusive index runs where ``mask`` is true."""
    if not mask.any():
        return []
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    starts = np.flatnonzero(d == 1)
    ends = np.flatnonzero(d == -1) - 1
    return list(zip(starts.tolist(), ends.tolist(), strict=True))


@dataclass
class _RayState:
    """Per-ray bookkeeping of the far-to-near construction."""

    far_m: FloatArray  # farthest polygon range still to cover (-inf: done / no water)
    bottom_prev: FloatArray  # depression of the previous ring's bottom edge (NaN: none)
    vfov_prev: FloatArray


@dataclass
class _Piece:
    """A bearing run of rays flown with one pitch and one HFOV."""

    lo: int
    hi: int  # inclusive ray indices
    hfov: float
    vfov: float = 0.0
    top: float = 0.0  # depression of the image's top edge
    pitch: float = 0.0
    bottom: float = 0.0
    far_m: float = 0.0
    swept: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, bool))


@dataclass
class _Context:
    mission: Mission
    profile: PolarProfile
    state: _RayState
    step_rad: float
    req_cont: FloatArray = field(default_factory=lambda: np.zeros(0))
    req_fresh: FloatArray = field(default_factory=lambda: np.zeros(0))

    @property
    def h(self) -> float:
        return self.mission.altitude_m

    def span(self, p: _Piece) -> float:
        b = self.profile.bearings_rad
        return float(b[p.hi] - b[p.lo]) + self.step_rad

    def begin_ring(self) -> None:
        """Per-ray requirements on the next ring's image top edge (depression, rad).

        A ray whose remaining water continues from the previous ring's bottom edge needs the
        overlap of eq. overlap_constraint: top <= bottom_prev - eta (V_prev + V) / 2, i.e.
        ``cont - eta V / 2``; a ray whose water starts afresh needs the top to clear its
        farthest point by the pointing margin: top <= ``fresh``.
        """
        s = self.mission.search
        st = self.state
        act = st.far_m > 0
        bprev = st.bottom_prev
        rho_prev = _ranges_of_depression(self.h, np.nan_to_num(bprev, nan=-1.0))
        continuing = act & np.isfinite(bprev) & np.isclose(st.far_m, rho_prev, rtol=1e-9, atol=1e-9)
        self.req_cont = np.where(continuing, bprev - s.ring_overlap * st.vfov_prev / 2.0, np.inf)
        dep_far = np.arctan2(self.h, np.where(act, st.far_m, 1.0))
        self.req_fresh = np.where(act & ~continuing, dep_far - s.pointing_margin_rad, np.inf)

    def shape(self, pc: _Piece) -> _Piece:
        """Pitch and band of a piece: its image top clears every ray's requirement."""
        pc.vfov = vfov_from_hfov(pc.hfov, self.mission.pod.aspect_ratio)
        sl = slice(pc.lo, pc.hi + 1)
        top_cont = float(self.req_cont[sl].min()) - self.mission.search.ring_overlap * pc.vfov / 2.0
        pc.top = min(top_cont, float(self.req_fresh[sl].min()))
        return self.place(pc)

    def place(self, pc: _Piece) -> _Piece:
        """Pitch from the top edge (capped at pitch_max), bottom edge, and which rays the
        band reaches (eq. pitch_sequence: the pitch is the depression of the ring's centre)."""
        s = self.mission.search
        pc.pitch = min(pc.top + pc.vfov / 2.0, s.pitch_max_rad)
        pc.top = pc.pitch - pc.vfov / 2.0
        pc.bottom = pc.pitch + pc.vfov / 2.0
        rho_b = ground_range_m(self.h, pc.bottom)
        far = self.state.far_m[pc.lo : pc.hi + 1]
        pc.swept = (far > 0) & (far >= rho_b * (1 - 1e-12))
        pc.far_m = float(far.max()) if len(far) else 0.0
        return pc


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
        state = _RayState(profile.farthest_below(r_det), np.full(n, np.nan), np.full(n, np.nan))
        ctx = _Context(mission, profile, state, self.bearing_step_rad)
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

    def _ring_pieces(self, ctx: _Context, active: NDArray[np.bool_], strategy: str) -> list[_Piece]:
        mission, state = ctx.mission, ctx.state
        bear = ctx.profile.bearings_rad
        hfov_ray = np.full(len(bear), np.inf)
        hfov_ray[active] = _quantize(mission, max_hfov_for_range_rad(mission, state.far_m[active]))
        if np.isnan(hfov_ray[active]).any():
            raise PlanningError("pod.zoom_steps_deg", "no zoom step is narrow enough for the detection constraint")
        runs = _runs(active)
        if strategy == "fixed":
            hfov = float(hfov_ray[active].min())
            pieces = [ctx.shape(_Piece(lo, hi, hfov)) for lo, hi in runs]
            top = min(pc.top for pc in pieces)  # one pitch for the whole ring
            for pc in pieces:
                pc.top = top
                ctx.place(pc)
            return self._split_unswept(pieces)
        window = mission.search.pointing_margin_rad + self.bearing_step_rad
        hwin = _window_min(bear, np.where(active, hfov_ray, np.inf), window)
        pieces = []
        for lo, hi in runs:
            pieces.extend(self._zoom_pieces(ctx, lo, hi, hwin))
        return pieces

    @staticmethod
    def _zoom_pieces(ctx: _Context, lo: int, hi: int, hwin: FloatArray) -> list[_Piece]:
        """Split one run of rays into constant-HFOV pieces, then merge neighbours wherever a
        change of zoom and pitch costs more time than the wider HFOV saves."""
        mission = ctx.mission
        vals = hwin[lo : hi + 1]
        level = np.floor(np.log(vals) / math.log(_LADDER_RATIO))
        cuts = np.flatnonzero(np.diff(level) != 0) + 1
        bounds = np.concatenate([[0], cuts, [len(vals)]])
        pieces = [
            ctx.shape(_Piece(lo + int(b0), lo + int(b1) - 1, float(vals[b0:b1].min())))
            for b0, b1 in zip(bounds[:-1], bounds[1:], strict=True)
        ]
        T = mission.search.in_view_time_s

        def cost(p: _Piece) -> float:
            return ctx.span(p) * T / p.hfov

        def switch(p: _Piece, q: _Piece) -> float:
            zoom = abs(math.log(p.hfov / q.hfov)) / mission.pod.zoom_log_rate_per_s
            return max(zoom, abs(p.pitch - q.pitch) / mission.pod.max_rate_rad_s)

        def gain(k: int) -> tuple[float, _Piece | None]:
            p, q = pieces[k], pieces[k + 1]
            merged = ctx.shape(_Piece(p.lo, q.hi, min(p.hfov, q.hfov)))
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
    def _split_unswept(pieces: list[_Piece]) -> list[_Piece]:
        """Cut pieces at rays the ring does not need to sweep (fixed strategy)."""
        out: list[_Piece] = []
        for pc in pieces:
            for lo, hi in _runs(pc.swept):
                q = _Piece(pc.lo + lo, pc.lo + hi, pc.hfov, pc.vfov, pc.top, pc.pitch, pc.bottom, pc.far_m)
                q.swept = pc.swept[lo : hi + 1]
                out.append(q)
        return out

    @staticmethod
    def _ring_from_pieces(ctx: _Context, pieces: list[_Piece], ring_index: int) -> Ring:
        """Chains of contiguous pieces become sweeps over their bearings (out to the
        neighbouring empty rays, plus the pointing margin, within the sector), flown in
        alternating direction ring to ring."""
        s = ctx.mission.search
        bear = ctx.profile.bearings_rad
        half = min(s.yaw_span_rad, 2 * math.pi) / 2
        m = s.pointing_margin_rad
        T = s.in_view_time_s
        chains: list[list[_Piece]] = []
        for pc in sorted(pieces, key=lambda p: p.lo):
            if chains and chains[-1][-1].hi + 1 == pc.lo:
                chains[-1].append(pc)
            else:
                chains.append([pc])
        spans: list[list[tuple[float, float, _Piece]]] = []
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


# ------------------------------------------------------------------------------ baseline
class SectorBaseline:
    """The fixed-sector angular raster of the paper's comparison: the rings, pitches, HFOVs,
    overlap and in-view time of the one-HFOV-per-ring plan, each ring swept over the whole
    admissible sector (pod centre from one sector edge to the other)."""

    def plan(self, mission: Mission, reference: ScanPlan | None = None) -> ScanPlan:
        ref = reference
        if ref is None or ref.strategy != "fixed":
            ref = RingPlanner("fixed").plan(mission)
        s = mission.search
        c = s.yaw_center_rad
        half = min(s.yaw_span_rad, 2 * math.pi) / 2
        rings = []
        for k, ring in enumerate(ref.rings):
            main = ring.main_segment
            a, b = (c - half, c + half) if k % 2 == 0 else (c + half, c - half)
            seg = Segment(a, b, main.pitch_rad, main.hfov_rad, main.rate_rad_s, main.far_range_m)
            rings.append(Ring((Sweep((seg,)),)))
        return ScanPlan(mission, tuple(rings), "baseline", ref.warnings)


# ------------------------------------------------------------------------------ checker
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


def _far_radius(mission: Mission) -> float:
    ux, uy = mission.uav_xy_m
    v = np.asarray(mission.polygon_xy_m) - np.array([ux, uy])
    return float(np.hypot(v[:, 0], v[:, 1]).max())


def _sector_polygon(origin: tuple[float, float], center: float, span: float, radius: float) -> shapely.Polygon:
    n = max(8, int(math.degrees(span)))
    ang = np.linspace(center - span / 2, center + span / 2, n)
    pts = [origin] + [(origin[0] + radius * math.cos(t), origin[1] + radius * math.sin(t)) for t in ang]
    return shapely.Polygon(pts)

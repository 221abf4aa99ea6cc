"""Plan metrics from the true camera footprints (not the planner's annular model).

Each segment of a plan is swept by rotating the pinhole footprint of its (pitch, HFOV) about
the vertical through the UAV (the UAV is level and fixed, so the footprint at yaw psi is the
footprint at yaw 0 turned by psi).  The footprints are sampled at a yaw step of at most
min(0.1 deg, HFOV / 20) and unioned with shapely; every sample is really seen, so the union
is inside the continuous sweep and coverage figures are conservative.  A plan of more than
:data:`MAX_FOOTPRINT_SAMPLES` samples (narrow fields of view over many rings: a 1 deg lens took
35 s) has its steps widened by one common factor until it has that many: the evaluation's time
stays bounded, the figures stay conservative (coarser scallops), and the plans of the shipped
cases (at most 3 602 samples) are evaluated as before.

Detectability is judged like the independent verifier does: a polygon point covered by a
segment is seen with the pod at the segment yaw closest to the point's bearing; a broadside
target of length L at depth z along the optical axis spans L / (2 z tan(H/2)) of the image
width.  A point is detectable if some covering segment gives >= gamma_w.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import shapely
from shapely.geometry import Point
from shapely.geometry.base import BaseGeometry

from auslun_core.camera import footprint_xy
from auslun_core.planning.plan import ScanPlan, Segment

#: most footprint samples of one plan's evaluation (see the module's docstring)
MAX_FOOTPRINT_SAMPLES = 10_000


@dataclass(frozen=True)
class PlanMetrics:
    """What a plan really achieves on the water plane (areas in m^2).

    Attributes:
        polygon_area_m2: area of the search polygon.
        coverage_fraction: covered polygon area / polygon area.
        uncovered_area_m2: polygon area no footprint reaches.
        redundant_area_m2: area scanned outside the polygon, within the polygon's farthest
            range from the UAV (what lies beyond is not counted: no plan can avoid seeing
            sky-ward parts of a grazing image).
        undetectable_fraction: fraction of the polygon that is covered but where no covering
            segment shows a nominal target at >= gamma_w of the image width.
        min_width_fraction_seen: smallest best width fraction over covered grid points.
        grid_points: polygon points used for the detectability estimate.
        ring_footprint_area_m2: per ring, the area its sweeps see (within the clip radius).
    """

    polygon_area_m2: float
    coverage_fraction: float
    uncovered_area_m2: float
    redundant_area_m2: float
    undetectable_fraction: float
    min_width_fraction_seen: float
    grid_points: int
    ring_footprint_area_m2: tuple[float, ...] = field(default=())

    def to_dict(self) -> dict[str, Any]:
        return {
            "polygon_area_m2": self.polygon_area_m2,
            "coverage_fraction": self.coverage_fraction,
            "uncovered_area_m2": self.uncovered_area_m2,
            "redundant_area_m2": self.redundant_area_m2,
            "undetectable_fraction": self.undetectable_fraction,
            "min_width_fraction_seen": self.min_width_fraction_seen,
            "grid_points": self.grid_points,
            "ring_footprint_area_m2": list(self.ring_footprint_area_m2),
        }


def _sample_count(seg: Segment, yaw_step_rad: float, step_scale: float = 1.0) -> int:
    step = min(yaw_step_rad, seg.hfov_rad / 20.0) * step_scale
    return max(2, int(math.ceil(seg.span_rad / step)) + 1)


def segment_coverage(plan: ScanPlan, seg: Segment, clip_m: float, yaw_step_rad: float,
                     step_scale: float = 1.0) -> BaseGeometry:
    """Union of the true footprints of one segment's sweep (local frame), within ``clip_m``;
    ``step_scale`` widens the sample step (see :data:`MAX_FOOTPRINT_SAMPLES`)."""
    m = plan.mission
    base = footprint_xy(
        seg.pitch_rad, 0.0, seg.hfov_rad, aspect_ratio=m.pod.aspect_ratio, altitude_m=m.altitude_m,
        max_range_m=clip_m,
    )
    if len(base) < 3:
        return shapely.Polygon()
    n = _sample_count(seg, yaw_step_rad, step_scale)
    yaws = np.linspace(seg.yaw_start_rad, seg.yaw_end_rad, n)
    c, s = np.cos(yaws)[:, None], np.sin(yaws)[:, None]
    x = base[None, :, 0] * c - base[None, :, 1] * s
    y = base[None, :, 0] * s + base[None, :, 1] * c
    ux, uy = m.uav_xy_m
    rings = np.stack([x + ux, y + uy], axis=-1)
    polys = shapely.polygons(rings)
    return shapely.union_all(polys)


def evaluate_plan(
    plan: ScanPlan,
    *,
    yaw_step_rad: float = math.radians(0.1),
    grid_points: int = 20000,
) -> PlanMetrics:
    """Coverage, redundant area and detectability of ``plan`` from true footprints."""
    m = plan.mission
    poly = m.polygon
    ux, uy = m.uav_xy_m
    verts = np.asarray(m.polygon_xy_m) - np.array([ux, uy])
    r_far = float(np.hypot(verts[:, 0], verts[:, 1]).max())
    clip_m = 1.05 * r_far + 1.0
    disk_clip = Point(ux, uy).buffer(clip_m, quad_segs=512)
    disk_far = Point(ux, uy).buffer(r_far, quad_segs=512)
    seg_unions: list[list[BaseGeometry]] = []
    ring_areas: list[float] = []
    samples = sum(_sample_count(seg, yaw_step_rad) for ring in plan.rings for seg in ring.segments)
    scale = max(1.0, samples / MAX_FOOTPRINT_SAMPLES)
    for ring in plan.rings:
        unions = [shapely.intersection(segment_coverage(plan, seg, clip_m, yaw_step_rad, scale), disk_clip)
                  for seg in ring.segments]
        seg_unions.append(unions)
        ring_areas.append(float(shapely.union_all(unions).area) if unions else 0.0)
    everything = shapely.union_all([u for us in seg_unions for u in us])
    shapely.prepare(poly)
    covered = shapely.intersection(everything, poly).area
    uncovered = poly.area - covered
    redundant = shapely.difference(shapely.intersection(everything, disk_far), poly).area
    undetectable, min_frac, n_pts = _detectability(plan, seg_unions, grid_points)
    return PlanMetrics(
        polygon_area_m2=float(poly.area),
        coverage_fraction=float(covered / poly.area),
        uncovered_area_m2=float(max(uncovered, 0.0)),
        redundant_area_m2=float(redundant),
        undetectable_fraction=undetectable,
        min_width_fraction_seen=min_frac,
        grid_points=n_pts,
        ring_footprint_area_m2=tuple(ring_areas),
    )


#: the grid of the detectability estimate is laid over the polygon's bounding box with at most
#: this many times ``grid_points`` points: a sliver (a 7 000 m2 triangle 22 km long) had 5e8 of
#: them (90 s) and now gets fewer points inside; the shipped cases (box / area at most 2.4) keep
#: their grids
MAX_GRID_BOX_FACTOR = 10


def polygon_grid(plan: ScanPlan, grid_points: int) -> tuple[np.ndarray, np.ndarray]:
    """A regular grid of about ``grid_points`` points inside the polygon (local frame); fewer for
    a polygon that fills less than 1 / :data:`MAX_GRID_BOX_FACTOR` of its bounding box."""
    poly = plan.mission.polygon
    minx, miny, maxx, maxy = poly.bounds
    n = max(grid_points, 100)
    spacing = max(math.sqrt(poly.area / n), math.sqrt((maxx - minx) * (maxy - miny) / (MAX_GRID_BOX_FACTOR * n)))
    xs = np.arange(minx + spacing / 2, maxx, spacing)
    ys = np.arange(miny + spacing / 2, maxy, spacing)
    X, Y = (a.ravel() for a in np.meshgrid(xs, ys))
    inside = shapely.contains_xy(poly, X, Y)
    return X[inside], Y[inside]


def _detectability(plan: ScanPlan, seg_unions: list[list[BaseGeometry]], grid_points: int) -> tuple[float, float, int]:
    m = plan.mission
    s = m.search
    X, Y = polygon_grid(plan, grid_points)
    if len(X) == 0:
        return 0.0, math.nan, 0
    ux, uy = m.uav_xy_m
    dx, dy = X - ux, Y - uy
    bearing = np.arctan2(dy, dx)
    best = np.zeros(len(X))
    covered = np.zeros(len(X), bool)
    for ring, unions in zip(plan.rings, seg_unions, strict=True):
        for seg, U in zip(ring.segments, unions, strict=True):
            if U.is_empty:
                continue
            lo, hi = sorted((seg.yaw_start_rad, seg.yaw_end_rad))
            mid = 0.5 * (lo + hi)
            rel = (bearing - mid + math.pi) % (2 * math.pi) - math.pi
            # only points within the sweep's bearings plus the half image width can be inside
            near = np.abs(rel) <= (hi - lo) / 2 + seg.hfov_rad
            if not near.any():
                continue
            idx = np.flatnonzero(near)
            inside = shapely.contains_xy(U, X[idx], Y[idx])
            idx = idx[inside]
            if len(idx) == 0:
                continue
            yaw = np.clip(mid + rel[idx], lo, hi)
            depth = math.cos(seg.pitch_rad) * (dx[idx] * np.cos(yaw) + dy[idx] * np.sin(yaw)) + m.altitude_m * math.sin(
                seg.pitch_rad
            )
            width = 2 * np.maximum(depth, 1e-9) * math.tan(seg.hfov_rad / 2)
            frac = np.where(depth > 0, s.target_length_m / width, 0.0)
            best[idx] = np.maximum(best[idx], frac)
            covered[idx] = True
    below = covered & (best < s.min_width_fraction)
    min_frac = float(best[covered].min()) if covered.any() else math.nan
    return float(below.mean()), min_frac, int(len(X))

"""The search polygon seen from the hover point: which ranges along each bearing are water
to search.

The planner works on rays cast from the point under the UAV at a fine bearing step plus
every vertex bearing.  Along a ray the polygon is a union of range intervals; the farthest
polygon point of any bearing wedge lies on one of the wedge's bounding rays or at a polygon
vertex inside it, so with the vertex rays included the sampled extremes are exact.

Bearings here are *relative to the admissible sector centre*, in radians, within
[-span/2, span/2].  For a full-circle sector the centre is moved so that the seam at
+-180 deg falls in the widest bearing gap of the polygon (no sweep needs to cross it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import Polygon

from auslun_core.types import FloatArray


@dataclass(frozen=True)
class PolarProfile:
    """Range intervals of the polygon along rays from the hover point.

    Attributes:
        center_rad: absolute bearing (CCW from +x) that relative bearing 0 stands for.
        bearings_rad: relative bearings of the rays, ascending, shape (m,).
        starts_m, ends_m: (m, k) range intervals inside the polygon along each ray,
            NaN-padded: first the crossings' intervals in ascending order, then the
            polygon vertices lying on the ray as point intervals.
    """

    center_rad: float
    bearings_rad: FloatArray
    starts_m: FloatArray
    ends_m: FloatArray

    @classmethod
    def build(
        cls,
        polygon: Polygon,
        origin_xy_m: tuple[float, float],
        center_rad: float,
        span_rad: float,
        step_rad: float = math.radians(0.05),
    ) -> PolarProfile:
        ox, oy = origin_xy_m
        verts = np.asarray(polygon.exterior.coords)[:-1] - np.array([ox, oy])
        full = span_rad >= 2 * math.pi - 1e-9
        if full:
            center_rad = _seam_center(verts, center_rad)
            span_rad = 2 * math.pi
        half = span_rad / 2
        n = max(2, int(math.ceil(span_rad / step_rad)) + 1)
        grid = np.linspace(-half, half, n)
        vb = _wrap(np.arctan2(verts[:, 1], verts[:, 0]) - center_rad)
        vb = vb[np.abs(vb) <= half]
        bearings = np.unique(np.concatenate([grid, vb]))
        starts, ends = _cast(polygon, verts, (ox, oy), bearings + center_rad)
        # every vertex is a polygon point on its own ray, even where the ray only grazes the
        # boundary (an edge along the ray, a vertex touching it): add it as a point interval
        vb_all = _wrap(np.arctan2(verts[:, 1], verts[:, 0]) - center_rad)
        vr_all = np.hypot(verts[:, 0], verts[:, 1])
        keep = np.abs(vb_all) <= half
        if keep.any():
            idx = np.searchsorted(bearings, vb_all[keep])
            idx = np.clip(idx, 0, len(bearings) - 1)
            pts = np.full((len(bearings), int(keep.sum())), np.nan)
            pts[idx, np.arange(len(idx))] = vr_all[keep]
            starts = np.concatenate([starts, pts], axis=1)
            ends = np.concatenate([ends, pts], axis=1)
        return cls(center_rad, bearings, starts, ends)

    # ------------------------------------------------------------------ queries
    @property
    def has_polygon(self) -> NDArray[np.bool_]:
        return np.asarray(np.isfinite(self.starts_m).any(axis=1))

    def farthest_below(self, cap_m: FloatArray | float, index: NDArray[np.intp] | None = None) -> FloatArray:
        """Farthest polygon range along each ray (or the rays ``index``) that is <= ``cap_m``
        (intervals starting at the cap do not count); -inf where there is none."""
        s, e = self.starts_m, self.ends_m
        if index is not None:
            s, e = s[index], e[index]
        cap = np.broadcast_to(np.asarray(cap_m, dtype=float), (len(s),))[:, None]
        with np.errstate(invalid="ignore"):
            cand = np.where(s < cap, np.minimum(e, cap), -np.inf)
        cand = np.where(np.isnan(cand), -np.inf, cand)
        return cand.max(axis=1) if cand.shape[1] else np.full(len(s), -np.inf)

    def nearest(self) -> FloatArray:
        """Nearest polygon range along each ray (inf where there is none)."""
        s = np.where(np.isnan(self.starts_m), np.inf, self.starts_m)
        return s.min(axis=1) if s.shape[1] else np.full(len(self.bearings_rad), np.inf)

    def farthest(self) -> FloatArray:
        """Farthest polygon range along each ray (-inf where there is none)."""
        return self.farthest_below(np.inf)


def _wrap(a: FloatArray) -> FloatArray:
    return (a + math.pi) % (2 * math.pi) - math.pi


def _seam_center(verts: FloatArray, center_rad: float) -> float:
    """For a 360 deg sector: a centre whose opposite bearing lies in the widest gap of the
    polygon's bearings (unchanged when the polygon surrounds the origin)."""
    b = np.arctan2(verts[:, 1], verts[:, 0])
    d = np.diff(np.concatenate([b, b[:1]]))
    winding = float(np.sum(_wrap(d)))
    if abs(winding) > math.pi:  # origin inside: every bearing has water
        return center_rad
    # the bearings covered form one arc (polygon connected, origin outside); find its gap
    unwrapped = np.concatenate([[b[0]], b[0] + np.cumsum(_wrap(d))])
    lo, hi = float(unwrapped.min()), float(unwrapped.max())
    if hi - lo >= 2 * math.pi:
        return center_rad
    return float(_wrap(np.array([(lo + hi) / 2]))[0])


def _cast(
    polygon: Polygon, verts: FloatArray, origin: tuple[float, float], bearings_abs: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Ray-polygon range intervals for every bearing (absolute, rad)."""
    rings = [np.asarray(polygon.exterior.coords)] + [np.asarray(r.coords) for r in polygon.interiors]
    P = np.concatenate([r[:-1] for r in rings]) - np.array(origin)
    Q = np.concatenate([r[1:] for r in rings]) - np.array(origin)
    E = Q - P
    d = np.stack([np.cos(bearings_abs), np.sin(bearings_abs)], axis=1)  # (m, 2)
    cP = d[:, :1] * P[None, :, 1] - d[:, 1:] * P[None, :, 0]  # cross(d, P)  (m, n)
    cQ = d[:, :1] * Q[None, :, 1] - d[:, 1:] * Q[None, :, 0]
    crosses = (cP > 0) != (cQ > 0)
    denom = d[:, :1] * E[None, :, 1] - d[:, 1:] * E[None, :, 0]  # cross(d, E)
    num = P[None, :, 0] * E[None, :, 1] - P[None, :, 1] * E[None, :, 0]  # cross(P, E)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = num / denom
    scale = float(np.abs(verts).max()) if len(verts) else 1.0
    eps = 1e-9 * max(scale, 1.0)
    t = np.where(crosses & (t > eps), t, np.inf)
    t.sort(axis=1)
    # is the ray inside the polygon just after leaving the origin?
    probe = d * eps * 10 + np.array(origin)
    inside0 = shapely.contains_xy(polygon, probe[:, 0], probe[:, 1])
    m = len(bearings_abs)
    counts = np.isfinite(t).sum(axis=1)
    kmax = int(((counts + inside0) // 2 + 1).max()) if m else 1
    starts = np.full((m, kmax), np.nan)
    ends = np.full((m, kmax), np.nan)
    for i in range(m):
        ts = t[i, : counts[i]]
        if inside0[i]:
            ts = np.concatenate([[0.0], ts])
        if len(ts) % 2:  # numerical odd count: close at the last crossing
            ts = ts[:-1]
        k = len(ts) // 2
        starts[i, :k] = ts[0::2]
        ends[i, :k] = ts[1::2]
    return starts, ends

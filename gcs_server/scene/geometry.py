"""Pure geometry of the 3D scene: the pod frustum in viser's convention, the ring footprints and
sweep arcs of a plan, the pod's footprint on the water, and the line / mesh arrays viser takes.

Frames: local ENU (x east, y north, z up, water at z = 0); camera forward-left-up; pod pitch
positive down and yaw positive left relative to the body.  viser's frustum is an OpenCV camera
(+z forward, +x right, +y down) with a *vertical* FOV: :func:`frustum_pose` is the one place
that converts.  Degrees only in the dicts read here (plan JSON, state); radians inside.

No viser server and no I/O: numpy, viser's rotation helpers and the core's camera model.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from viser.transforms import SO3

from auslun_core.camera import footprint_xy, vfov_from_hfov
from auslun_core.frames import R_L_C, rot_z
from auslun_core.planning.plan import ground_range_m
from auslun_core.types import FloatArray

Wxyz = tuple[float, float, float, float]
Mesh = tuple[FloatArray, NDArray[np.uint32]]

#: OpenCV camera axes (x right, y down, z forward) expressed in our forward-left-up camera frame.
R_FLU_CV = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def frustum_pose(pitch_deg: float, yaw_deg: float, hfov_deg: float, aspect: float, *,
                 body_yaw_deg: float = 0.0) -> tuple[Wxyz, float]:
    """viser frustum orientation and vertical FOV from our pod angles (the one conversion).

    Args:
        pitch_deg: pod pitch relative to the body, positive down (deg).
        yaw_deg: pod yaw relative to the body, positive left (deg).
        hfov_deg: horizontal FOV, edge to edge (deg).
        aspect: image width / height.
        body_yaw_deg: UAV body yaw, counter-clockwise from east (deg); the UAV is level.

    Returns:
        ``(wxyz, vertical_fov_rad)``: the quaternion of R_L_CV (OpenCV camera +z forward, +x right,
        +y down, to local ENU) and the vertical FOV tan(V/2) = tan(H/2) / aspect (rad).
    """
    R_L_cam = R_L_C(math.radians(pitch_deg), math.radians(yaw_deg), yaw_left_rad=math.radians(body_yaw_deg))
    q = SO3.from_matrix(R_L_cam @ R_FLU_CV).wxyz
    wxyz = (float(q[0]), float(q[1]), float(q[2]), float(q[3]))
    return wxyz, vfov_from_hfov(math.radians(hfov_deg), aspect)


def pod_footprint(pod: Mapping[str, Any], uav_xyz: Sequence[float], *, body_yaw_deg: float, aspect: float,
                  max_range_m: float, z_m: float) -> FloatArray:
    """The pod image's outline on the water as (n, 3) points at height ``z_m`` (n < 3: none)."""
    fp = footprint_xy(math.radians(pod["pitch_deg"]), math.radians(pod["yaw_deg"]), math.radians(pod["hfov_deg"]),
                      aspect_ratio=aspect, altitude_m=uav_xyz[2], max_range_m=max_range_m,
                      R_L_B_=rot_z(math.radians(body_yaw_deg)))
    return np.column_stack([fp + (uav_xyz[0], uav_xyz[1]), np.full(len(fp), z_m)])


def capped_range_m(h_m: float, depression_rad: float, cap_m: float) -> float:
    """Ground range at ``depression_rad`` below the horizon (:func:`ground_range_m`), at most
    ``cap_m`` (at or above the horizon: ``cap_m``)."""
    return min(ground_range_m(h_m, depression_rad), cap_m)


# ------------------------------------------------------------------------------ viser arrays
def annular_sector(center_xy: Sequence[float], r0_m: float, r1_m: float, a0_rad: float, a1_rad: float, *,
                   z_m: float = 0.0, step_rad: float = math.radians(1.0)) -> Mesh:
    """Triangle mesh (vertices (n, 3), faces (m, 3)) of the sector r0..r1, a0..a1 around ``center_xy``."""
    n = max(1, math.ceil(abs(a1_rad - a0_rad) / step_rad))
    ang = np.linspace(a0_rad, a1_rad, n + 1)
    c, s = np.cos(ang), np.sin(ang)
    inner = np.column_stack([center_xy[0] + r0_m * c, center_xy[1] + r0_m * s, np.full(n + 1, z_m)])
    outer = np.column_stack([center_xy[0] + r1_m * c, center_xy[1] + r1_m * s, np.full(n + 1, z_m)])
    verts = np.empty((2 * (n + 1), 3))
    verts[0::2], verts[1::2] = inner, outer
    k = np.arange(n, dtype=np.uint32) * 2
    faces = np.concatenate([np.column_stack([k, k + 1, k + 2]), np.column_stack([k + 1, k + 3, k + 2])])
    return verts, faces.astype(np.uint32)


def polyline_segments(points: FloatArray, *, closed: bool = False) -> FloatArray:
    """(n, 3) points to viser's (m, 2, 3) segments."""
    pts = np.asarray(points, dtype=float)
    ends = np.roll(pts, -1, axis=0) if closed else pts[1:]
    starts = pts if closed else pts[:-1]
    return np.stack([starts, ends], axis=1)


def arc_points(center_xy: Sequence[float], r_m: float, a0_rad: float, a1_rad: float, *, z_m: float,
               step_rad: float = math.radians(1.0)) -> FloatArray:
    """(n, 3) points of the arc of radius ``r_m`` from ``a0_rad`` to ``a1_rad`` (CCW from +x)."""
    n = max(1, math.ceil(abs(a1_rad - a0_rad) / step_rad))
    ang = np.linspace(a0_rad, a1_rad, n + 1)
    return np.column_stack([center_xy[0] + r_m * np.cos(ang), center_xy[1] + r_m * np.sin(ang), np.full(n + 1, z_m)])


#: the unit circle as segments (scaled and rotated into a 1-sigma ellipse)
UNIT_CIRCLE = polyline_segments(arc_points((0.0, 0.0), 1.0, 0.0, 2 * math.pi, z_m=0.0, step_rad=2 * math.pi / 72))
#: the unit circle and the circle of radius 2 (scaled and rotated into the 1- and 2-sigma ellipses)
SIGMA_RINGS = np.concatenate([UNIT_CIRCLE, 2.0 * UNIT_CIRCLE])
#: a placeholder for a line node that has nothing to show yet
NO_SEGMENT = np.zeros((1, 2, 3))


def faded(color: Sequence[int], w: float) -> tuple[int, int, int]:
    """``color`` (RGB 0..255) mixed with white by ``w`` (0: the colour, 1: white)."""
    r, g, b = (round(c + w * (255 - c)) for c in color)
    return r, g, b


def ring_colors(*parts: tuple[int, Sequence[int]]) -> NDArray[np.uint8]:
    """Per-segment colours (m, 2, 3) of line segments made of ``(segment count, RGB)`` parts."""
    return np.concatenate([np.broadcast_to(np.asarray(c, dtype=np.uint8), (n, 2, 3)) for n, c in parts])


def nice_step(x: float) -> float:
    """The least of 1, 2, 5, 10 times a power of ten that is >= ``x``."""
    e = 10 ** math.floor(math.log10(max(x, 1e-9)))
    return next(m * e for m in (1, 2, 5, 10) if m * e >= x)


# ------------------------------------------------------------------------------ plan drawing
def _chain_ends(sweeps: Sequence[Mapping[str, Any]]) -> dict[Any, tuple[float, float]]:
    """Lowest and highest yaw (deg) of each chain: one continuous sweep of several segments."""
    ends: dict[Any, tuple[float, float]] = {}
    for sw in sweeps:
        a = sorted((float(sw["yaw_start_deg"]), float(sw["yaw_end_deg"])))
        lo0, hi0 = ends.get(sw.get("chain"), (math.inf, -math.inf))
        ends[sw.get("chain")] = (min(lo0, a[0]), max(hi0, a[1]))
    return ends


def ring_drawing(ring: Mapping[str, Any], uav_xyz: Sequence[float], *, aspect: float, far_m: float,
                 z_m: float, arc_z_m: float) -> tuple[Mesh | None, list[FloatArray]]:
    """One planned ring (plan JSON): the mesh of its sweeps' footprints on the water at ``z_m``
    (None without sweeps) and each sweep's arc at its centre range as segments at ``arc_z_m``.

    Only the two ends of a chain of segments get the half-image margin; footprints reach at
    most ``far_m`` (near edge) and 1.05 ``far_m`` (far edge).
    """
    ux, uy, uz = (float(v) for v in uav_xyz)
    sweeps = ring.get("sweeps", [])
    ends = _chain_ends(sweeps)
    verts: list[FloatArray] = []
    faces: list[NDArray[np.uint32]] = []
    arcs: list[FloatArray] = []
    nv = 0
    for sw in sweeps:
        pitch = math.radians(float(sw.get("pitch_deg", ring.get("pitch_deg", 0.0))))
        hfov = math.radians(float(sw.get("hfov_deg", ring.get("hfov_deg", 10.0))))
        vfov = vfov_from_hfov(hfov, aspect)
        a0_deg, a1_deg = float(sw["yaw_start_deg"]), float(sw["yaw_end_deg"])
        chain_lo, chain_hi = ends[sw.get("chain")]
        lo_a = math.radians(min(a0_deg, a1_deg)) - (hfov / 2 if min(a0_deg, a1_deg) <= chain_lo else 0.0)
        hi_a = math.radians(max(a0_deg, a1_deg)) + (hfov / 2 if max(a0_deg, a1_deg) >= chain_hi else 0.0)
        near = capped_range_m(uz, pitch + vfov / 2, far_m)
        far = capped_range_m(uz, pitch - vfov / 2, 1.05 * far_m)
        v, f = annular_sector((ux, uy), near, max(far, near + 1e-3), lo_a, hi_a, z_m=z_m)
        verts.append(v)
        faces.append(f + nv)
        nv += len(v)
        r_mid = capped_range_m(uz, pitch, float(ring.get("range_m", far_m)))
        arcs.append(polyline_segments(arc_points((ux, uy), r_mid, math.radians(a0_deg), math.radians(a1_deg),
                                                 z_m=arc_z_m)))
    mesh = (np.vstack(verts), np.vstack(faces).astype(np.uint32)) if verts else None
    return mesh, arcs


# ------------------------------------------------------------------------------ footprints on the map
def footprint_band_m(h_m: float, pitch_rad: float, vfov_rad: float, cap_m: float) -> tuple[float, float, bool]:
    """Near and far ground range of the band an image at ``pitch_rad`` (positive down) with the
    vertical FOV ``vfov_rad`` shows from height ``h_m``: the ground hits of its bottom and top
    edges' centres (:func:`ground_range_m` at pitch + V/2 and pitch - V/2), the planner's band.

    Returns:
        ``(near_m, far_m, capped)``: both at most ``cap_m``; ``capped`` when the far edge was cut
        there (the top edge at or above the horizon, or beyond ``cap_m``).
    """
    near = capped_range_m(h_m, pitch_rad + vfov_rad / 2, cap_m)
    far_true = ground_range_m(h_m, pitch_rad - vfov_rad / 2)
    far = min(far_true, cap_m)
    return near, max(far, near), far_true > cap_m


def sector_outline_xy(center_xy: Sequence[float], r0_m: float, r1_m: float, a0_rad: float, a1_rad: float, *,
                      step_rad: float = math.radians(1.0)) -> FloatArray:
    """(n, 2) outline of the annular sector r0..r1, a0..a1 (CCW from +x) around ``center_xy``:
    the outer arc from a0 to a1, then the inner arc back (not closed: the last point is not the
    first).  The same sector :func:`annular_sector` meshes."""
    n = max(1, math.ceil(abs(a1_rad - a0_rad) / step_rad))
    ang = np.linspace(a0_rad, a1_rad, n + 1)
    outer = np.column_stack([center_xy[0] + r1_m * np.cos(ang), center_xy[1] + r1_m * np.sin(ang)])
    inner = np.column_stack([center_xy[0] + r0_m * np.cos(ang), center_xy[1] + r0_m * np.sin(ang)])[::-1]
    return np.vstack([outer, inner])

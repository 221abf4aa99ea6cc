"""Frames and rotations: local level frame L (ENU), body B and camera C (forward-left-up).

Conventions (see README "Frames"):

* L is east-north-up with its origin at the take-off point and the water at z = 0.
  Yaw is counter-clockwise from +x seen from above ("positive to the left").
* B and C are forward-left-up.  The camera's x axis is the optical axis.
* A positive rotation about +y (left) tilts the nose down, so pitch is positive **down**
  for the UAV as well as for the pod, and yaw is positive **left**.
* ``R_L_B`` maps body vectors into L (the paper's R_B^I); ``R_B_C`` maps camera vectors
  into B (the paper's R_C^B).

Radians everywhere in this module.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

Vec3 = NDArray[np.float64]
Mat3 = NDArray[np.float64]


def rot_x(angle_rad: float) -> Mat3:
    """Rotation about +x by ``angle_rad`` (right-handed)."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(angle_rad: float) -> Mat3:
    """Rotation about +y by ``angle_rad``; in FLU a positive angle tilts +x downward."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(angle_rad: float) -> Mat3:
    """Rotation about +z by ``angle_rad`` (counter-clockwise seen from above)."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def R_L_B(roll_rad: float, pitch_down_rad: float, yaw_left_rad: float) -> Mat3:
    """Body (FLU) to local (ENU) rotation from UAV attitude, Z-Y-X order.

    ``R_L_B = Rz(yaw) @ Ry(pitch) @ Rx(roll)``; pitch positive nose-down (positive rotation
    about body +y in FLU), yaw counter-clockwise from east.  Written out (a test holds it to
    the product): every frame needs it several times, and three small matrix products cost
    more in numpy's call overhead than in arithmetic.
    """
    a = R_L_B_entries(roll_rad, pitch_down_rad, yaw_left_rad)
    return np.array([a[0:3], a[3:6], a[6:9]])


def R_L_B_entries(roll_rad: float, pitch_down_rad: float, yaw_left_rad: float) -> tuple[float, ...]:
    """:func:`R_L_B`'s nine entries, row by row, as floats (for arithmetic written out)."""
    cr, sr = math.cos(roll_rad), math.sin(roll_rad)
    cp, sp = math.cos(pitch_down_rad), math.sin(pitch_down_rad)
    cy, sy = math.cos(yaw_left_rad), math.sin(yaw_left_rad)
    return (cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr,
            sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr,
            -sp, cp * sr, cp * cr)


def R_B_C(pod_pitch_down_rad: float, pod_yaw_left_rad: float) -> Mat3:
    """Camera to body rotation from the pod angles: ``R_B_C = Rz(yaw) @ Ry(pitch)`` (written
    out, as :func:`R_L_B`)."""
    cp, sp = math.cos(pod_pitch_down_rad), math.sin(pod_pitch_down_rad)
    cy, sy = math.cos(pod_yaw_left_rad), math.sin(pod_yaw_left_rad)
    return np.array([[cy * cp, -sy, cy * sp], [sy * cp, cy, sy * sp], [-sp, 0.0, cp]])


def R_L_C(
    pod_pitch_down_rad: float,
    pod_yaw_left_rad: float,
    roll_rad: float = 0.0,
    pitch_down_rad: float = 0.0,
    yaw_left_rad: float = 0.0,
) -> Mat3:
    """Camera to local rotation ``R_L_B @ R_B_C`` (the paper's R_B^I R_C^B), the product written
    out on floats (every frame needs it; a test holds it to the product)."""
    a00, a01, a02, a10, a11, a12, a20, a21, a22 = R_L_B_entries(roll_rad, pitch_down_rad, yaw_left_rad)
    gp, hp = math.cos(pod_pitch_down_rad), math.sin(pod_pitch_down_rad)
    gy, hy = math.cos(pod_yaw_left_rad), math.sin(pod_yaw_left_rad)
    b00, b01, b02 = gy * gp, -hy, gy * hp  # R_B_C
    b10, b11, b12 = hy * gp, gy, hy * hp
    b20, b22 = -hp, gp
    return np.array([
        [a00 * b00 + a01 * b10 + a02 * b20, a00 * b01 + a01 * b11, a00 * b02 + a01 * b12 + a02 * b22],
        [a10 * b00 + a11 * b10 + a12 * b20, a10 * b01 + a11 * b11, a10 * b02 + a11 * b12 + a12 * b22],
        [a20 * b00 + a21 * b10 + a22 * b20, a20 * b01 + a21 * b11, a20 * b02 + a21 * b12 + a22 * b22],
    ])


def wrap_angle_rad(angle_rad: float | NDArray[np.float64]) -> float | NDArray[np.float64]:
    """Wrap an angle (or array of angles) to [-pi, pi).

    The one wrapping function of the project: angle residuals in the estimator and its gate
    and bearing arithmetic in the planner all use it.
    """
    if isinstance(angle_rad, np.ndarray):
        out = (angle_rad + math.pi) % (2.0 * math.pi) - math.pi
        return np.where(out >= math.pi, out - 2.0 * math.pi, out)
    w = (float(angle_rad) + math.pi) % (2.0 * math.pi) - math.pi
    return w - 2.0 * math.pi if w >= math.pi else w


def wrap_angle_deg(angle_deg: float | NDArray[np.float64]) -> float | NDArray[np.float64]:
    """Wrap an angle in degrees to [-180, 180) (edges only: files, API, UI)."""
    if isinstance(angle_deg, np.ndarray):
        out = (angle_deg + 180.0) % 360.0 - 180.0
        return np.where(out >= 180.0, out - 360.0, out)
    w = (float(angle_deg) + 180.0) % 360.0 - 180.0
    return w - 360.0 if w >= 180.0 else w


def degrees_exact(angle_rad: float) -> float:
    """The degrees of ``angle_rad`` for a file (edges only), chosen so that ``math.radians`` of
    them gives ``angle_rad`` back exactly: a value read from a file, written and read again is
    the same angle.  The shortest such decimal (at most 15 significant digits) where there is
    one (``12.3`` rather than ``12.300000000000002``), else the float next to ``math.degrees``
    that maps back, else ``math.degrees`` itself."""
    deg = math.degrees(angle_rad)
    if not math.isfinite(deg):
        return deg
    for digits in range(1, 16):
        cand = float(f"{deg:.{digits}g}")
        if math.radians(cand) == angle_rad:
            return cand
    if math.radians(deg) == angle_rad:
        return deg
    up = down = deg
    for _ in range(4):
        up, down = math.nextafter(up, math.inf), math.nextafter(down, -math.inf)
        for cand in (up, down):
            if math.radians(cand) == angle_rad:
                return cand
    return deg

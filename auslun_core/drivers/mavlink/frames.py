"""MAVLink's NED/FRD frames and gimbal signs <-> our ENU/FLU frames and pod angles: the only
place these conversions live.  x_E = y_NED, y_N = x_NED, z_U = -z_D, yaw_ENU = pi/2 - yaw_NED;
MAVLink gimbal pitch is positive up and yaw positive right, the negatives of our pod angles."""

from __future__ import annotations

import bisect
import math
from typing import Any

import numpy as np

from auslun_core.frames import R_L_B, rot_x, rot_y, rot_z, wrap_angle_rad
from auslun_core.types import FloatArray


def pod_to_mavlink_angles(pitch_down_rad: float, yaw_left_rad: float) -> tuple[float, float]:
    """Our pod angles (pitch down, yaw left positive) -> MAVLink gimbal (pitch up, yaw right positive)."""
    return -pitch_down_rad, -yaw_left_rad


def mavlink_to_pod_angles(pitch_up_rad: float, yaw_right_rad: float) -> tuple[float, float]:
    """MAVLink gimbal (pitch up, yaw right positive) -> our pod angles (pitch down, yaw left positive)."""
    return -pitch_up_rad, -yaw_right_rad


def ned_to_enu_position(x_n: float, y_e: float, z_d: float) -> FloatArray:
    """Local NED position -> local ENU (x east, y north, z up)."""
    return np.array([y_e, x_n, -z_d], dtype=float)


def enu_to_ned_position(p: FloatArray) -> tuple[float, float, float]:
    """Local ENU position -> (x north, y east, z down)."""
    return float(p[1]), float(p[0]), -float(p[2])


def ned_to_enu_attitude(roll: float, pitch_up: float, yaw_ned: float) -> tuple[float, float, float]:
    """FRD-in-NED Euler (Z-Y-X) -> FLU-in-ENU (roll, pitch down, yaw counter-clockwise from east)."""
    return roll, -pitch_up, float(wrap_angle_rad(math.pi / 2 - yaw_ned))


def enu_to_ned_attitude(roll: float, pitch_down: float, yaw_enu: float) -> tuple[float, float, float]:
    """Inverse of :func:`ned_to_enu_attitude`."""
    return roll, -pitch_down, float(wrap_angle_rad(math.pi / 2 - yaw_enu))


def ned_to_enu_heading(yaw_ned: float) -> float:
    return float(wrap_angle_rad(math.pi / 2 - yaw_ned))


def enu_to_ned_heading(yaw_enu: float) -> float:
    return float(wrap_angle_rad(math.pi / 2 - yaw_enu))


def quat_to_euler(q: Any) -> tuple[float, float, float]:
    """(w, x, y, z) -> Z-Y-X Euler (roll, pitch, yaw), R = Rz(yaw) Ry(pitch) Rx(roll)."""
    w, x, y, z = (float(v) for v in q)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if not n > 0:
        raise ValueError("zero quaternion")
    w, x, y, z = w / n, x / n, y / n, z / n
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(min(max(2 * (w * y - z * x), -1.0), 1.0))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


def euler_to_quat(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """Z-Y-X Euler -> (w, x, y, z)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


def _euler_of(R: FloatArray) -> tuple[float, float, float]:
    """Z-Y-X Euler (roll, pitch, yaw) of a rotation matrix."""
    pitch = math.asin(min(max(-float(R[2, 0]), -1.0), 1.0))
    return math.atan2(float(R[2, 1]), float(R[2, 2])), pitch, math.atan2(float(R[1, 0]), float(R[0, 0]))


def gimbal_status_to_pod(q: Any, yaw_in_earth_frame: bool,
                         uav_attitude_enu: tuple[float, float, float]) -> tuple[float, float]:
    """GIMBAL_DEVICE_ATTITUDE_STATUS quaternion -> body-relative (pitch down, yaw left) pod angles.

    The quaternion's roll and pitch are relative to the horizon; its yaw is relative to the
    vehicle heading (or to north when ``yaw_in_earth_frame``).
    """
    roll_c, pitch_up, yaw_right = quat_to_euler(q)
    pitch_d, yaw_l = mavlink_to_pod_angles(pitch_up, yaw_right)
    roll, pitch_b, yaw_b = uav_attitude_enu
    yaw_L = math.pi / 2 + yaw_l if yaw_in_earth_frame else yaw_b + yaw_l
    R_L_C = rot_z(yaw_L) @ rot_y(pitch_d) @ rot_x(roll_c)
    x_B = R_L_B(roll, pitch_b, yaw_b).T @ R_L_C[:, 0]
    return math.atan2(-float(x_B[2]), math.hypot(float(x_B[0]), float(x_B[1]))), math.atan2(float(x_B[1]),
                                                                                              float(x_B[0]))


def pod_to_gimbal_status(pitch_down: float, yaw_left: float,
                         uav_attitude_enu: tuple[float, float, float]) -> tuple[float, float, float, float]:
    """Body-relative pod angles -> the GIMBAL_DEVICE_ATTITUDE_STATUS quaternion (yaw in vehicle frame).

    The inverse of :func:`gimbal_status_to_pod` (the vehicle side of the link uses it).
    """
    roll, pitch_b, yaw_b = uav_attitude_enu
    R_L_C = R_L_B(roll, pitch_b, yaw_b) @ rot_z(yaw_left) @ rot_y(pitch_down)
    roll_c, pitch_d, yaw_L = _euler_of(R_L_C)
    pitch_up, yaw_right = pod_to_mavlink_angles(pitch_d, float(wrap_angle_rad(yaw_L - yaw_b)))
    return euler_to_quat(roll_c, pitch_up, yaw_right)


def interpolate_samples(samples: list[tuple[float, float]], t_s: float, *, wrap: bool = False) -> float:
    """Linear interpolation in time-ordered (t, value) samples, held at the ends; ``wrap``:
    angles, interpolated along the shorter way round."""
    if t_s <= samples[0][0]:
        return samples[0][1]
    if t_s >= samples[-1][0]:
        return samples[-1][1]
    i = bisect.bisect_right([t for t, _ in samples], t_s)
    (t0, v0), (t1, v1) = samples[i - 1], samples[i]
    f = (t_s - t0) / (t1 - t0) if t1 > t0 else 1.0
    dv = float(wrap_angle_rad(v1 - v0)) if wrap else v1 - v0
    v = v0 + f * dv
    return float(wrap_angle_rad(v)) if wrap else v

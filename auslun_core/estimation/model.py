"""Bearing-range measurement model of a vessel seen from the pod (eqs. measurements,
measurement_function, camera_coordinate) and the constant-velocity transition model
(eqs. state_vector, process_model).

State ``x = [x, y, z, vx, vy, vz]`` in the local ENU frame (m, m/s).  Measurement
``z = [rho, alpha, epsilon, h]``: range (m), camera azimuth (rad, positive left), camera
elevation (rad, positive down), and the UAV's height above the vessel (m), which under the
planar-water assumption is the hover altitude h_u (the water-plane constraint z ~ 0):

    p_C = R_L_C^T (x[:3] - p_u)                         (eq. camera_coordinate)
    h(x) = [|p_C|, atan2(y_c, x_c), -atan2(z_c, x_c), p_u,z - x[2]]   (eq. measurement_function)
    R = diag(sigma_rho^2 [+ q^2 / 12], sigma_alpha^2, sigma_epsilon^2, sigma_h^2)

The bearing-only measurement is rows 1..3 of the same model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from auslun_core import params
from auslun_core.frames import wrap_angle_rad
from auslun_core.types import FloatArray

#: Which rows of the full measurement a measurement kind uses.
FULL = (0, 1, 2, 3)
BEARING_ONLY = (1, 2, 3)
RANGE_ONLY = (0, 3)


@dataclass(frozen=True)
class NoiseParams:
    """Measurement and process noise (paper's parameter table, :mod:`auslun_core.params`).

    Attributes:
        range_sigma_m: sigma_rho of a range measurement.
        azimuth_sigma_rad, elevation_sigma_rad: sigma_alpha, sigma_epsilon.
        altitude_sigma_m: sigma_h of the water-plane pseudo-measurement.
        accel_sigma_m_s2: sigma_a of the discrete white-noise acceleration.
        datalink_quantum_m: q_rho_v, quantization step of the datalink range.
    """

    range_sigma_m: float = params.RANGE_SIGMA_M
    azimuth_sigma_rad: float = params.AZIMUTH_SIGMA_RAD
    elevation_sigma_rad: float = params.ELEVATION_SIGMA_RAD
    altitude_sigma_m: float = params.ALTITUDE_SIGMA_M
    accel_sigma_m_s2: float = params.ACCEL_SIGMA_M_S2
    datalink_quantum_m: float = params.DATALINK_QUANTIZATION_M

    def __post_init__(self) -> None:
        for name in ("range_sigma_m", "azimuth_sigma_rad", "elevation_sigma_rad", "altitude_sigma_m",
                     "accel_sigma_m_s2"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name}: must be a finite number > 0, got {v!r}")
        if not (math.isfinite(self.datalink_quantum_m) and self.datalink_quantum_m >= 0):
            raise ValueError(f"datalink_quantum_m: must be >= 0, got {self.datalink_quantum_m!r}")

    def range_variance_m2(self, quantized: bool) -> float:
        """sigma_rho^2, plus the uniform quantization variance q^2 / 12 for a quantized range."""
        v = self.range_sigma_m**2
        return v + self.datalink_quantum_m**2 / 12.0 if quantized else v

    def R(self, quantized: bool) -> FloatArray:
        return np.diag([self.range_variance_m2(quantized), self.azimuth_sigma_rad**2,
                        self.elevation_sigma_rad**2, self.altitude_sigma_m**2])


def transition(dt_s: float) -> FloatArray:
    """Constant-velocity transition F_k (eq. process_model)."""
    F = np.eye(6)
    F[0, 3] = F[1, 4] = F[2, 5] = dt_s
    return F


def process_noise(dt_s: float, accel_sigma_m_s2: float) -> FloatArray:
    """Discrete white-noise acceleration Q, state ordered [x, y, z, vx, vy, vz]:
    sigma_a^2 G G^T per axis with G = [dt^2 / 2, dt].

    This is filterpy's ``Q_discrete_white_noise(dim=2, dt, var, block_size=3,
    order_by_dim=False)`` (a test asserts they agree) in closed form: importing filterpy pulls
    in scipy.stats, half a second that every simulated mission process would pay.
    """
    q = accel_sigma_m_s2**2
    return _per_axis(q * dt_s**4 / 4.0, q * dt_s**3 / 2.0, q * dt_s**2)


def _per_axis(pp: float, pv: float, vv: float) -> FloatArray:
    """The 6 x 6 Q of three independent axes, each [[pp, pv], [pv, vv]] (position, velocity)."""
    Q = np.zeros((6, 6))
    for k in range(3):
        Q[k, k], Q[k, k + 3], Q[k + 3, k], Q[k + 3, k + 3] = pp, pv, pv, vv
    return Q


def process_noise_continuous(dt_s: float, accel_psd_m2_s3: float) -> FloatArray:
    """Continuous white-noise acceleration Q over ``dt_s``, state ordered as
    :func:`process_noise`: q [[dt^3/3, dt^2/2], [dt^2/2, dt]] per axis, with q the
    acceleration's power spectral density (m^2/s^3).  Unlike the discrete model, whose
    velocity variance grows by sigma_a^2 dt per second of steps dt, this one grows by q per
    second whatever the steps: the model of a track predicted at varying intervals (filterpy's
    ``Q_continuous_white_noise(dim=2, dt, spectral_density, block_size=3,
    order_by_dim=False)``; a test asserts they agree)."""
    q = accel_psd_m2_s3
    return _per_axis(q * dt_s**3 / 3.0, q * dt_s**2 / 2.0, q * dt_s)


def measure(x: FloatArray, p_u: FloatArray, R_L_C: FloatArray) -> FloatArray:
    """h(x): [rho, alpha, epsilon, h] of state ``x`` seen from the camera at ``p_u``."""
    pc = R_L_C.T @ (x[:3] - p_u)
    xc, yc, zc = float(pc[0]), float(pc[1]), float(pc[2])
    return np.array([math.sqrt(xc * xc + yc * yc + zc * zc), math.atan2(yc, xc), -math.atan2(zc, xc),
                     float(p_u[2]) - float(x[2])])


def jacobian(x: FloatArray, p_u: FloatArray, R_L_C: FloatArray) -> FloatArray:
    """Analytic H = dh/dx (4 x 6) at ``x``."""
    pc = R_L_C.T @ (x[:3] - p_u)
    xc, yc, zc = float(pc[0]), float(pc[1]), float(pc[2])
    rho = math.sqrt(xc * xc + yc * yc + zc * zc)
    dxy = xc * xc + yc * yc
    dxz = xc * xc + zc * zc
    J_C = np.array([
        [xc / rho, yc / rho, zc / rho],
        [-yc / dxy, xc / dxy, 0.0],
        [zc / dxz, 0.0, -xc / dxz],
    ])
    H = np.zeros((4, 6))
    H[:3, :3] = J_C @ R_L_C.T
    H[3, 2] = -1.0
    return H


def measure_and_jacobian(x: FloatArray, p_u: FloatArray, R_L_C: FloatArray) -> tuple[FloatArray, FloatArray]:
    """h(x) and the position block of H (4 x 3) in one pass (the velocity block is zero).

    Written on plain floats: at 3 x 3 numpy's per-call overhead costs more than the
    arithmetic (a test holds it to :func:`measure` and :func:`jacobian`)."""
    (a0, a1, a2), (b0, b1, b2), (c0, c1, c2) = R_L_C.tolist()
    px, py, pz = p_u.tolist()
    x0, x1, x2 = x[:3].tolist()
    dx, dy, dz = x0 - px, x1 - py, x2 - pz
    # p_C = R_L_C^T (x - p_u)
    xc = a0 * dx + b0 * dy + c0 * dz
    yc = a1 * dx + b1 * dy + c1 * dz
    zc = a2 * dx + b2 * dy + c2 * dz
    dxy = xc * xc + yc * yc
    dxz = xc * xc + zc * zc
    rho = math.sqrt(dxy + zc * zc)
    hz = np.array([rho, math.atan2(yc, xc), -math.atan2(zc, xc), pz - x2])
    # rows of J_C (d[rho, alpha, epsilon]/d p_C) times R_L_C^T
    u0, u1, u2 = xc / rho, yc / rho, zc / rho
    v0, v1 = -yc / dxy, xc / dxy
    w0, w2 = zc / dxz, -xc / dxz
    Hp = np.array([
        [u0 * a0 + u1 * a1 + u2 * a2, u0 * b0 + u1 * b1 + u2 * b2, u0 * c0 + u1 * c1 + u2 * c2],
        [v0 * a0 + v1 * a1, v0 * b0 + v1 * b1, v0 * c0 + v1 * c1],
        [w0 * a0 + w2 * a2, w0 * b0 + w2 * b2, w0 * c0 + w2 * c2],
        [0.0, 0.0, -1.0],
    ])
    return hz, Hp


def measure_and_jacobian_many(positions_m: FloatArray, p_u: FloatArray,
                              R_L_C: FloatArray) -> tuple[FloatArray, FloatArray]:
    """:func:`measure_and_jacobian` of n positions at once (n x 3): h (n x 4) and the position
    blocks of H (n x 4 x 3), in a fixed number of numpy calls whatever n (the models of an IMM).
    H's rows are those of J_C R_L_C^T written out on the columns c_j of R_L_C: the range row is
    the line of sight's unit vector in L, the azimuth row (-y c_0 + x c_1) / (x^2 + y^2) and the
    elevation row (z c_0 - x c_2) / (x^2 + z^2), with (x, y, z) = p_C."""
    pos = np.asarray(positions_m, dtype=float)
    d = pos - p_u
    pc = d @ R_L_C  # row i: R_L_C^T (p_i - p_u)
    xc, yc, zc = pc[:, 0:1], pc[:, 1:2], pc[:, 2:3]  # n x 1 each
    dxy = xc * xc + yc * yc
    dxz = xc * xc + zc * zc
    rho = np.sqrt(dxy + zc * zc)
    c0, c1, c2 = R_L_C[:, 0], R_L_C[:, 1], R_L_C[:, 2]
    n = len(pos)
    hz = np.empty((n, 4))
    hz[:, 0:1] = rho
    hz[:, 1:2] = np.arctan2(yc, xc)
    hz[:, 2:3] = -np.arctan2(zc, xc)
    hz[:, 3] = float(p_u[2]) - pos[:, 2]
    Hp = np.empty((n, 4, 3))
    Hp[:, 0] = d / rho
    Hp[:, 1] = (xc * c1 - yc * c0) / dxy
    Hp[:, 2] = (zc * c0 - xc * c2) / dxz
    Hp[:, 3] = (0.0, 0.0, -1.0)
    return hz, Hp


def residual_many(z: FloatArray, hz: FloatArray, rows: tuple[int, ...]) -> FloatArray:
    """:func:`residual` of n predictions (rows of ``hz``) against one ``z``."""
    y = z[None, :] - hz
    angles = _ANGLES.get(rows)
    if angles is None:
        angles = _angle_positions(rows)
    if angles:  # the angle columns in one call (they are adjacent in every measurement kind)
        cols = slice(angles[0], angles[-1] + 1) if angles[-1] - angles[0] == len(angles) - 1 else list(angles)
        y[:, cols] = wrap_angle_rad(y[:, cols])
    return y


def _angle_positions(rows: tuple[int, ...]) -> tuple[int, ...]:
    return tuple(k for k, r in enumerate(rows) if r in (1, 2))


#: where the angles (alpha, epsilon) sit in each measurement kind's residual
_ANGLES: dict[tuple[int, ...], tuple[int, ...]] = {
    rows: _angle_positions(rows) for rows in (FULL, BEARING_ONLY, RANGE_ONLY)}


def residual(z: FloatArray, hz: FloatArray, rows: tuple[int, ...]) -> FloatArray:
    """z - h(x) on ``rows``, angle components wrapped (the one wrap of the project)."""
    y = z - hz
    angles = _ANGLES.get(rows)
    for k in _angle_positions(rows) if angles is None else angles:
        y[k] = wrap_angle_rad(float(y[k]))
    return y


def bearing_range_to_local(rho_m: float, alpha_rad: float, epsilon_rad: float, p_u: FloatArray,
                           R_L_C: FloatArray) -> FloatArray:
    """Direct conversion, eqs. target_camera_position and target_inertial_position."""
    ta, te = math.tan(alpha_rad), math.tan(epsilon_rad)
    pc = np.array([1.0, ta, -te]) * (rho_m / math.sqrt(1.0 + ta * ta + te * te))
    return np.asarray(p_u, dtype=float) + R_L_C @ pc


def conversion_jacobian(rho_m: float, alpha_rad: float, epsilon_rad: float, R_L_C: FloatArray) -> FloatArray:
    """d(local position)/d(rho, alpha, epsilon) of :func:`bearing_range_to_local` (3 x 3)."""
    ca, sa = math.cos(alpha_rad), math.sin(alpha_rad)
    ce, se = math.cos(epsilon_rad), math.sin(epsilon_rad)
    # p_C = rho * u with u = [1, tan a, -tan e] / n ; differentiate numerically-stably via
    # the spherical form: direction d = [1, tan a, -tan e] / sqrt(1 + tan^2 a + tan^2 e)
    ta, te = sa / ca, se / ce
    n = math.sqrt(1.0 + ta * ta + te * te)
    d = np.array([1.0, ta, -te]) / n
    dta, dte = 1.0 / (ca * ca), 1.0 / (ce * ce)
    # d/dta of [1, ta, -te]/n
    dd_dta = (np.array([0.0, 1.0, 0.0]) - d * (ta / n)) / n
    dd_dte = (np.array([0.0, 0.0, -1.0]) - d * (te / n)) / n
    J_C = np.column_stack([d, rho_m * dd_dta * dta, rho_m * dd_dte * dte])
    return R_L_C @ J_C


_SQRT2 = math.sqrt(2.0)
_INV_SQRT_2PI = 1.0 / math.sqrt(2.0 * math.pi)


def quantized_range_equivalent(predicted_m: float, predicted_var_m2: float, reading_m: float, quantum_m: float,
                               sensor_var_m2: float) -> tuple[float, float] | None:
    """A quantized range as the linear-Gaussian measurement that moves the filter as the bin does.

    The reading says that the noisy range w = rho + n (n: the sensor's own noise) lies in
    [reading - q/2, reading + q/2].  With the prediction w ~ N(m, S), S = H P H^T + sigma_rho^2,
    the posterior of w is that normal truncated to the bin (mean mu, variance v).  The
    equivalent measurement of w, z_eq with variance R_w, gives the same posterior moments:

        R_w = S v / (S - v),     z_eq = m + (mu - m) (S + R_w) / S,

    and is fused as a range of variance sigma_rho^2 + R_w.  When the prediction is much wider
    than the bin this is the usual model, the reading with variance q^2 / 12 (plus the
    sensor's); when it is narrower, a reading that stays in the same bin tells little (R_w
    grows) and a change of bin tells much: readings repeated while the range barely moves are
    not counted as independent evidence.  None: the bin adds nothing (or the prediction
    lies so far out of it that the moments are numerically meaningless; the gate handles
    those).

    Args:
        predicted_m, predicted_var_m2: m and H P H^T (m, m^2), without the sensor's noise.
        reading_m: the quantized reading (the bin's centre), m.
        quantum_m: q, the bin width, m.
        sensor_var_m2: sigma_rho^2 of the range before quantization, m^2.
    """
    S = predicted_var_m2 + sensor_var_m2
    if not (S > 0 and quantum_m > 0):
        return None
    s = math.sqrt(S)
    a = (reading_m - 0.5 * quantum_m - predicted_m) / s
    b = (reading_m + 0.5 * quantum_m - predicted_m) / s
    Z = 0.5 * (math.erf(b / _SQRT2) - math.erf(a / _SQRT2))
    if Z < 1e-9:
        return None
    pa = _INV_SQRT_2PI * math.exp(-0.5 * a * a)
    pb = _INV_SQRT_2PI * math.exp(-0.5 * b * b)
    shift = (pa - pb) / Z
    v = S * (1.0 + (a * pa - b * pb) / Z - shift * shift)
    if not 0.0 < v < S * (1.0 - 1e-6):
        return None
    mu = predicted_m + s * shift
    R_w = S * v / (S - v)
    return predicted_m + (mu - predicted_m) * (S + R_w) / S, sensor_var_m2 + R_w

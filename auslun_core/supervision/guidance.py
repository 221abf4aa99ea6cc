"""Target-relative USV guidance (eqs. navigation_vector, navigation_heading), and intercept.

    n_{v->t} = p_t - p_v,    psi_n = atan2(n_y, n_x)

The estimate covariances are carried along: the target and USV tracks are independent, so
cov(n) = P_t + P_v (position blocks), and the heading sigma follows by linearisation,
sigma_psi^2 = J cov(n)_xy J^T with J = [-n_y, n_x] / |n_xy|^2.

A moving target is intercepted: the USV at its cruise speed s aims at the meeting point
m = p_t + v_t tau, tau the least root >= 0 of |p_t + v_t tau - p_v| = s tau, instead of the
target's present position (a pure pursuit, which a drifting target leads ever further).
Its covariance comes from both tracks through the Jacobian of m.  Radians, metres, seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from auslun_core.types import FloatArray


@dataclass(frozen=True)
class NavigationCommand:
    """What the UAV sends to the USV, with how certain it is.

    Attributes:
        t_s: time of the estimates it was made from.
        vector_m: n_{v->t} in the local frame (m).
        heading_rad: psi_n, counter-clockwise from +x (east).
        distance_m: horizontal |n|.
        covariance_m2: 3 x 3 covariance of ``vector_m``.
        heading_sigma_rad: 1-sigma uncertainty of the heading.
    """

    t_s: float
    vector_m: FloatArray
    heading_rad: float
    distance_m: float
    covariance_m2: FloatArray
    heading_sigma_rad: float

    @property
    def distance_sigma_m(self) -> float:
        n = self.vector_m[:2]
        d = float(np.hypot(*n))
        if d == 0:
            return math.inf
        u = n / d
        return math.sqrt(max(float(u @ self.covariance_m2[:2, :2] @ u), 0.0))


def navigation_command(
    t_s: float, p_target_m: FloatArray, P_target: FloatArray, p_usv_m: FloatArray, P_usv: FloatArray
) -> NavigationCommand:
    """Build the command from the target and USV position estimates and their 3 x 3
    covariances (eqs. navigation_vector, navigation_heading)."""
    n = np.asarray(p_target_m, dtype=float)[:3] - np.asarray(p_usv_m, dtype=float)[:3]
    cov = np.asarray(P_target, dtype=float)[:3, :3] + np.asarray(P_usv, dtype=float)[:3, :3]
    heading = math.atan2(float(n[1]), float(n[0]))
    d2 = float(n[0] ** 2 + n[1] ** 2)
    if d2 > 0:
        J = np.array([-n[1], n[0]]) / d2
        sigma = math.sqrt(max(float(J @ cov[:2, :2] @ J), 0.0))
    else:
        sigma = math.pi
    return NavigationCommand(float(t_s), n, heading, math.sqrt(d2), cov, sigma)


@dataclass(frozen=True)
class Intercept:
    """Where a USV at cruise speed meets a target moving at constant velocity.

    Attributes:
        point_m: the meeting point in L (x, y; m).
        time_to_go_s: when the USV reaches it (s from now).
        covariance_m2: 2 x 2 covariance of the point (both tracks' uncertainty).
    """

    point_m: FloatArray
    time_to_go_s: float
    covariance_m2: FloatArray


def time_to_intercept_s(d_xy_m: FloatArray, v_target_m_s: FloatArray, cruise_speed_m_s: float) -> float:
    """The least tau >= 0 with |d + v tau| = s tau (d: target minus USV, horizontal): the root
    of (v.v - s^2) tau^2 + 2 (d.v) tau + d.d = 0.  A target at least as fast as the USV and
    running away has none: then the time to its present position, d / s (a pursuit)."""
    d = np.asarray(d_xy_m, dtype=float)[:2]
    v = np.asarray(v_target_m_s, dtype=float)[:2]
    s = float(cruise_speed_m_s)
    a = float(v @ v) - s * s
    b = 2.0 * float(d @ v)
    c = float(d @ d)
    if c == 0.0:
        return 0.0
    if abs(a) < 1e-12:  # as fast as the USV: linear
        return c / -b if b < 0 else math.sqrt(c) / s
    disc = b * b - 4.0 * a * c
    if disc < 0:
        return math.sqrt(c) / s
    r = math.sqrt(disc)
    roots = [t for t in ((-b - r) / (2.0 * a), (-b + r) / (2.0 * a)) if t >= 0]
    return min(roots) if roots else math.sqrt(c) / s


def _intercept_jacobian(x_target: FloatArray, x_usv: FloatArray,
                        cruise_speed_m_s: float) -> tuple[FloatArray, float, FloatArray]:
    """The meeting point, its time to go and its Jacobian (2 x 6) over
    u = [target x, y, vx, vy, USV x, y], by implicit differentiation of
    F = |d + v tau|^2 - s^2 tau^2 = 0 (d = p_t - p_v): dtau/dx = -(dF/dx) / (dF/dtau), with
    dF/dtau = 2 (r.v - s^2 tau), dF/dd = 2 r, dF/dv = 2 r tau (r = d + v tau = m - p_v).  Where
    the root degenerates (a pursuit, tau = |d| / s), by central differences."""
    xt = np.asarray(x_target, dtype=float)
    xu = np.asarray(x_usv, dtype=float)
    d = np.array([xt[0] - xu[0], xt[1] - xu[1]])
    v = np.array([xt[3], xt[4]])
    s = float(cruise_speed_m_s)
    tau = time_to_intercept_s(d, v, s)
    m = xt[:2] + v * tau
    r = d + v * tau
    dF_dtau = 2.0 * (float(r @ v) - s * s * tau)
    solved = abs(float(np.hypot(*r)) - s * tau) <= 1e-6 * max(1.0, s * tau)
    if not solved or abs(dF_dtau) < 1e-9:
        return m, tau, _numeric_jacobian(xt, xu, s)
    g_d = -2.0 * r / dF_dtau  # dtau/dd
    g_v = -2.0 * r * tau / dF_dtau  # dtau/dv
    J = np.empty((2, 6))
    J[:, 0:2] = np.eye(2) + np.outer(v, g_d)
    J[:, 2:4] = tau * np.eye(2) + np.outer(v, g_v)
    J[:, 4:6] = -np.outer(v, g_d)
    return m, tau, J


def _numeric_jacobian(xt: FloatArray, xu: FloatArray, s: float) -> FloatArray:
    def point(u: FloatArray) -> FloatArray:
        tau = time_to_intercept_s(u[0:2] - u[4:6], u[2:4], s)
        return u[0:2] + u[2:4] * tau

    u0 = np.array([xt[0], xt[1], xt[3], xt[4], xu[0], xu[1]])
    J = np.zeros((2, 6))
    for k, h in enumerate((0.5, 0.5, 0.01, 0.01, 0.5, 0.5)):
        e = np.zeros(6)
        e[k] = h
        J[:, k] = (point(u0 + e) - point(u0 - e)) / (2.0 * h)
    return J


def _propagate(J: FloatArray, P_target: FloatArray, P_usv: FloatArray) -> FloatArray:
    """J cov(u) J^T for u = [target x, y, vx, vy, USV x, y], the two tracks independent."""
    Pt = np.asarray(P_target, dtype=float)
    Pu = np.asarray(P_usv, dtype=float)
    idx = [0, 1, 3, 4]
    cov = J[:, :4] @ Pt[np.ix_(idx, idx)] @ J[:, :4].T + J[:, 4:] @ Pu[:2, :2] @ J[:, 4:].T
    return np.asarray(0.5 * (cov + cov.T), dtype=float)


def intercept(x_target: FloatArray, P_target: FloatArray, x_usv: FloatArray, P_usv: FloatArray,
              cruise_speed_m_s: float) -> Intercept:
    """The meeting point of :func:`time_to_intercept_s` for the target's state
    [x, y, z, vx, vy, vz] and the USV's position, with its covariance by linearisation over
    the target's position and velocity and the USV's position (the tracks independent)."""
    m, tau, J = _intercept_jacobian(x_target, x_usv, cruise_speed_m_s)
    return Intercept(m, tau, _propagate(J, P_target, P_usv))


def intercept_command(t_s: float, x_target: FloatArray, P_target: FloatArray, x_usv: FloatArray,
                      P_usv: FloatArray, cruise_speed_m_s: float) -> tuple[NavigationCommand, Intercept]:
    """The navigation command toward the meeting point (eqs. navigation_vector,
    navigation_heading with the meeting point for p_t) and the intercept.  The vector is
    n = m - p_v; its covariance is propagated through the same Jacobian (dn/dp_v = dm/dp_v - I),
    so that both tracks' uncertainty reaches the heading sigma.  For a stationary target m is
    the target's position and this is :func:`navigation_command`."""
    m, tau, J = _intercept_jacobian(x_target, x_usv, cruise_speed_m_s)
    Jn = J.copy()
    Jn[:, 4:] -= np.eye(2)
    cov_xy = _propagate(Jn, P_target, P_usv)
    xt = np.asarray(x_target, dtype=float)
    xu = np.asarray(x_usv, dtype=float)
    n = np.array([m[0] - xu[0], m[1] - xu[1], xt[2] - xu[2]])
    cov = np.zeros((3, 3))
    cov[:2, :2] = cov_xy
    cov[2, 2] = float(np.asarray(P_target)[2, 2] + np.asarray(P_usv)[2, 2])
    heading = math.atan2(float(n[1]), float(n[0]))
    d2 = float(n[0] ** 2 + n[1] ** 2)
    if d2 > 0:
        Jh = np.array([-n[1], n[0]]) / d2
        sigma = math.sqrt(max(float(Jh @ cov_xy @ Jh), 0.0))
    else:
        sigma = math.pi
    nav = NavigationCommand(float(t_s), n, heading, math.sqrt(d2), cov, sigma)
    return nav, Intercept(m, tau, _propagate(J, P_target, P_usv))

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


def _tau(dx: float, dy: float, vx: float, vy: float, s: float) -> float:
    """:func:`time_to_intercept_s` on plain floats."""
    a = vx * vx + vy * vy - s * s
    b = 2.0 * (dx * vx + dy * vy)
    c = dx * dx + dy * dy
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


def time_to_intercept_s(d_xy_m: FloatArray, v_target_m_s: FloatArray, cruise_speed_m_s: float) -> float:
    """The least tau >= 0 with |d + v tau| = s tau (d: target minus USV, horizontal): the root
    of (v.v - s^2) tau^2 + 2 (d.v) tau + d.d = 0.  A target at least as fast as the USV and
    running away has none: then the time to its present position, d / s (a pursuit)."""
    return _tau(float(d_xy_m[0]), float(d_xy_m[1]), float(v_target_m_s[0]), float(v_target_m_s[1]),
                float(cruise_speed_m_s))


def _intercept_jacobian(x_target: FloatArray, x_usv: FloatArray,
                        cruise_speed_m_s: float) -> tuple[FloatArray, float, FloatArray]:
    """The meeting point, its time to go and its Jacobian (2 x 6) over
    u = [target x, y, vx, vy, USV x, y], by implicit differentiation of
    F = |d + v tau|^2 - s^2 tau^2 = 0 (d = p_t - p_v): dtau/dx = -(dF/dx) / (dF/dtau), with
    dF/dtau = 2 (r.v - s^2 tau), dF/dd = 2 r, dF/dv = 2 r tau (r = d + v tau = m - p_v).  Where
    the root degenerates (a pursuit, tau = |d| / s), by central differences.  Plain floats:
    it runs every frame."""
    tx, ty, _, vx, vy = (float(v) for v in np.asarray(x_target, dtype=float)[:5])
    ux, uy = float(x_usv[0]), float(x_usv[1])
    s = float(cruise_speed_m_s)
    dx, dy = tx - ux, ty - uy
    tau = _tau(dx, dy, vx, vy, s)
    m = np.array([tx + vx * tau, ty + vy * tau])
    rx, ry = dx + vx * tau, dy + vy * tau
    dF_dtau = 2.0 * (rx * vx + ry * vy - s * s * tau)
    solved = abs(math.hypot(rx, ry) - s * tau) <= 1e-6 * max(1.0, s * tau)
    if not solved or abs(dF_dtau) < 1e-9:
        return m, tau, _numeric_jacobian(np.asarray(x_target, dtype=float), np.asarray(x_usv, dtype=float), s)
    gdx, gdy = -2.0 * rx / dF_dtau, -2.0 * ry / dF_dtau  # dtau/dd
    gvx, gvy = gdx * tau, gdy * tau  # dtau/dv
    J = np.array([
        [1.0 + vx * gdx, vx * gdy, tau + vx * gvx, vx * gvy, -vx * gdx, -vx * gdy],
        [vy * gdx, 1.0 + vy * gdy, vy * gvx, tau + vy * gvy, -vy * gdx, -vy * gdy],
    ])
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


def _blocks(P_target: FloatArray, P_usv: FloatArray) -> tuple[list[list[float]], list[list[float]]]:
    """The covariance of u's target part [x, y, vx, vy] and of its USV part [x, y], as lists."""
    Pt = np.asarray(P_target, dtype=float).tolist()
    Pu = np.asarray(P_usv, dtype=float).tolist()
    idx = (0, 1, 3, 4)
    return [[Pt[i][j] for j in idx] for i in idx], [[Pu[0][0], Pu[0][1]], [Pu[1][0], Pu[1][1]]]


def _propagate_lists(Jl: list[list[float]], C: list[list[float]], U: list[list[float]]) -> FloatArray:
    """J cov(u) J^T on plain floats (a few dozen products, every frame)."""
    out = [[0.0, 0.0], [0.0, 0.0]]
    for r in range(2):
        Jr = Jl[r]
        a_t = [Jr[0] * C[0][m] + Jr[1] * C[1][m] + Jr[2] * C[2][m] + Jr[3] * C[3][m] for m in range(4)]
        a_u0 = Jr[4] * U[0][0] + Jr[5] * U[1][0]
        a_u1 = Jr[4] * U[0][1] + Jr[5] * U[1][1]
        for c in range(2):
            Jc = Jl[c]
            out[r][c] = (a_t[0] * Jc[0] + a_t[1] * Jc[1] + a_t[2] * Jc[2] + a_t[3] * Jc[3]
                         + a_u0 * Jc[4] + a_u1 * Jc[5])
    sym = 0.5 * (out[0][1] + out[1][0])
    return np.array([[out[0][0], sym], [sym, out[1][1]]])


def _propagate(J: FloatArray, P_target: FloatArray, P_usv: FloatArray) -> FloatArray:
    """J cov(u) J^T for u = [target x, y, vx, vy, USV x, y], the two tracks independent."""
    C, U = _blocks(P_target, P_usv)
    return _propagate_lists(np.asarray(J, dtype=float).tolist(), C, U)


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
    Jl = J.tolist()
    Jnl = [row[:4] + [row[4] - (1.0 if k == 0 else 0.0), row[5] - (1.0 if k == 1 else 0.0)]
           for k, row in enumerate(Jl)]
    C, U = _blocks(P_target, P_usv)
    cov_xy = _propagate_lists(Jnl, C, U)
    xt = np.asarray(x_target, dtype=float)
    xu = np.asarray(x_usv, dtype=float)
    nx, ny = float(m[0] - xu[0]), float(m[1] - xu[1])
    n = np.array([nx, ny, float(xt[2] - xu[2])])
    cov = np.zeros((3, 3))
    cov[:2, :2] = cov_xy
    cov[2, 2] = float(np.asarray(P_target)[2, 2] + np.asarray(P_usv)[2, 2])
    heading = math.atan2(ny, nx)
    d2 = nx * nx + ny * ny
    if d2 > 0:
        jx, jy = -ny / d2, nx / d2
        var = jx * jx * cov_xy[0, 0] + 2.0 * jx * jy * cov_xy[0, 1] + jy * jy * cov_xy[1, 1]
        sigma = math.sqrt(max(float(var), 0.0))
    else:
        sigma = math.pi
    nav = NavigationCommand(float(t_s), n, heading, math.sqrt(d2), cov, sigma)
    return nav, Intercept(m, tau, _propagate_lists(Jl, C, U))

"""The 6-state constant-velocity EKF step (eqs. estimator_prediction, estimator_update).

Small-matrix algebra in closed form on the block structure (the measurement only sees the
position block), so one predict + update costs a few dozen microseconds.  The chi-square
innovation test lives here because it needs S.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from . import model

FloatArray = NDArray[np.float64]


class CVFilter:
    """State and covariance of one vessel, with predict and update.

    Attributes:
        x: [x, y, z, vx, vy, vz] (m, m/s), local ENU.
        P: 6 x 6 covariance.
        t_s: time of the state.
    """

    def __init__(self, x: FloatArray, P: FloatArray, t_s: float, accel_sigma_m_s2: float) -> None:
        self.x = np.array(x, dtype=float)
        self.P = np.array(P, dtype=float)
        self.t_s = float(t_s)
        self.q = accel_sigma_m_s2**2

    def predict(self, t_s: float) -> None:
        """Propagate to ``t_s`` with F and the discrete white-noise acceleration Q
        (eq. estimator_prediction); block form of F P F^T + Q."""
        dt = float(t_s) - self.t_s
        if dt < 0:
            raise ValueError(f"t: frames must be in time order (dt = {dt:g} s)")
        if dt == 0:
            return
        x, P = self.x, self.P
        x[:3] += dt * x[3:]
        Ppp, Ppv, Pvv = P[:3, :3], P[:3, 3:], P[3:, 3:]
        new_pv = Ppv + dt * Pvv
        new_pp = Ppp + dt * (Ppv + Ppv.T) + (dt * dt) * Pvv
        q = self.q
        d2, d3, d4 = dt * dt, dt * dt * dt, dt * dt * dt * dt
        np.fill_diagonal(new_pp, np.diagonal(new_pp) + q * d4 / 4.0)
        np.fill_diagonal(new_pv, np.diagonal(new_pv) + q * d3 / 2.0)
        P[:3, :3] = new_pp
        P[:3, 3:] = new_pv
        P[3:, :3] = new_pv.T
        np.fill_diagonal(Pvv, np.diagonal(Pvv) + q * d2)
        self.t_s = float(t_s)

    def innovation(
        self, z: FloatArray, rows: tuple[int, ...], p_u: FloatArray, R_L_C: FloatArray, R: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray, float]:
        """Residual y, S, H rows and the normalised innovation squared y^T S^-1 y."""
        hz = model.measure(self.x, p_u, R_L_C)
        H = model.jacobian(self.x, p_u, R_L_C)[list(rows)]
        y = model.residual(np.asarray(z, dtype=float)[list(rows)], hz[list(rows)], rows)
        Hp = H[:, :3]
        PHt = self.P[:, :3] @ Hp.T  # 6 x m
        S = Hp @ PHt[:3] + R[np.ix_(rows, rows)]
        nis = float(y @ np.linalg.solve(S, y))
        return y, S, PHt, nis

    def update(self, y: FloatArray, S: FloatArray, PHt: FloatArray) -> None:
        """Kalman update with a precomputed innovation (eq. estimator_update)."""
        K = np.linalg.solve(S, PHt.T).T  # P H^T S^-1, 6 x m
        self.x += K @ y
        P = self.P - K @ PHt.T
        self.P = 0.5 * (P + P.T)

    @property
    def position_sigma_m(self) -> FloatArray:
        return np.sqrt(np.maximum(np.diagonal(self.P)[:3], 0.0))


def ellipse_xy(P: FloatArray, k_sigma: float = 1.0) -> tuple[float, float, float]:
    """Horizontal uncertainty ellipse of a covariance: semi-axes (m) and the major axis'
    orientation (rad, counter-clockwise from +x)."""
    a, b, c = float(P[0, 0]), float(P[0, 1]), float(P[1, 1])
    tr, det = a + c, a * c - b * b
    disc = math.sqrt(max(tr * tr / 4.0 - det, 0.0))
    l1, l2 = tr / 2.0 + disc, max(tr / 2.0 - disc, 0.0)
    angle = 0.5 * math.atan2(2.0 * b, a - c)
    return k_sigma * math.sqrt(l1), k_sigma * math.sqrt(l2), angle

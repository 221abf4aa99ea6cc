"""The 6-state constant-velocity EKF step (eqs. estimator_prediction, estimator_update).

Small-matrix algebra: F and Q are cached per frame interval, the measurement only sees the
position block, S is at most 4 x 4.  The chi-square innovation test lives here because it
needs S.
"""

from __future__ import annotations

import math

import numpy as np

from auslun_core.estimation import model
from auslun_core.types import FloatArray


def _selector(rows: tuple[int, ...]) -> slice | list[int]:
    """Rows as a slice when they are contiguous (a view, cheaper than fancy indexing)."""
    if list(rows) == list(range(rows[0], rows[0] + len(rows))):
        return slice(rows[0], rows[0] + len(rows))
    return list(rows)


def inv_small(S: FloatArray) -> FloatArray:
    """Inverse of an innovation covariance (1 x 1 to 4 x 4): closed form up to 3 x 3, where
    numpy's general routine costs more in call overhead than in arithmetic."""
    m = S.shape[0]
    if m == 1:
        return np.array([[1.0 / float(S[0, 0])]])
    if m == 2:
        (a, b), (c, d) = S.tolist()
        r = 1.0 / (a * d - b * c)
        return np.array([[d * r, -b * r], [-c * r, a * r]])
    if m == 3:
        (a, b, c), (d, e, f), (g, h, i) = S.tolist()
        c0, c1, c2 = e * i - f * h, f * g - d * i, d * h - e * g
        r = 1.0 / (a * c0 + b * c1 + c * c2)
        return np.array([[c0 * r, (c * h - b * i) * r, (b * f - c * e) * r],
                         [c1 * r, (a * i - c * g) * r, (c * d - a * f) * r],
                         [c2 * r, (b * g - a * h) * r, (a * e - b * d) * r]])
    if m == 4:
        return _inv4(S)
    return np.asarray(np.linalg.inv(S), dtype=np.float64)


def _inv4(S: FloatArray) -> FloatArray:
    """Inverse of a 4 x 4 innovation covariance (a bearing-range frame) on plain floats, by
    its Cholesky factor S = L L^T: S^-1 = L^-T L^-1, backward stable on a symmetric positive
    definite S (cofactors are not, with rows that mix m^2 and rad^2) and symmetric by
    construction.  numpy's general inverse costs several times as much at this size (a test
    holds the two together)."""
    (s00, _, _, _), (s10, s11, _, _), (s20, s21, s22, _), (s30, s31, s32, s33) = S.tolist()
    l00 = math.sqrt(s00)
    l10, l20, l30 = s10 / l00, s20 / l00, s30 / l00
    l11 = math.sqrt(s11 - l10 * l10)
    l21 = (s21 - l20 * l10) / l11
    l31 = (s31 - l30 * l10) / l11
    l22 = math.sqrt(s22 - l20 * l20 - l21 * l21)
    l32 = (s32 - l30 * l20 - l31 * l21) / l22
    l33 = math.sqrt(s33 - l30 * l30 - l31 * l31 - l32 * l32)
    # N = L^-1 (lower triangular), by forward substitution
    n00, n11, n22, n33 = 1.0 / l00, 1.0 / l11, 1.0 / l22, 1.0 / l33
    n10 = -l10 * n00 * n11
    n21 = -l21 * n11 * n22
    n20 = -(l20 * n00 + l21 * n10) * n22
    n32 = -l32 * n22 * n33
    n31 = -(l31 * n11 + l32 * n21) * n33
    n30 = -(l30 * n00 + l31 * n10 + l32 * n20) * n33
    # S^-1 = N^T N
    i00 = n00 * n00 + n10 * n10 + n20 * n20 + n30 * n30
    i01 = n10 * n11 + n20 * n21 + n30 * n31
    i02 = n20 * n22 + n30 * n32
    i03 = n30 * n33
    i11 = n11 * n11 + n21 * n21 + n31 * n31
    i12 = n21 * n22 + n31 * n32
    i13 = n31 * n33
    i22 = n22 * n22 + n32 * n32
    i23 = n32 * n33
    i33 = n33 * n33
    return np.array([[i00, i01, i02, i03], [i01, i11, i12, i13], [i02, i12, i22, i23], [i03, i13, i23, i33]])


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
        self.accel_sigma_m_s2 = accel_sigma_m_s2
        self._FQ: dict[float, tuple[FloatArray, FloatArray]] = {}
        # per measurement kind and R (a bearing averaged over frames has its own): its rows of
        # z and H, and its block of R
        self._rows: dict[tuple[tuple[int, ...], bytes], tuple[slice | list[int], FloatArray]] = {}
        #: S[0, 0] of the last :meth:`innovation`: the variance of its first residual row
        self.first_innovation_variance = math.nan

    def _transition(self, dt: float) -> tuple[FloatArray, FloatArray]:
        key = round(dt, 9)
        fq = self._FQ.get(key)
        if fq is None:
            fq = self._make_transition(dt)
            if len(self._FQ) < 64:  # frame intervals repeat: cache a few
                self._FQ[key] = fq
        return fq

    def _make_transition(self, dt: float) -> tuple[FloatArray, FloatArray]:
        """F and Q over ``dt``: the constant-velocity model (another motion model overrides this)."""
        return model.transition(dt), model.process_noise(dt, self.accel_sigma_m_s2)

    def predict(self, t_s: float) -> None:
        """Propagate to ``t_s``: x = F x, P = F P F^T + Q (eq. estimator_prediction)."""
        dt = float(t_s) - self.t_s
        if dt < 0:
            raise ValueError(f"t: frames must be in time order (dt = {dt:g} s)")
        if dt == 0:
            return
        F, Q = self._transition(dt)
        self.x = F @ self.x
        self.P = F @ self.P @ F.T + Q
        self.t_s = float(t_s)

    def innovation(
        self, z: FloatArray, rows: tuple[int, ...], p_u: FloatArray, R_L_C: FloatArray, R: FloatArray,
        range_variance_m2: float | None = None,
    ) -> tuple[FloatArray, FloatArray, FloatArray, float]:
        """Residual y, S^-1, P H^T and the normalised innovation squared y^T S^-1 y.
        ``range_variance_m2`` replaces R's range variance for this call (the rows must start
        with the range)."""
        return self._innovation(self.x, self.P, z, rows, p_u, R_L_C, R, range_variance_m2)

    def _innovation(
        self, x: FloatArray, P: FloatArray, z: FloatArray, rows: tuple[int, ...], p_u: FloatArray,
        R_L_C: FloatArray, R: FloatArray, range_variance_m2: float | None,
    ) -> tuple[FloatArray, FloatArray, FloatArray, float]:
        """:meth:`innovation` of the state ``(x, P)``, whose first three components are the
        position (a filter with more states passes its own: P H^T gets a row per state)."""
        sel, Rs = self._rows_of(rows, R, range_variance_m2)
        hz, Hp_full = model.measure_and_jacobian(x, p_u, R_L_C)
        Hp = Hp_full[sel]
        y = model.residual(z[sel], hz[sel], rows)
        PHt = P[:, :3] @ Hp.T  # n x m
        S = Hp @ PHt[:3] + Rs
        self.first_innovation_variance = float(S[0, 0])
        S_inv = inv_small(S)
        nis = float(y @ (S_inv @ y))
        return y, S_inv, PHt, nis

    def _rows_of(self, rows: tuple[int, ...], R: FloatArray,
                 range_variance_m2: float | None) -> tuple[slice | list[int], FloatArray]:
        """The selector of the measurement's ``rows`` in z and H, and its block of R (the range
        variance replaced by ``range_variance_m2`` when given), cached per kind and R."""
        key = (rows, R.tobytes())  # R may vary between frames (a bearing averaged over frames)
        rc = self._rows.get(key)
        if rc is None:
            idx = list(rows)
            rc = (_selector(rows), R[np.ix_(idx, idx)])
            if len(self._rows) < 32:
                self._rows[key] = rc
        sel, Rs = rc
        if range_variance_m2 is not None:
            if rows[0] != 0:
                raise ValueError("range_variance_m2: the measurement has no range row")
            Rs = Rs.copy()
            Rs[0, 0] = range_variance_m2
        return sel, Rs

    def _full(self) -> tuple[FloatArray, FloatArray]:
        """The whole state and covariance the updates act on (a filter with more states than
        the six kinematic ones returns its own)."""
        return self.x, self.P

    def _set_full(self, x: FloatArray, P: FloatArray) -> None:
        self.x, self.P = x, P

    def update(self, y: FloatArray, S_inv: FloatArray, PHt: FloatArray) -> None:
        """Kalman update with a precomputed innovation (eq. estimator_update):
        K = P H^T S^-1, x += K y, P -= K H P (symmetrised)."""
        x, P = self._full()
        K = PHt @ S_inv
        P = P - K @ PHt.T
        self._set_full(x + K @ y, 0.5 * (P + P.T))

    def constrain_speed(self, max_speed_m_s: float, sigma_m_s: float) -> bool:
        """Velocity sanity as a pseudo-measurement, not a clamp: when the horizontal speed
        exceeds the vessel class's ``max_speed_m_s``, fuse z = v_h max / |v_h| with
        H = [0 I2 0] (the horizontal velocity) and R = sigma^2 I2.  The correction reaches the
        position through the covariance, and P shrinks as for any measurement.  True if it
        applied."""
        x, P = self._full()
        vx, vy = float(x[3]), float(x[4])
        speed = math.hypot(vx, vy)
        if speed <= max_speed_m_s:
            return False
        z = np.array([vx, vy]) * (max_speed_m_s / speed)
        PHt = P[:, 3:5]  # n x 2
        S_inv = inv_small(PHt[3:5] + np.eye(2) * sigma_m_s**2)
        self.update(z - np.array([vx, vy]), S_inv, PHt)
        return True

    def forget_velocity(self, sigma_m_s: float) -> None:
        """See :func:`velocity_forgotten`."""
        self.x, self.P = velocity_forgotten(self.x, self.P, sigma_m_s)

    def inflate(self, factor: float) -> None:
        """Scale the covariance (an overconfident track)."""
        self.P = self.P * factor

    @property
    def position_sigma_m(self) -> FloatArray:
        return np.sqrt(np.maximum(np.diagonal(self.P)[:3], 0.0))


def velocity_forgotten(x: FloatArray, P: FloatArray, sigma_m_s: float) -> tuple[FloatArray, FloatArray]:
    """The state with its velocity started again from the prior: zero, ``sigma_m_s`` on each
    horizontal axis (the vertical one held to the water plane), uncorrelated with the position,
    which is kept with its covariance."""
    x = x.copy()
    P = P.copy()
    x[3:6] = 0.0
    P[3:6, :] = 0.0
    P[:, 3:6] = 0.0
    P[3, 3] = P[4, 4] = sigma_m_s**2
    P[5, 5] = min(float(sigma_m_s**2), 0.01)
    return x, P


def ellipse_xy(P: FloatArray, k_sigma: float = 1.0) -> tuple[float, float, float]:
    """Horizontal uncertainty ellipse of a covariance: semi-axes (m) and the major axis'
    orientation (rad, counter-clockwise from +x)."""
    a, b, c = float(P[0, 0]), float(P[0, 1]), float(P[1, 1])
    tr, det = a + c, a * c - b * b
    disc = math.sqrt(max(tr * tr / 4.0 - det, 0.0))
    l1, l2 = tr / 2.0 + disc, max(tr / 2.0 - disc, 0.0)
    angle = 0.5 * math.atan2(2.0 * b, a - c)
    return k_sigma * math.sqrt(l1), k_sigma * math.sqrt(l2), angle

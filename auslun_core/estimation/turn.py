"""The constant-velocity filter with the vessel's turn rate as a seventh state.

A USV that turns at a steady rate while only its bearings are fused (a datalink-range outage)
is not moving at a constant velocity: on bearings alone the constant-velocity model keeps the
radial velocity it had when the ranges stopped, and the radial error grows with the square
of the outage (harsh-far: 50 m at a 5.2 m/s, 2 deg/s turn over a 20 s outage, 2.4 sigma).
More process noise does not mend it (a noisier velocity is carried off further); a model of
the turn does.  The coordinated-turn model (Bar-Shalom, Li and Kirubarajan, *Estimation with
Applications to Tracking and Navigation*, 2001, sec. 11.7) rotates the horizontal velocity at
the turn rate omega:

    [vx, vy] <- Rot(omega T) [vx, vy]
    [x, y]   <- [x, y] + (sin(omega T) / omega) [vx, vy] + ((1 - cos(omega T)) / omega) [-vy, vx]

with omega a state of its own, estimated from how the velocity's heading moves while the
ranges and bearings observe it.  omega is a first-order Gauss-Markov process towards 0
(``tau`` = :attr:`TurnParams.correlation_s`, stationary sigma
:attr:`TurnParams.turn_rate_sigma_rad_s`): vessels hold turns for tens of seconds, not for
ever, so a track predicted for minutes out of view straightens out.  At omega = 0 the
prediction is the constant-velocity one (same F on the six states, same Q).

:class:`TurnFilter` has :class:`~auslun_core.estimation.ekf.CVFilter`'s interface; ``x`` and
``P`` are the six kinematic states (views of the seven), so the tracker, its gates and its
integrity rules run unchanged.  Assigning ``x`` or ``P`` from outside keeps omega but no
longer correlates it with the rest (see :meth:`TurnFilter.snapshot` for an exact copy).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from auslun_core.estimation import model
from auslun_core.estimation.ekf import CVFilter, velocity_forgotten
from auslun_core.frames import wrap_angle_rad
from auslun_core.types import FloatArray


@dataclass(frozen=True)
class TurnParams:
    """The turn-rate state of a track.

    Attributes:
        turn_rate_sigma_rad_s: the stationary sigma of omega (rad/s), also the prior of a new
            track: how hard the vessel class turns (1 deg/s: a 5 m/s USV on a 290 m circle;
            turns of 2 deg/s are 2 sigma, and followed).  Looser is not better: an outlier
            bearing that passes the gate after a gap is partly "explained" as a turn, and a
            sparse (paper-schedule) track then sails off on it (harsh-far held-out seed 45: the
            paper schedule at 1.08 x its bound with 1.5 deg/s, 0.95 with 1 deg/s, 0.94
            without the turn state).
        correlation_s: tau, how long a turn lasts (s): omega relaxes towards 0 as
            exp(-t / tau), with the process noise that keeps its sigma stationary
            (2 sigma^2 / tau per second: at 120 s, omega can move by about 0.6 deg/s in 20 s).
        max_step_s: the mean is integrated in steps of at most this (s) over a long
            prediction (a vessel predicted out of view), where omega relaxes on the way (in
            at most 1000 steps: longer gaps take longer steps).
    """

    turn_rate_sigma_rad_s: float = math.radians(1.0)
    correlation_s: float = 120.0
    max_step_s: float = 1.0

    def __post_init__(self) -> None:
        for name in ("turn_rate_sigma_rad_s", "correlation_s", "max_step_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name}: must be a finite number > 0, got {v!r}")


def _turn_coefficients(w: float, T: float) -> tuple[float, float, float, float, float, float]:
    """s = sin(wT), c = cos(wT), A = s / w, B = (1 - c) / w and their derivatives dA/dw,
    dB/dw (series near w = 0, where the closed forms cancel)."""
    wT = w * T
    if abs(wT) < 1e-4:
        T2, T3 = T * T, T * T * T
        w2 = w * w
        A = T - w2 * T3 / 6.0
        B = w * T2 / 2.0 - w * w2 * T2 * T2 / 24.0
        dA = -w * T3 / 3.0
        dB = T2 / 2.0 - w2 * T2 * T2 / 8.0
        return math.sin(wT), math.cos(wT), A, B, dA, dB
    s, c = math.sin(wT), math.cos(wT)
    A = s / w
    B = (1.0 - c) / w
    return s, c, A, B, (T * c - A) / w, (T * s - B) / w


#: the most steps the mean is integrated in over one prediction (a vessel predicted out of view
#: for hours): 1000 steps of max_step_s cover eight correlation times at the defaults
_MAX_STEPS = 1000

#: flat indices (row * 7 + column) of the turn step's Jacobian entries that differ from the
#: identity, in the order :meth:`TurnFilter.predict` fills them
_F_ENTRIES = np.array([0 * 7 + 3, 0 * 7 + 4, 0 * 7 + 6, 1 * 7 + 3, 1 * 7 + 4, 1 * 7 + 6, 2 * 7 + 5,
                       3 * 7 + 3, 3 * 7 + 4, 3 * 7 + 6, 4 * 7 + 3, 4 * 7 + 4, 4 * 7 + 6, 6 * 7 + 6])


class TurnFilter(CVFilter):
    """The constant-velocity filter with the turn rate omega as a seventh state.

    Attributes:
        X: [x, y, z, vx, vy, vz, omega] (m, m/s, rad/s).
        PX: its 7 x 7 covariance.
    """

    def __init__(self, x: FloatArray, P: FloatArray, t_s: float, accel_sigma_m_s2: float,
                 params: TurnParams | None = None) -> None:
        self.turn = params or TurnParams()
        self.X = np.zeros(7)
        self.PX = np.zeros((7, 7))
        self.PX[6, 6] = self.turn.turn_rate_sigma_rad_s**2
        super().__init__(x, P, t_s, accel_sigma_m_s2)
        self._Q7: dict[float, tuple[FloatArray, float]] = {}
        self._last_dt = math.nan
        self._last_q: tuple[FloatArray, float] = (np.zeros((7, 7)), 1.0)
        self._Fk = np.eye(7)  # the step's Jacobian, filled in place (see _F_ENTRIES)

    # -- the six kinematic states, as CVFilter's attributes --------------------------------
    @property
    def x(self) -> FloatArray:
        return self.X[:6]

    @x.setter
    def x(self, value: FloatArray) -> None:
        self.X[:6] = value

    @property
    def P(self) -> FloatArray:
        return self.PX[:6, :6]

    @P.setter
    def P(self, value: FloatArray) -> None:
        """A covariance from outside: omega keeps its variance, uncorrelated with the rest."""
        self.PX[:6, :6] = value
        self.PX[6, :6] = 0.0
        self.PX[:6, 6] = 0.0

    @property
    def turn_rate_rad_s(self) -> float:
        return float(self.X[6])

    @property
    def turn_rate_sigma_rad_s(self) -> float:
        return math.sqrt(max(float(self.PX[6, 6]), 0.0))

    def snapshot(self) -> tuple[FloatArray, FloatArray, float]:
        return self.X.copy(), self.PX.copy(), self.t_s

    def restore(self, snap: tuple[FloatArray, FloatArray, float]) -> None:
        X, PX, t = snap
        self.X, self.PX, self.t_s = X.copy(), PX.copy(), float(t)

    # -- predict ---------------------------------------------------------------------------
    def _noise(self, dt: float) -> tuple[FloatArray, float]:
        """Q on the six states (the constant-velocity model's) and phi = exp(-dt / tau)."""
        if dt == self._last_dt:  # frame intervals repeat
            return self._last_q
        key = round(dt, 9)
        q = self._Q7.get(key)
        if q is None:
            p = self.turn
            phi = math.exp(-dt / p.correlation_s)
            Q = np.zeros((7, 7))
            Q[:6, :6] = model.process_noise(dt, self.accel_sigma_m_s2)
            Q[6, 6] = p.turn_rate_sigma_rad_s**2 * (1.0 - phi * phi)
            q = (Q, phi)
            if len(self._Q7) < 64:
                self._Q7[key] = q
        self._last_dt, self._last_q = dt, q
        return q

    def predict(self, t_s: float) -> None:
        """Propagate to ``t_s`` on the turn model: the mean integrated in steps of at most
        ``max_step_s`` (omega relaxing between them), the covariance through the composed
        Jacobian plus the constant-velocity Q over the whole interval (so that at omega = 0
        the six states grow exactly as :class:`CVFilter`'s)."""
        dt = float(t_s) - self.t_s
        if dt < 0:
            raise ValueError(f"t: frames must be in time order (dt = {dt:g} s)")
        if dt == 0:
            return
        x, y, z, vx, vy, vz, w = self.X.tolist()
        Q, phi = self._noise(dt)
        Fk = self._Fk
        if dt <= self.turn.max_step_s:  # a frame interval: one step
            s, c, A, B, dA, dB = _turn_coefficients(w, dt)
            nvx, nvy = c * vx - s * vy, s * vx + c * vy
            Fk.flat[_F_ENTRIES] = (A, -B, dA * vx - dB * vy, B, A, dB * vx + dA * vy, dt,
                                   c, -s, -dt * nvy, s, c, dt * nvx, phi)
            self.X = np.array((x + A * vx - B * vy, y + B * vx + A * vy, z + dt * vz, nvx, nvy, vz, phi * w))
            self.PX = Fk @ self.PX @ Fk.T + Q
            self.t_s = float(t_s)
            return
        # at most _MAX_STEPS steps: omega has relaxed long before a longer gap ends
        n = min(math.ceil(dt / self.turn.max_step_s - 1e-9), _MAX_STEPS)
        h = dt / n
        phi = math.exp(-h / self.turn.correlation_s)
        F = np.eye(7)
        for _ in range(n):
            s, c, A, B, dA, dB = _turn_coefficients(w, h)
            nvx, nvy = c * vx - s * vy, s * vx + c * vy
            # the entries of the step's Jacobian that are not those of the identity
            Fk.flat[_F_ENTRIES] = (A, -B, dA * vx - dB * vy, B, A, dB * vx + dA * vy, h,
                                   c, -s, -h * nvy, s, c, h * nvx, phi)
            x, y, z = x + A * vx - B * vy, y + B * vx + A * vy, z + h * vz
            vx, vy, w = nvx, nvy, phi * w
            F = Fk @ F
        self.X = np.array((x, y, z, vx, vy, vz, w))
        self.PX = F @ self.PX @ F.T + Q
        self.t_s = float(t_s)

    # -- update ----------------------------------------------------------------------------
    def innovation(
        self, z: FloatArray, rows: tuple[int, ...], p_u: FloatArray, R_L_C: FloatArray, R: FloatArray,
        range_variance_m2: float | None = None,
    ) -> tuple[FloatArray, FloatArray, FloatArray, float]:
        """As :meth:`CVFilter.innovation`, P H^T with omega's row (7 x m)."""
        if (rows is model.BEARING_ONLY or rows == model.BEARING_ONLY) and range_variance_m2 is None:
            return self._bearing_innovation(z, p_u, R_L_C, R)
        return self._innovation(self.X, self.PX, z, rows, p_u, R_L_C, R, range_variance_m2)

    def _bearing_innovation(self, z: FloatArray, p_u: FloatArray, R_L_C: FloatArray,
                            R: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, float]:
        """The bearing-only innovation (rows alpha, epsilon, h: most frames of a track whose
        ranges are sparse) on plain floats: at 3 x 3 numpy's per-call overhead costs more than
        the arithmetic.  The same numbers as the general path (a test holds it to it)."""
        (a0, a1, a2), (b0, b1, b2), (c0, c1, c2) = R_L_C.tolist()
        px, py, pz = p_u.tolist()
        x0, x1, x2 = self.X[:3].tolist()
        dx, dy, dz = x0 - px, x1 - py, x2 - pz
        xc = a0 * dx + b0 * dy + c0 * dz
        yc = a1 * dx + b1 * dy + c1 * dz
        zc = a2 * dx + b2 * dy + c2 * dz
        dxy = xc * xc + yc * yc
        dxz = xc * xc + zc * zc
        v0, v1 = -yc / dxy, xc / dxy
        w0, w2 = zc / dxz, -xc / dxz
        # rows of H (position block): alpha, epsilon; the h row is [0, 0, -1]
        h00, h01, h02 = v0 * a0 + v1 * a1, v0 * b0 + v1 * b1, v0 * c0 + v1 * c1
        h10, h11, h12 = w0 * a0 + w2 * a2, w0 * b0 + w2 * b2, w0 * c0 + w2 * c2
        _, z1, z2, z3 = z.tolist()
        y0 = wrap_angle_rad(z1 - math.atan2(yc, xc))
        y1 = wrap_angle_rad(z2 + math.atan2(zc, xc))
        y2 = z3 - (pz - x2)
        (p00, p01, p02), (_, p11, p12), (_, _, p22) = self.PX[:3, :3].tolist()
        # H P for the two angle rows (P symmetric)
        q00 = h00 * p00 + h01 * p01 + h02 * p02
        q01 = h00 * p01 + h01 * p11 + h02 * p12
        q02 = h00 * p02 + h01 * p12 + h02 * p22
        q10 = h10 * p00 + h11 * p01 + h12 * p02
        q11 = h10 * p01 + h11 * p11 + h12 * p12
        q12 = h10 * p02 + h11 * p12 + h12 * p22
        (r11, r12, r13), (_, r22, r23), (_, _, r33) = R[1:, 1:].tolist()  # R may vary between frames
        s00 = q00 * h00 + q01 * h01 + q02 * h02 + r11
        s01 = q00 * h10 + q01 * h11 + q02 * h12 + r12
        s02 = -q02 + r13
        s11 = q10 * h10 + q11 * h11 + q12 * h12 + r22
        s12 = -q12 + r23
        s22 = p22 + r33
        self.first_innovation_variance = s00
        # the symmetric 3 x 3 inverse
        c00 = s11 * s22 - s12 * s12
        c01 = s02 * s12 - s01 * s22
        c02 = s01 * s12 - s02 * s11
        det = s00 * c00 + s01 * c01 + s02 * c02
        i = 1.0 / det
        i00, i01, i02 = c00 * i, c01 * i, c02 * i
        i11 = (s00 * s22 - s02 * s02) * i
        i12 = (s01 * s02 - s00 * s12) * i
        i22 = (s00 * s11 - s01 * s01) * i
        u0 = i00 * y0 + i01 * y1 + i02 * y2
        u1 = i01 * y0 + i11 * y1 + i12 * y2
        u2 = i02 * y0 + i12 * y1 + i22 * y2
        nis = y0 * u0 + y1 * u1 + y2 * u2
        Ht = np.array(((h00, h10, 0.0), (h01, h11, 0.0), (h02, h12, -1.0)))
        S_inv = np.array(((i00, i01, i02), (i01, i11, i12), (i02, i12, i22)))
        return np.array((y0, y1, y2)), S_inv, self.PX[:, :3] @ Ht, nis

    def _full(self) -> tuple[FloatArray, FloatArray]:
        return self.X, self.PX

    def _set_full(self, x: FloatArray, P: FloatArray) -> None:
        self.X, self.PX = x, P

    def forget_velocity(self, sigma_m_s: float) -> None:
        """The velocity and the turn rate start again from their priors (a turn rate read off
        a velocity that is no longer believed is not believed either)."""
        x, P = velocity_forgotten(self.x, self.P, sigma_m_s)
        self.X = np.concatenate([x, [0.0]])
        self.PX = np.zeros((7, 7))
        self.PX[:6, :6] = P
        self.PX[6, 6] = self.turn.turn_rate_sigma_rad_s**2

    def inflate(self, factor: float) -> None:
        self.PX = self.PX * factor


__all__ = ["TurnFilter", "TurnParams"]

"""Interacting multiple models (IMM) of one vessel: stationary, moving at a constant velocity, or turning.

A vessel to be found is either still (anchored, moored, disabled in calm water) or drifting
with the current and the wind.  One constant-velocity model cannot be both: quiet enough that
a still vessel's prediction stays put for minutes, and free enough to follow a drift.  Two
models on the estimator's state ``x = [x, y, z, vx, vy, vz]`` (local ENU, m, m/s) are:

* **stationary**: ``x_k+1 = [p_k, 0]``, F_S = blockdiag(I3, 0) and
  Q_S = blockdiag(q_p dt I3, s_v^2 I3): the position walks by ``q_p`` (m^2/s, an anchored hull
  swinging) and the velocity is zero within ``s_v``;
* **constant velocity**: the estimator's own F and Q (eq. process_model) with the vessel's
  sigma_a, or a continuous white-noise acceleration (``moving_accel_psd_m2_s3``);
* optionally **manoeuvring** (``manoeuvre_accel_psd_m2_s3``): constant velocity with a larger
  continuous white-noise acceleration, for a vessel in a slow turn, which the quiet moving
  mode lags between looks at it while its sigma does not show it;
* optionally **turning** at fixed rates (``turn_rates_rad_s``, :class:`FixedTurnFilter`): the
  coordinated turn with its rate known, linear in the state, so that it mixes with the others
  as they are.  A constant-velocity prediction of a turning vessel carries off the velocity it
  last saw, and its error grows with the square of the time between looks (a 1 m/s drift turning
  0.35 deg/s: about 11 m after a minute), which no noise level mends: quiet, it lags; loud, its
  sigma hides the target among look-alikes.  A small bank of rates, left and right, follows a
  turn between its rates by the modes' mixture (the estimator's own state stays six-dimensional;
  an estimated rate, as :mod:`~auslun_core.estimation.turn` has for the USV, would need a
  seventh state in every model).

One cycle per frame, after Blom and Bar-Shalom's IMM (Bar-Shalom, Li and Kirubarajan,
*Estimation with Applications to Tracking and Navigation*, 2001, sec. 11.6.6), with mode
probabilities ``mu`` and the Markov matrix ``M`` (``M[i, j]``: from mode i to mode j):

1. mixing: ``c_j = sum_i M_ij mu_i``, ``w_ij = M_ij mu_i / c_j``,
   ``x0_j = sum_i w_ij x_i``, ``P0_j = sum_i w_ij (P_i + (x_i - x0_j)(x_i - x0_j)^T)``;
2. each model predicted from its mixed start to the frame time; ``mu <- c``;
3. update: each model fuses the frame through its own innovation (y_j, S_j), and
   ``mu_j <- c_j N(y_j; 0, S_j) / sum``;
4. output: the moment-matched mixture ``x = sum mu_j x_j``,
   ``P = sum mu_j (P_j + (x_j - x)(x_j - x)^T)``.

The chain runs in continuous time: a mode lasts ``mean_sojourn_s`` on average, so over a step
of dt the probability of switching is ``(1 - exp(-2 dt / tau)) / 2`` for two symmetric modes
(:meth:`IMMParams.markov` for n), and ``M = I`` for dt = 0.  filterpy's ``IMMEstimator``
computes the same mixing and output, but with one fixed M per cycle, ``predict(u)`` without a
time, ``update(z)`` without the measurement's Jacobian, and mode probabilities that move only
in ``update``.  The tracker predicts at varying intervals, and for minutes without any update
while the vessel is out of view, so the cycle
is written here; a test holds it to ``IMMEstimator`` on a linear case with a fixed step.

:class:`IMMFilter` has the interface of :class:`~auslun_core.estimation.ekf.CVFilter`, so the
tracker's gates and integrity rules run unchanged on either (one code path): ``innovation``
gives the combined innovation (the gate judges the mixture) and keeps each model's, and
``update`` fuses the frame of that last ``innovation`` into every model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from auslun_core.estimation import model
from auslun_core.estimation.ekf import CVFilter, velocity_forgotten
from auslun_core.types import FloatArray

#: the models, in the order of :attr:`IMMFilter.mu` (the third with
#: :attr:`IMMParams.manoeuvre_accel_psd_m2_s3` only)
MODES = ("stationary", "moving", "manoeuvring")


@dataclass(frozen=True)
class IMMParams:
    """The stationary + constant-velocity IMM of a vessel.

    Attributes:
        mean_sojourn_s: how long a vessel stays still, or moving, on average (s): a vessel
            does not start or stop drifting within minutes; 600 s lets the mode switch well
            inside a mission while a few seconds of noise cannot flip it.
        moving_prior: the probability of the moving model when a track starts (and when its
            velocity is forgotten).  0.5: nothing is known of the vessel.
        stationary_position_q_m2_s: q_p, the still model's position random walk (m^2/s):
            0.01 is 0.1 m per root second, an anchored hull swinging on its chain.
        stationary_speed_sigma_m_s: s_v, how still the still model is (m/s).
        moving_accel_psd_m2_s3: when set, the moving model's process noise is the continuous
            white-noise acceleration of this power spectral density (m^2/s^3,
            :func:`~auslun_core.estimation.model.process_noise_continuous`), the same whatever
            the prediction steps; None: the estimator's discrete model with its sigma_a, whose
            noise per second depends on the step (the paper's, at its frame rate).
        manoeuvre_accel_psd_m2_s3: when set, a third mode, ``manoeuvring``: constant velocity
            with continuous white-noise acceleration of this (larger) density, for a vessel
            whose velocity changes by more than a drift's in a minute (a slow turn).  The
            quiet moving mode keeps a straight drift's prediction tight; this one follows the
            turn, and the mode probabilities say which.  The moving prior is shared by the
            moving modes.  None: no such mode.
        turn_rates_rad_s: one turning mode per rate (rad/s, counter-clockwise > 0), each the
            coordinated turn at that rate with the moving mode's process noise; named
            ``turning +0.30 deg/s`` and so on in :attr:`modes`.  Empty: none.
    """

    mean_sojourn_s: float = 600.0
    moving_prior: float = 0.5
    stationary_position_q_m2_s: float = 0.01
    stationary_speed_sigma_m_s: float = 0.01
    moving_accel_psd_m2_s3: float | None = None
    manoeuvre_accel_psd_m2_s3: float | None = None
    turn_rates_rad_s: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        names = ["mean_sojourn_s", "stationary_position_q_m2_s", "stationary_speed_sigma_m_s"]
        for name in ("moving_accel_psd_m2_s3", "manoeuvre_accel_psd_m2_s3"):
            if getattr(self, name) is not None:
                names.append(name)
        for name in names:
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name}: must be a finite number > 0, got {v!r}")
        for w in self.turn_rates_rad_s:
            if not (math.isfinite(w) and w != 0.0):
                raise ValueError(f"turn_rates_rad_s: each must be a finite rate other than 0 (rad/s), got {w!r}")
        if not 0.0 < self.moving_prior < 1.0:
            raise ValueError(f"moving_prior: must be in (0, 1), got {self.moving_prior!r}")

    @property
    def modes(self) -> tuple[str, ...]:
        """The models, in the order of :attr:`IMMFilter.mu`."""
        out: tuple[str, ...] = MODES[:2]
        if self.manoeuvre_accel_psd_m2_s3 is not None:
            out += MODES[2:3]
        return out + tuple(f"turning {math.degrees(w):+.2f} deg/s" for w in self.turn_rates_rad_s)

    def _kind_shares(self) -> tuple[int, FloatArray]:
        """How many kinds of motion there are (still, moving, manoeuvring, turning: the turning
        modes are one kind, whatever their number of rates) and each mode's share of its kind."""
        n_plain = len(self.modes) - len(self.turn_rates_rad_s)
        n_turns = len(self.turn_rates_rad_s)
        share = np.array([1.0] * n_plain + [1.0 / max(n_turns, 1)] * n_turns)
        return n_plain + (1 if n_turns else 0), share

    @property
    def prior(self) -> FloatArray:
        """The still mode has 1 - ``moving_prior``; the moving kinds share the rest alike, and
        the turning modes their kind's share (a turn is one kind of motion: six rates are not
        six times as likely as a straight drift)."""
        n_kinds, share = self._kind_shares()
        out = share * (self.moving_prior / (n_kinds - 1))
        out[0] = 1.0 - self.moving_prior
        return out

    def markov(self, dt_s: float) -> FloatArray:
        """M over a step of ``dt_s`` (rows: from, columns: to): each kind of motion is left at
        the rate 1 / ``mean_sojourn_s``, towards the others alike, so that with k kinds
        M = stay I + (1 - stay) 1 pi^T, stay = exp(-k dt / ((k - 1) tau)), pi_j = 1/k times
        mode j's share of its kind (J/n + (I - J/n) stay when every mode is a kind of its own);
        for two modes the switch probability is (1 - exp(-2 dt / tau)) / 2."""
        n_kinds, share = self._kind_shares()
        n = len(share)
        stay = math.exp(-n_kinds * dt_s / ((n_kinds - 1) * self.mean_sojourn_s))
        return np.tile((1.0 - stay) * share / n_kinds, (n, 1)) + np.eye(n) * stay


class StationaryFilter(CVFilter):
    """The still model: the velocity is zero within ``s_v``, the position walks by ``q_p``."""

    def __init__(self, x: FloatArray, P: FloatArray, t_s: float, params: IMMParams) -> None:
        super().__init__(x, P, t_s, 0.0)
        self.imm = params

    def _make_transition(self, dt: float) -> tuple[FloatArray, FloatArray]:
        F = np.eye(6)
        F[3:, 3:] = 0.0
        p = self.imm
        Q = np.diag([p.stationary_position_q_m2_s * dt] * 3 + [p.stationary_speed_sigma_m_s**2] * 3)
        return F, Q


class ContinuousCVFilter(CVFilter):
    """The constant-velocity model with continuous white-noise acceleration of power spectral
    density ``accel_psd_m2_s3`` (its noise per second independent of the prediction steps)."""

    def __init__(self, x: FloatArray, P: FloatArray, t_s: float, accel_psd_m2_s3: float) -> None:
        super().__init__(x, P, t_s, 0.0)
        self.accel_psd_m2_s3 = accel_psd_m2_s3

    def _make_transition(self, dt: float) -> tuple[FloatArray, FloatArray]:
        return model.transition(dt), model.process_noise_continuous(dt, self.accel_psd_m2_s3)


class FixedTurnFilter(ContinuousCVFilter):
    """A vessel turning at the fixed rate ``turn_rate_rad_s`` (counter-clockwise > 0): the
    coordinated-turn transition (Bar-Shalom, Li and Kirubarajan 2001, sec. 11.7.1) with the
    rate known, linear in the state, and the continuous white-noise acceleration of the moving
    model:

        [vx, vy] <- Rot(w T) [vx, vy],
        [x, y]   <- [x, y] + (sin(w T) / w) [vx, vy] + ((1 - cos(w T)) / w) [-vy, vx]."""

    def __init__(self, x: FloatArray, P: FloatArray, t_s: float, accel_psd_m2_s3: float,
                 turn_rate_rad_s: float) -> None:
        super().__init__(x, P, t_s, accel_psd_m2_s3)
        self.turn_rate_rad_s = turn_rate_rad_s

    def _make_transition(self, dt: float) -> tuple[FloatArray, FloatArray]:
        F, Q = super()._make_transition(dt)
        wt = self.turn_rate_rad_s * dt
        s, c = math.sin(wt), math.cos(wt)
        a, b = s / self.turn_rate_rad_s, (1.0 - c) / self.turn_rate_rad_s
        F[0, 3], F[0, 4], F[1, 3], F[1, 4] = a, -b, b, a
        F[3, 3], F[3, 4], F[4, 3], F[4, 4] = c, -s, s, c
        return F, Q


def _mixture(xs: FloatArray, Ps: FloatArray, w: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Moment-matched mean and covariance of Gaussians ``(xs[i], Ps[i])`` (stacked: n x 6 and
    n x 6 x 6) with weights ``w`` (summing to 1): x = sum w_i x_i, P = sum w_i (P_i + d_i d_i^T)
    with d_i = x_i - x."""
    x = w @ xs
    d = xs - x
    P = (d.T * w) @ d + (w @ Ps.reshape(len(w), -1)).reshape(Ps.shape[1:])
    return x, P


def _mix_all(xs: FloatArray, Ps: FloatArray, W: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Every model's mixed start at once (step 1): column j of ``W`` weighs the models in model
    j's start, x0_j = sum_i W_ij x_i and P0_j = sum_i W_ij (P_i + d_ij d_ij^T), d_ij = x_i - x0_j.
    Stacked (n x 6, n x 6 x 6) in a few numpy calls: at 6 x 6 each call costs more in overhead
    than in arithmetic, so one per model and term would make the mixing most of the cycle."""
    n = len(W)
    x0 = W.T @ xs  # row j: model j's start
    d = xs[None, :, :] - x0[:, None, :]  # d[j, i] = x_i - x0_j
    A = d * np.sqrt(W.T)[:, :, None]  # rows weighted by sqrt(W_ij) (W >= 0)
    P0 = A.transpose(0, 2, 1) @ A + (W.T @ Ps.reshape(n, -1)).reshape(Ps.shape)
    return x0, P0


class IMMFilter:
    """The IMM of :class:`IMMParams`'s modes with the interface of
    :class:`~auslun_core.estimation.ekf.CVFilter`.

    The models' states are held stacked, so that each step of the cycle is a few numpy calls
    on n x 6 and n x 6 x 6 arrays whatever the number of modes (at 6 x 6 a call costs more in
    overhead than in arithmetic).

    Attributes:
        models: one filter per mode, in the order of :attr:`IMMParams.modes`: their motion
            models (:meth:`CVFilter._transition`); their own ``x`` and ``P`` are not used.
        xs: the models' states (n x 6), row j that of ``models[j]``.
        Ps: their covariances (n x 6 x 6).
        mu: their probabilities.
        t_s: the time of the states.
    """

    def __init__(self, x: FloatArray, P: FloatArray, t_s: float, accel_sigma_m_s2: float, params: IMMParams) -> None:
        self.params = params
        self.accel_sigma_m_s2 = accel_sigma_m_s2
        psd = params.moving_accel_psd_m2_s3
        moving = CVFilter(x, P, t_s, accel_sigma_m_s2) if psd is None else ContinuousCVFilter(x, P, t_s, psd)
        self.models: list[CVFilter] = [StationaryFilter(x, P, t_s, params), moving]
        if params.manoeuvre_accel_psd_m2_s3 is not None:
            self.models.append(ContinuousCVFilter(x, P, t_s, params.manoeuvre_accel_psd_m2_s3))
        q = params.moving_accel_psd_m2_s3 if params.moving_accel_psd_m2_s3 is not None else accel_sigma_m_s2**2
        self.models += [FixedTurnFilter(x, P, t_s, q, w) for w in params.turn_rates_rad_s]
        n = len(self.models)
        self.mu = params.prior
        self.t_s = float(t_s)
        self.xs = np.empty((n, 6))
        self.Ps = np.empty((n, 6, 6))
        self._M: dict[float, FloatArray] = {}  # M per frame interval
        self._FQ: dict[float, tuple[FloatArray, FloatArray]] = {}  # stacked F, Q per interval
        # the last innovation's, for update: each model's residual, S^-1, P H^T, NIS and S's log
        # determinant, and the combined residual
        self._pending: tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray] | None = None
        # one plain filter: its cache of the measurements' rows, and the model that the speed
        # bound's pseudo-measurement is applied to (constrain_speed)
        self._one = CVFilter(x, P, t_s, accel_sigma_m_s2)
        self.first_innovation_variance = math.nan  #: S[0, 0] of the last combined innovation
        self._collapse(np.array(x, dtype=float), np.array(P, dtype=float))

    # -- the combined state, as CVFilter's attributes ------------------------------------
    @property
    def x(self) -> FloatArray:
        return self._x

    @x.setter
    def x(self, value: FloatArray) -> None:
        self._collapse(np.array(value, dtype=float), self._P)

    @property
    def P(self) -> FloatArray:
        return self._P

    @P.setter
    def P(self, value: FloatArray) -> None:
        self._collapse(self._x, np.array(value, dtype=float))

    @property
    def moving_probability(self) -> float:
        """The probability that the vessel moves (any mode but the still one)."""
        return float(1.0 - self.mu[0])

    def _collapse(self, x: FloatArray, P: FloatArray) -> None:
        """Every model takes the state ``(x, P)``; the still one with its velocity zero within
        ``s_v`` (uncorrelated).  The mode probabilities are kept."""
        self.xs[:] = x
        self.Ps[:] = P
        self.xs[0, 3:] = 0.0
        self.Ps[0, 3:, :] = 0.0
        self.Ps[0, :, 3:] = 0.0
        self.Ps[0, 3:, 3:] = np.eye(3) * self.params.stationary_speed_sigma_m_s**2
        self._pending = None
        self._combine()

    def _combine(self) -> None:
        self._x, self._P = _mixture(self.xs, self.Ps, self.mu)

    # -- the IMM cycle ---------------------------------------------------------------------
    def predict(self, t_s: float) -> None:
        """Mix (step 1) and predict each model to ``t_s`` (step 2); ``mu`` becomes the
        chain's prediction."""
        dt = float(t_s) - self.t_s
        if dt < 0:
            raise ValueError(f"t: frames must be in time order (dt = {dt:g} s)")
        if dt == 0:
            return
        M = self._markov(dt)
        mu = self.mu
        c = mu @ M
        W = M * mu[:, None] / c  # W[i, j]: the weight of model i in model j's start
        x0, P0 = _mix_all(self.xs, self.Ps, W)
        F, Q = self._transitions(dt)  # the models' F and Q, stacked
        self.xs = (F @ x0[:, :, None])[:, :, 0]
        self.Ps = F @ P0 @ F.transpose(0, 2, 1) + Q
        self.t_s = float(t_s)
        self.mu = c / c.sum()
        self._pending = None
        self._combine()

    def _transitions(self, dt_s: float) -> tuple[FloatArray, FloatArray]:
        """The models' F and Q over ``dt_s`` stacked (n x 6 x 6 each), cached per interval:
        each model's own (:meth:`CVFilter._transition`)."""
        key = round(dt_s, 9)
        fq = self._FQ.get(key)
        if fq is None:
            pairs = [m._make_transition(dt_s) for m in self.models]
            fq = (np.array([f for f, _ in pairs]), np.array([q for _, q in pairs]))
            if len(self._FQ) < 64:  # frame intervals repeat
                self._FQ[key] = fq
        return fq

    def _markov(self, dt_s: float) -> FloatArray:
        key = round(dt_s, 9)
        M = self._M.get(key)
        if M is None:
            M = self.params.markov(dt_s)
            if len(self._M) < 64:  # frame intervals repeat
                self._M[key] = M
        return M

    def innovation(
        self, z: FloatArray, rows: tuple[int, ...], p_u: FloatArray, R_L_C: FloatArray, R: FloatArray,
        range_variance_m2: float | None = None,
    ) -> tuple[FloatArray, FloatArray, FloatArray, float]:
        """The combined innovation (what the gate judges: the mixture's residual, S^-1,
        P H^T and NIS, as CVFilter's); each model's own is kept for :meth:`update`.  The
        models and the mixture are innovated in one stacked pass (the mixture as row n): they
        share the measurement's rows."""
        sel, Rs = self._one._rows_of(rows, R, range_variance_m2)
        n = len(self.xs)
        pos = np.empty((n + 1, 3))
        pos[:n] = self.xs[:, :3]
        pos[n] = self._x[:3]
        hz, Hp = model.measure_and_jacobian_many(pos, p_u, R_L_C)
        y = model.residual_many(z[sel], hz[:, sel], rows)
        Hp = Hp[:, sel]  # (n + 1) x m x 3
        Ppos = np.empty((n + 1, 6, 3))  # the columns of P on the position
        Ppos[:n] = self.Ps[:, :, :3]
        Ppos[n] = self._P[:, :3]
        PHt = Ppos @ Hp.transpose(0, 2, 1)  # (n + 1) x 6 x m
        S = Hp @ PHt[:, :3] + Rs
        S_inv: FloatArray = np.asarray(np.linalg.inv(S), dtype=np.float64)
        nis = (y[:, None, :] @ S_inv @ y[:, :, None])[:, 0, 0]
        self.first_innovation_variance = float(S[n, 0, 0])
        y_combined = y[n]
        self._pending = (y[:n], S_inv[:n], PHt[:n], nis[:n], S, y_combined)
        return y_combined, S_inv[n], PHt[n], float(nis[n])

    def update(self, y: FloatArray, S_inv: FloatArray, PHt: FloatArray) -> None:
        """Fuse the frame of the last :meth:`innovation` into each model (step 3) and move the
        mode probabilities by the models' likelihoods.  ``y`` must be that call's residual."""
        pending = self._pending
        if pending is None or y is not pending[5]:
            raise RuntimeError("IMMFilter.update: call innovation() for this measurement first")
        self._pending = None
        ys, S_invs, PHts, nis, S, _ = pending
        K = PHts @ S_invs  # n x 6 x m
        self.xs = self.xs + (K @ ys[:, :, None])[:, :, 0]
        Ps = self.Ps - K @ PHts.transpose(0, 2, 1)
        self.Ps = 0.5 * (Ps + Ps.transpose(0, 2, 1))
        sign, logdet = np.linalg.slogdet(S[:-1])
        logdet = np.where(sign > 0, logdet, -math.log(1e-300))
        log_l = -0.5 * (nis + logdet)  # the models' common -m/2 log(2 pi) cancels in mu
        log_mu = np.log(np.maximum(self.mu, 1e-300)) + log_l
        mu = np.exp(log_mu - log_mu.max())
        self.mu = mu / mu.sum()
        self._combine()

    def constrain_speed(self, max_speed_m_s: float, sigma_m_s: float) -> bool:
        """The velocity pseudo-measurement on the moving models (the still one is still); it is
        not evidence for or against a mode, so ``mu`` is kept."""
        v = self.xs[1:, 3:5]
        over = np.flatnonzero(v[:, 0] ** 2 + v[:, 1] ** 2 > max_speed_m_s**2) + 1
        one = self._one
        for j in over.tolist():  # CVFilter's pseudo-measurement, on the models above the bound
            one.x, one.P = self.xs[j], self.Ps[j]
            one.constrain_speed(max_speed_m_s, sigma_m_s)
            self.xs[j], self.Ps[j] = one.x, one.P
        if len(over):
            self._combine()
        return bool(len(over))

    def forget_velocity(self, sigma_m_s: float) -> None:
        """As :meth:`CVFilter.forget_velocity`, and the modes start again from the prior."""
        self.mu = self.params.prior
        self._collapse(*velocity_forgotten(self._x, self._P, sigma_m_s))

    def inflate(self, factor: float) -> None:
        self.Ps = self.Ps * factor
        self._combine()

    @property
    def position_sigma_m(self) -> FloatArray:
        return np.sqrt(np.maximum(np.diagonal(self._P)[:3], 0.0))


__all__ = ["ContinuousCVFilter", "FixedTurnFilter", "IMMFilter", "IMMParams", "MODES", "StationaryFilter"]

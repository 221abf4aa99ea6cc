"""The stationary + constant-velocity IMM: its cycle against filterpy's IMMEstimator, its
likelihoods, and its mode probabilities on synthetic still, drifting and starting tracks."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from filterpy.kalman import IMMEstimator, KalmanFilter
from scipy.stats import multivariate_normal

from auslun_core.estimation import model
from auslun_core.estimation.ekf import CVFilter
from auslun_core.estimation.gating import RangeSource
from auslun_core.estimation.imm import FixedTurnFilter, IMMFilter, IMMParams
from auslun_core.estimation.track import BearingObservation, TrackerParams
from auslun_core.estimation.tracker import VesselTracker
from auslun_core.frames import R_L_C

P_U = np.array([0.0, 0.0, 50.0])
R4 = np.diag([1.0, 1e-6, 1e-6, 0.01])


def _filterpy_models(f: IMMFilter, dt: float) -> list[KalmanFilter]:
    """filterpy's filters of the IMM's models, with their states and motion models."""
    out = []
    for m, x, P in zip(f.models, f.xs, f.Ps, strict=True):
        kf = KalmanFilter(dim_x=6, dim_z=1)
        kf.x = x.copy()
        kf.P = P.copy()
        kf.F, kf.Q = m._transition(dt)
        out.append(kf)
    return out


def _seen(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A bearing-range measurement of position ``x`` (noise-free) and the pod looking at it."""
    d = x[:3] - P_U
    R = R_L_C(math.atan2(-d[2], math.hypot(d[0], d[1])), math.atan2(d[1], d[0]))
    h = model.measure(np.r_[x[:3], 0.0, 0.0, 0.0], P_U, R)
    return h, R


def _imm(rng: np.random.Generator) -> IMMFilter:
    x = np.array([800.0, 200.0, 0.0, 0.3, -0.2, 0.0])
    A = rng.normal(size=(6, 6))
    P = A @ A.T + np.eye(6)
    f = IMMFilter(x, P, 0.0, 0.05, IMMParams(mean_sojourn_s=30.0))
    # make the models differ, as after a few frames
    f.xs[1] = x + rng.normal(0, 2.0, 6)
    f.mu = np.array([0.3, 0.7])
    f._combine()
    return f


def test_mixing_and_prediction_match_filterpys_imm_estimator() -> None:
    """Step 1 and 2 of the cycle: each model's mixed and predicted state, and the predicted mode
    probabilities (filterpy's ``cbar``), equal IMMEstimator's for the same M."""
    f = _imm(np.random.default_rng(3))
    dt = 0.5
    M = f.params.markov(dt)
    ref = IMMEstimator(_filterpy_models(f, dt), f.mu.copy(), M)
    ref.predict()
    f.predict(dt)
    for x, P, theirs in zip(f.xs, f.Ps, ref.filters, strict=True):
        np.testing.assert_allclose(x, theirs.x, rtol=1e-10, atol=1e-9)
        np.testing.assert_allclose(P, theirs.P, rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose(f.mu, ref.cbar, rtol=1e-12)
    # the output is the mixture of the models under the predicted probabilities
    mean = f.mu @ f.xs
    np.testing.assert_allclose(f.x, mean, rtol=1e-12)


def test_update_moves_the_modes_by_each_models_gaussian_likelihood() -> None:
    """Step 3: mu_j is proportional to c_j N(y_j; 0, S_j) of each model's own innovation."""
    f = _imm(np.random.default_rng(4))
    f.predict(1.0)
    c = f.mu.copy()
    truth = f.xs[1].copy()
    truth[:2] += [3.0, -2.0]
    h, R = _seen(truth)
    z = np.array([h[0], h[1], h[2], P_U[2]])
    expected = []
    for x, P in zip(f.xs, f.Ps, strict=True):
        y, S_inv, _, _ = CVFilter(x, P, f.t_s, 0.0).innovation(z, model.FULL, P_U, R, R4)
        expected.append(multivariate_normal(mean=np.zeros(4), cov=np.linalg.inv(S_inv)).pdf(y))
    y, S_inv, PHt, _ = f.innovation(z, model.FULL, P_U, R, R4)
    f.update(y, S_inv, PHt)
    post = c * np.array(expected)
    np.testing.assert_allclose(f.mu, post / post.sum(), rtol=1e-8)


def test_update_refuses_a_residual_that_is_not_the_last_innovations() -> None:
    f = _imm(np.random.default_rng(5))
    h, R = _seen(f.x)
    z = np.array([h[0], h[1], h[2], P_U[2]])
    y, S_inv, PHt, _ = f.innovation(z, model.FULL, P_U, R, R4)
    with pytest.raises(RuntimeError, match="innovation"):
        f.update(y.copy(), S_inv, PHt)
    f.update(y, S_inv, PHt)
    with pytest.raises(RuntimeError, match="innovation"):
        f.update(y, S_inv, PHt)  # once only


def test_markov_matrix_is_identity_at_zero_step_and_mixes_towards_one_half() -> None:
    p = IMMParams(mean_sojourn_s=100.0)
    np.testing.assert_allclose(p.markov(0.0), np.eye(2))
    M = p.markov(1.0)
    np.testing.assert_allclose(M.sum(axis=1), 1.0)
    assert M[0, 1] == pytest.approx(0.5 * (1 - math.exp(-0.02)))
    np.testing.assert_allclose(p.markov(1e6), 0.5, atol=1e-9)
    with pytest.raises(ValueError, match="moving_prior"):
        IMMParams(moving_prior=1.0)
    with pytest.raises(ValueError, match="mean_sojourn_s"):
        IMMParams(mean_sojourn_s=0.0)


def _track(velocity_m_s: tuple[float, float], seconds: float, *, start_moving_s: float = 0.0,
           seed: int = 1, imm: IMMParams | None = None) -> tuple[VesselTracker, list, np.ndarray]:
    """A laser-ranged target 820 m out seen at 10 Hz (ranges at 5 Hz) for ``seconds``; it moves
    at ``velocity_m_s`` from ``start_moving_s``.  Returns the tracker, its estimates and the truth."""
    rng = np.random.default_rng(seed)
    p = TrackerParams(source=RangeSource.LASER, noise=model.NoiseParams(accel_sigma_m_s2=0.02),
                      max_speed_m_s=2.0, imm=imm or IMMParams())
    tr = VesselTracker(p)
    ests, truth = [], []
    v = np.array([*velocity_m_s, 0.0])
    for k in range(int(seconds * 10)):
        t = 0.1 * k
        pos = np.array([800.0, 200.0, 0.0]) + v * max(t - start_moving_s, 0.0)
        h, R = _seen(pos)
        obs = BearingObservation(t, P_U, R, h[1] + rng.normal(0, 1e-3), h[2] + rng.normal(0, 1e-3), True, 0.95,
                                 0.0, 0.0, True, h[0] + rng.normal(0, 1.0) if k % 2 == 0 else None, None)
        ests.append(tr.step(obs))
        truth.append(pos)
    return tr, ests, np.array(truth)


def test_a_still_target_is_found_still_and_its_prediction_stays_put() -> None:
    tr, ests, truth = _track((0.0, 0.0), 90.0)
    assert ests[-1].moving_probability is not None and ests[-1].moving_probability < 0.2
    pred = tr.predict(ests[-1].t_s + 120.0)
    assert np.hypot(*(pred.x[:2] - truth[-1][:2])) < 1.0
    # the mixture is less uncertain than the moving model alone would be
    assert pred.position_sigma_m < math.hypot(*np.sqrt(np.diagonal(tr.filter.Ps[1])[:2]))  # type: ignore[union-attr]


def test_a_drifting_target_is_found_moving_with_its_drift() -> None:
    _, ests, _ = _track((0.3, 0.4), 90.0)
    assert ests[-1].moving_probability is not None and ests[-1].moving_probability > 0.95
    np.testing.assert_allclose(ests[-1].x[3:5], [0.3, 0.4], atol=0.05)


def test_a_target_that_starts_drifting_switches_mode() -> None:
    """Still for 60 s (the still mode wins), then 0.5 m/s: within 40 s the moving mode wins."""
    _, ests, _ = _track((0.5, 0.0), 100.0, start_moving_s=60.0)
    still = [e.moving_probability for e in ests if 55.0 <= e.t_s < 60.0]
    late = [e.moving_probability for e in ests if e.t_s >= 99.0]
    assert max(still) < 0.3
    assert min(late) > 0.9


def test_a_cv_track_has_no_mode_probability() -> None:
    tr = VesselTracker(TrackerParams())
    assert tr.predict(1.0).moving_probability is None


# ---------------------------------------------------------------- three modes: a manoeuvring one
THREE = IMMParams(moving_accel_psd_m2_s3=4e-5, manoeuvre_accel_psd_m2_s3=5e-4)


def test_three_modes_mix_as_filterpys_imm_estimator() -> None:
    rng = np.random.default_rng(8)
    x = np.array([800.0, 200.0, 0.0, 0.3, -0.2, 0.0])
    A = rng.normal(size=(6, 6))
    f = IMMFilter(x, A @ A.T + np.eye(6), 0.0, 0.02, replace(THREE, mean_sojourn_s=30.0))
    f.xs[1:] = x + rng.normal(0, 2.0, (len(f.xs) - 1, 6))
    f.mu = np.array([0.2, 0.5, 0.3])
    f._combine()
    dt = 0.5
    M = f.params.markov(dt)
    assert M.shape == (3, 3)
    np.testing.assert_allclose(M.sum(axis=1), 1.0)
    ref = IMMEstimator(_filterpy_models(f, dt), f.mu.copy(), M)
    ref.predict()
    f.predict(dt)
    for x, P, theirs in zip(f.xs, f.Ps, ref.filters, strict=True):
        np.testing.assert_allclose(x, theirs.x, rtol=1e-10, atol=1e-9)
        np.testing.assert_allclose(P, theirs.P, rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose(f.mu, ref.cbar, rtol=1e-12)
    assert f.params.modes == ("stationary", "moving", "manoeuvring")
    assert f.moving_probability == pytest.approx(1.0 - f.mu[0])


def test_the_markov_chain_of_n_modes_leaves_each_at_the_sojourn_rate() -> None:
    p = replace(THREE, mean_sojourn_s=100.0)
    M = p.markov(1.0)
    # leaving a mode in a short step: about dt / tau, shared alike by the two others
    assert 1.0 - M[0, 0] == pytest.approx(0.01, rel=0.01)
    assert M[0, 1] == pytest.approx(M[0, 2])
    np.testing.assert_allclose(p.markov(0.0), np.eye(3))
    np.testing.assert_allclose(p.markov(1e6), 1.0 / 3.0, atol=1e-9)
    np.testing.assert_allclose(THREE.prior, [0.5, 0.25, 0.25])


def _turning(seconds: float, turn_deg_s: float, seed: int = 4) -> tuple[list, np.ndarray]:
    """A target 820 m out drifting 0.8 m/s and turning at ``turn_deg_s``, seen as in
    :func:`_track`, with a range every 5 s only (as from revisits): the estimates and the
    final mode probabilities."""
    rng = np.random.default_rng(seed)
    p = TrackerParams(source=RangeSource.LASER, noise=model.NoiseParams(accel_sigma_m_s2=0.02),
                      max_speed_m_s=2.0, imm=THREE)
    tr = VesselTracker(p)
    ests = []
    pos = np.array([800.0, 200.0, 0.0])
    heading = 0.3
    for k in range(int(seconds * 10)):
        t = 0.1 * k
        heading += math.radians(turn_deg_s) * 0.1
        pos = pos + 0.1 * 0.8 * np.array([math.cos(heading), math.sin(heading), 0.0])
        h, R = _seen(pos)
        ranged = k < 20 or k % 50 == 0
        obs = BearingObservation(t, P_U, R, h[1] + rng.normal(0, 1e-3), h[2] + rng.normal(0, 1e-3), True, 0.95,
                                 0.0, 0.0, True, h[0] + rng.normal(0, 1.0) if ranged else None, None)
        ests.append(tr.step(obs))
    assert isinstance(tr.filter, IMMFilter)
    return ests, tr.filter.mu.copy()


def test_a_turning_target_is_given_to_the_manoeuvring_mode_and_a_straight_drift_is_not() -> None:
    turning, mu_turning = _turning(240.0, 1.0)
    straight, mu_straight = _turning(240.0, 0.0)
    for ests in (turning, straight):
        assert ests[-1].moving_probability is not None and ests[-1].moving_probability > 0.95
    assert mu_turning[2] > 0.5 > mu_straight[2]


# ---------------------------------------------------------------- fixed-rate turning modes
#: a bank of turning modes as the mission's target has (values of this test's own)
BANK = replace(THREE, turn_rates_rad_s=tuple(math.radians(w) for w in (0.3, -0.3, 0.9, -0.9)))


def test_a_fixed_turn_model_predicts_a_circle_exactly() -> None:
    """The coordinated-turn transition carries a vessel on its circle: 1 m/s turning 0.5 deg/s
    for 200 s, in one step and in 400, lands where the circle says (centre at the velocity's
    left, radius v / w), its velocity rotated by w t."""
    w = math.radians(0.5)
    x = np.array([100.0, 50.0, 0.0, 1.0, 0.0, 0.0])
    f = FixedTurnFilter(x, np.eye(6), 0.0, 1e-9, w)
    F, _ = f._transition(200.0)
    r = 1.0 / w
    expected = [100.0 + r * math.sin(w * 200.0), 50.0 + r * (1.0 - math.cos(w * 200.0))]
    np.testing.assert_allclose((F @ x)[:2], expected, atol=1e-9)
    np.testing.assert_allclose((F @ x)[3:5], [math.cos(w * 200.0), math.sin(w * 200.0)], atol=1e-12)
    F_step, _ = f._transition(0.5)
    np.testing.assert_allclose(np.linalg.matrix_power(F_step, 400) @ x, F @ x, atol=1e-8)
    # a right turn mirrors it
    F_right, _ = FixedTurnFilter(x, np.eye(6), 0.0, 1e-9, -w)._transition(200.0)
    np.testing.assert_allclose((F_right @ x)[1], 50.0 - (expected[1] - 50.0), atol=1e-9)


def test_turning_modes_mix_and_predict_as_filterpys_imm_estimator() -> None:
    rng = np.random.default_rng(9)
    x = np.array([800.0, 200.0, 0.0, 0.6, -0.4, 0.0])
    A = rng.normal(size=(6, 6))
    f = IMMFilter(x, A @ A.T + np.eye(6), 0.0, 0.02, replace(BANK, mean_sojourn_s=30.0))
    assert len(f.models) == 7
    assert f.params.modes[3:] == ("turning +0.30 deg/s", "turning -0.30 deg/s", "turning +0.90 deg/s",
                                  "turning -0.90 deg/s")
    f.xs[1:] = x + rng.normal(0, 2.0, (len(f.xs) - 1, 6))
    f.mu = rng.dirichlet(np.ones(7))
    f._combine()
    M = f.params.markov(2.0)
    ref = IMMEstimator(_filterpy_models(f, 2.0), f.mu.copy(), M)
    ref.predict()
    f.predict(2.0)
    for x, P, theirs in zip(f.xs, f.Ps, ref.filters, strict=True):
        np.testing.assert_allclose(x, theirs.x, rtol=1e-10, atol=1e-9)
        np.testing.assert_allclose(P, theirs.P, rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose(f.mu, ref.cbar, rtol=1e-12)


def _turning_track(imm: IMMParams, turn_deg_s: float, seconds: float = 300.0, seed: int = 5,
                   ahead_s: float = 60.0) -> tuple[float, np.ndarray]:
    """A target 820 m out at 0.8 m/s turning at ``turn_deg_s``, its bearings at 10 Hz and a
    range every 5 s; returns how far its prediction ``ahead_s`` after the last frame lands from
    where it is then, and the final mode probabilities."""
    rng = np.random.default_rng(seed)
    p = TrackerParams(source=RangeSource.LASER, noise=model.NoiseParams(accel_sigma_m_s2=0.02),
                      max_speed_m_s=2.0, imm=imm)
    tr = VesselTracker(p)
    pos, heading, w, dt = np.array([800.0, 200.0, 0.0]), 0.3, math.radians(turn_deg_s), 0.1
    t = 0.0
    for k in range(int(seconds / dt)):
        t = dt * k
        h, R = _seen(pos)
        ranged = k < 20 or k % 50 == 0
        tr.step(BearingObservation(t, P_U, R, h[1] + rng.normal(0, 1e-3), h[2] + rng.normal(0, 1e-3), True, 0.95,
                                   0.0, 0.0, True, h[0] + rng.normal(0, 1.0) if ranged else None, None))
        heading += w * dt
        pos = pos + dt * 0.8 * np.array([math.cos(heading), math.sin(heading), 0.0])
    for _ in range(int(ahead_s / dt) - 1):
        heading += w * dt
        pos = pos + dt * 0.8 * np.array([math.cos(heading), math.sin(heading), 0.0])
    pred = tr.predict(t + ahead_s)
    assert isinstance(tr.filter, IMMFilter)
    return float(np.hypot(*(pred.x[:2] - pos[:2]))), tr.filter.mu.copy()


@pytest.mark.parametrize("turn_deg_s", [0.5, -0.5, 0.2])
def test_turning_modes_follow_a_turn_the_constant_velocity_modes_lag(turn_deg_s: float) -> None:
    """A minute's prediction of a turning vessel: the constant-velocity modes alone lag the turn
    (the velocity they carry is the mean of the last minute's), the bank's turning modes follow
    it, including a rate between its own (0.5 deg/s between 0.3 and 0.9) and one below them."""
    without, _ = _turning_track(THREE, turn_deg_s)
    with_bank, mu = _turning_track(BANK, turn_deg_s)
    assert with_bank < 0.5 * without
    # the turn's direction is found: the modes turning its way hold most of the probability
    left = mu[3] + mu[5]
    right = mu[4] + mu[6]
    assert (left > 0.6) if turn_deg_s > 0 else (right > 0.6)


def test_turning_modes_leave_a_straight_drift_straight() -> None:
    without, _ = _turning_track(THREE, 0.0)
    with_bank, mu = _turning_track(BANK, 0.0)
    assert with_bank < max(2.0 * without, 3.0)
    assert mu[3:].sum() < 0.5


def test_turn_rates_must_be_finite_and_not_zero() -> None:
    for bad in ((0.0,), (math.inf,), (math.nan,)):
        with pytest.raises(ValueError, match="turn_rates_rad_s"):
            IMMParams(turn_rates_rad_s=bad)


def test_the_turning_modes_are_one_kind_of_motion_in_the_prior_and_the_chain() -> None:
    """Four turning rates are not four times as likely as a straight drift: the prior gives
    the still mode 1 - moving_prior and the moving kinds (moving, manoeuvring, turning) a third
    of the rest each, the turning kind's third shared by its rates; the chain leaves each kind
    at the sojourn rate towards the kinds alike."""
    p = replace(BANK, mean_sojourn_s=100.0)
    np.testing.assert_allclose(p.prior, [0.5, 1 / 6, 1 / 6] + [1 / 24] * 4)
    M = p.markov(1.0)
    np.testing.assert_allclose(M.sum(axis=1), 1.0)
    # leaving the still mode in a short step: about dt / tau, shared by the three other kinds
    assert 1.0 - M[0, 0] == pytest.approx(0.01, rel=0.01)
    assert M[0, 1] == pytest.approx(M[0, 2]) == pytest.approx(M[0, 3:].sum())
    # a long time on, the chain forgets where it was: every row is the kinds' shares
    np.testing.assert_allclose(p.markov(1e6), np.tile([0.25, 0.25, 0.25] + [1 / 16] * 4, (7, 1)), atol=1e-9)
    np.testing.assert_allclose(p.markov(0.0), np.eye(7))


def test_the_speed_bound_constrains_each_moving_model_above_it_and_no_other() -> None:
    """The velocity pseudo-measurement reaches the moving models whose speed exceeds the bound,
    as CVFilter's on each; the still model, the models within the bound and mu are kept."""
    rng = np.random.default_rng(12)
    x = np.array([800.0, 200.0, 0.0, 0.0, 0.0, 0.0])
    A = rng.normal(size=(6, 6))
    f = IMMFilter(x, A @ A.T + np.eye(6), 0.0, 0.02, replace(BANK, mean_sojourn_s=30.0))
    f.xs[1:, 3:5] = [[0.5, 0.0], [3.0, 1.0], [0.0, -0.9], [2.5, 2.5], [0.1, 0.1], [-4.0, 0.0]]
    f.mu = rng.dirichlet(np.ones(7))
    f._combine()
    before_xs, before_Ps, mu = f.xs.copy(), f.Ps.copy(), f.mu.copy()
    assert f.constrain_speed(1.5, 0.1)
    for j in range(7):
        expected = CVFilter(before_xs[j], before_Ps[j], 0.0, 0.0)
        applied = j > 0 and expected.constrain_speed(1.5, 0.1)
        assert applied == (j in (2, 4, 6))
        np.testing.assert_allclose(f.xs[j], expected.x, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(f.Ps[j], expected.P, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(f.mu, mu)
    np.testing.assert_allclose(f.x, mu @ f.xs, rtol=1e-12)
    # all within the bound now (or still): nothing more to do
    f.xs[1:, 3:5] = 0.2
    assert not f.constrain_speed(1.5, 0.1)

"""The turn-rate state of the constant-velocity filter (:mod:`auslun_core.estimation.turn`)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from auslun_core.estimation import TrackerParams, VesselTracker, model
from auslun_core.estimation.ekf import CVFilter
from auslun_core.estimation.track import BearingObservation
from auslun_core.estimation.turn import TurnFilter, TurnParams
from auslun_core.frames import R_L_C

D = math.radians


def _spd(n: int, rng: np.random.Generator) -> np.ndarray:
    A = rng.standard_normal((n, n))
    return A @ A.T + np.eye(n)


# ============================================================================ the filter


def test_at_zero_turn_rate_without_its_uncertainty_the_prediction_is_the_constant_velocity_one():
    rng = np.random.default_rng(3)
    x = np.array([800.0, 40.0, 0.0, -3.0, 2.0, 0.0])
    P = _spd(6, rng)
    cv = CVFilter(x, P, 0.0, 1.0)
    tf = TurnFilter(x, P, 0.0, 1.0, TurnParams(turn_rate_sigma_rad_s=1e-12))  # omega = 0, all but exactly
    for t in (0.1, 0.2, 0.35, 2.0, 9.0):  # one step and, past max_step_s, several
        cv.predict(t)
        tf.predict(t)
    np.testing.assert_allclose(tf.x, cv.x, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(tf.P, cv.P, rtol=1e-10, atol=1e-9)


def test_turn_rate_uncertainty_only_adds_to_the_constant_velocity_covariance():
    rng = np.random.default_rng(4)
    x = np.array([800.0, 40.0, 0.0, -3.0, 2.0, 0.0])
    P = _spd(6, rng)
    cv = CVFilter(x, P, 0.0, 1.0)
    tf = TurnFilter(x, P, 0.0, 1.0)
    cv.predict(5.0)
    tf.predict(5.0)
    extra = np.linalg.eigvalsh(tf.P - cv.P)
    assert extra.min() > -1e-9
    # a 1 deg/s sigma at 3.6 m/s over 5 s: (v sigma T^2 / 2)^2 = 0.6 m^2 across the track, not nothing
    assert extra.max() > 0.4


def test_a_known_turn_is_predicted_along_the_circle():
    """omega known (no uncertainty, tau long): 30 s in frame steps and in one long step both
    end on the circle the vessel sails."""
    v, w = 5.0, D(2.0)
    x = np.array([0.0, 0.0, 0.0, v, 0.0, 0.0])
    T = 30.0
    truth = np.array([v / w * math.sin(w * T), v / w * (1.0 - math.cos(w * T))])
    for steps in (np.arange(1, 301) * 0.1, [T]):
        f = TurnFilter(x, np.eye(6), 0.0, 1.0, TurnParams(correlation_s=1e9))
        f.X[6] = w
        for t in steps:
            f.predict(float(t))
        np.testing.assert_allclose(f.x[:2], truth, atol=1e-6)
        np.testing.assert_allclose(math.hypot(f.x[3], f.x[4]), v, rtol=1e-12)
        assert f.turn_rate_rad_s == pytest.approx(w)
    # the constant-velocity prediction is 70+ m off the circle: the test can tell them apart
    assert math.hypot(v * T - truth[0], truth[1]) > 70.0


def test_the_turn_rate_relaxes_towards_zero_and_its_sigma_stays_stationary():
    p = TurnParams()
    f = TurnFilter(np.array([500.0, 0.0, 0.0, 4.0, 0.0, 0.0]), np.eye(6), 0.0, 1.0, p)
    f.X[6] = D(2.0)
    f.PX[6, 6] = 0.0
    f.predict(p.correlation_s)
    assert f.turn_rate_rad_s == pytest.approx(D(2.0) * math.exp(-1.0), rel=1e-9)
    f.predict(20.0 * p.correlation_s)
    assert abs(f.turn_rate_rad_s) < 1e-6
    assert f.turn_rate_sigma_rad_s == pytest.approx(p.turn_rate_sigma_rad_s, rel=1e-6)


def test_the_bearing_only_fast_path_is_the_general_innovation():
    rng = np.random.default_rng(5)
    R = model.NoiseParams().R(True)
    for _ in range(50):
        x = np.array([rng.uniform(100, 1500), rng.uniform(-300, 300), rng.normal(0, 0.2), *rng.normal(0, 3, 3)])
        f = TurnFilter(x, _spd(6, rng), 0.0, 1.0)
        f.X[6] = rng.normal(0, 0.02)
        f.predict(0.1)  # omega correlated with the rest
        p_u = np.array([0.0, 0.0, 7.5]) + rng.normal(0, 1, 3)
        Rc = R_L_C(rng.uniform(0, 0.2), math.atan2(x[1], x[0]) + rng.normal(0, 0.05))
        z = np.array([np.nan, rng.normal(0, 0.05), rng.normal(0, 0.05), 7.5 + rng.normal(0, 1)])
        fast = f.innovation(z, model.BEARING_ONLY, p_u, Rc, R)
        hz, Hp = model.measure_and_jacobian(f.X, p_u, Rc)
        y = model.residual(z[1:], hz[1:], model.BEARING_ONLY)
        PHt = f.PX[:, :3] @ Hp[1:].T
        S = Hp[1:] @ PHt[:3] + R[1:, 1:]
        S_inv = np.linalg.inv(S)
        for a, b in zip(fast, (y, S_inv, PHt, float(y @ S_inv @ y)), strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-8, atol=1e-12)
        assert f.first_innovation_variance == pytest.approx(S[0, 0])


def test_assigning_the_covariance_from_outside_decorrelates_the_turn_rate():
    f = TurnFilter(np.array([500.0, 0.0, 0.0, 4.0, 0.0, 0.0]), np.eye(6), 0.0, 1.0)
    f.predict(3.0)
    assert abs(f.PX[6, 4]) > 0
    w_var = f.PX[6, 6]
    f.P = np.eye(6) * 4.0
    assert np.all(f.PX[6, :6] == 0.0) and np.all(f.PX[:6, 6] == 0.0)
    assert f.PX[6, 6] == w_var
    snap = f.snapshot()
    f.predict(4.0)
    f.restore(snap)
    np.testing.assert_array_equal(f.PX, snap[1])


@pytest.mark.parametrize("kw", [{"turn_rate_sigma_rad_s": 0.0}, {"correlation_s": -1.0},
                                {"max_step_s": math.inf}])
def test_turn_params_refuse_bad_values(kw):
    with pytest.raises(ValueError):
        TurnParams(**kw)


def test_paper_faithful_and_imm_tracks_have_no_turn_state():
    assert TrackerParams().paper_faithful().turn is None
    assert isinstance(_track(TrackerParams(), _run(0.0, seed=1)[0][:30]).filter, TurnFilter)
    assert type(_track(replace(TrackerParams(), turn=None), _run(0.0, seed=1)[0][:30]).filter) is CVFilter


# ============================================================================ in the tracker

OUTAGES_S = ((40.0, 56.0), (80.0, 96.0))  # two 16 s datalink outages


def _run(omega_rad_s: float, seed: int, speed_m_s: float = 5.0,
         duration_s: float = 130.0) -> tuple[list[BearingObservation], np.ndarray]:
    """A USV 900 m out sailing at ``speed_m_s`` and turning at ``omega_rad_s`` across the line
    of sight, seen from a 7.5 m hover at 10 Hz: bearings with the paper's noise on every frame,
    quantized datalink ranges at 1 Hz except in :data:`OUTAGES_S`.  The frames and the true
    horizontal positions."""
    rng = np.random.default_rng(seed)
    noise = model.NoiseParams()
    p_u = np.array([0.0, 0.0, 7.5])
    t = np.arange(int(duration_s * 10) + 1) * 0.1
    heading0 = D(100.0)
    hd = heading0 + omega_rad_s * t
    p0 = np.array([900.0, -60.0])
    if omega_rad_s == 0.0:
        xy = p0 + speed_m_s * np.column_stack([np.cos(hd), np.sin(hd)]) * t[:, None]
    else:
        xy = p0 + speed_m_s / omega_rad_s * np.column_stack(
            [np.sin(hd) - math.sin(heading0), math.cos(heading0) - np.cos(hd)])
    obs = []
    for k, tk in enumerate(t):
        Rc = R_L_C(D(0.5), math.atan2(xy[k, 1], xy[k, 0]) + rng.normal(0, D(0.3)))  # the pod roughly on it
        xk = np.array([xy[k, 0], xy[k, 1], 0.0, 0.0, 0.0, 0.0])
        z = model.measure(xk, p_u, Rc)
        rho = None
        if k % 10 == 0 and not any(a <= tk < b for a, b in OUTAGES_S):
            rho = float(np.round((z[0] + rng.normal(0, noise.range_sigma_m)) / noise.datalink_quantum_m)
                        * noise.datalink_quantum_m)
        obs.append(BearingObservation(float(tk), p_u, Rc, float(z[1] + rng.normal(0, noise.azimuth_sigma_rad)),
                                      float(z[2] + rng.normal(0, noise.elevation_sigma_rad)), True, 0.9, 0.0, 0.0,
                                      datalink_range_m=rho))
    return obs, xy


def _track(params: TrackerParams, obs: list[BearingObservation]) -> VesselTracker:
    tr = VesselTracker(params)
    for o in obs:
        tr.step(o)
    return tr


def _outage_errors(params: TrackerParams, omega_rad_s: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Horizontal error and sigma on the frames of the outages."""
    obs, xy = _run(omega_rad_s, seed)
    tr = VesselTracker(params)
    ests = [tr.step(o) for o in obs]
    t = np.array([o.t_s for o in obs])
    inside = np.zeros(len(t), bool)
    for a, b in OUTAGES_S:
        inside |= (t >= a) & (t < b)
    X = np.array([e.x for e in ests])
    err = np.hypot(X[:, 0] - xy[:, 0], X[:, 1] - xy[:, 1])
    sigma = np.array([e.position_sigma_m for e in ests])
    assert np.all(np.isfinite(err[inside]))
    return err[inside], sigma[inside]


@pytest.mark.parametrize("seed", [1, 2, 3])
@pytest.mark.parametrize("omega_deg_s", [1.5, -2.0])
def test_a_usv_turning_through_range_outages_stays_on_its_turn(seed, omega_deg_s):
    """On bearings alone the constant-velocity model keeps the radial velocity of the last
    range and runs off the turn; with the turn rate the error in the outages is less than
    half of it (2-7 m against 7-12 m RMSE here), and stays within 2.5 sigma."""
    ours = TrackerParams()
    err, sigma = _outage_errors(ours, D(omega_deg_s), seed)
    err_cv, _ = _outage_errors(replace(ours, turn=None), D(omega_deg_s), seed)
    rmse, rmse_cv = math.sqrt(np.mean(err**2)), math.sqrt(np.mean(err_cv**2))
    assert rmse < 0.6 * rmse_cv
    assert np.max(err) < 0.67 * np.max(err_cv)
    assert np.max(err / sigma) < 2.5


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_a_straight_run_through_range_outages_pays_a_bounded_price_for_the_turn_rate(seed):
    """The price of the turn rate: on a straight run its estimate wanders (a few tenths of a
    deg/s) and the prediction through an outage curves a little (here 15-20 % more RMSE in the
    outages than the constant-velocity model's, 6-9 m against 5-8 m); the track stays
    consistent."""
    ours = TrackerParams()
    err, sigma = _outage_errors(ours, 0.0, seed)
    err_cv, _ = _outage_errors(replace(ours, turn=None), 0.0, seed)
    assert math.sqrt(np.mean(err**2)) < 1.3 * math.sqrt(np.mean(err_cv**2))
    assert np.max(err / sigma) < 2.5


def test_a_prediction_over_hours_is_bounded_in_cost_and_ends_straight():
    """A vessel out of view for ten days: the mean is integrated in at most 1000 steps, omega
    has relaxed to nothing, and the track moves on as a constant-velocity one from where the
    turn left it (finite, and its covariance still symmetric)."""
    import time

    f = TurnFilter(np.array([500.0, 0.0, 0.0, 4.0, 0.0, 0.0]), np.eye(6), 0.0, 1.0)
    f.X[6] = D(1.0)
    t0 = time.process_time()
    f.predict(864_000.0)  # ten days: 864,000 steps of max_step_s uncapped
    assert time.process_time() - t0 < 0.5
    assert abs(f.turn_rate_rad_s) < 1e-12
    assert np.all(np.isfinite(f.PX)) and np.allclose(f.PX, f.PX.T, rtol=1e-9, atol=1e-12 * np.abs(f.PX).max())
    x_then = f.x.copy()
    f.predict(864_000.0 + 100.0)
    np.testing.assert_allclose(f.x[:2], x_then[:2] + 100.0 * x_then[3:5], rtol=1e-9)


def test_the_innovation_follows_a_measurement_noise_that_changes_between_frames():
    """R is the caller's on every call (a bearing averaged over n frames has 1/n of the angle
    variances): neither path may keep the first one it saw."""
    rng = np.random.default_rng(8)
    R1 = model.NoiseParams().R(True)
    R4 = R1.copy()
    R4[1:, 1:] /= 4.0
    x = np.array([900.0, 50.0, 0.0, 2.0, -3.0, 0.0])
    p_u = np.array([0.0, 0.0, 7.5])
    Rc = R_L_C(D(0.5), math.atan2(x[1], x[0]))
    zb = np.array([np.nan, 0.01, 0.002, 7.5])
    zf = np.array([905.0, 0.01, 0.002, 7.5])
    f = TurnFilter(x, _spd(6, rng), 0.0, 1.0)
    for rows, z in ((model.BEARING_ONLY, zb), (model.FULL, zf)):
        n1 = f.innovation(z, rows, p_u, Rc, R1)[3]
        n4 = f.innovation(z, rows, p_u, Rc, R4)[3]
        assert f.innovation(z, rows, p_u, Rc, R1)[3] == pytest.approx(n1)
        assert n4 != pytest.approx(n1, rel=1e-3)

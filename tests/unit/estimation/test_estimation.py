"""Unit tests of the gated bearing-range estimator (paper section "Vision-Ranging Localization":
eqs. target_camera_position, target_inertial_position, measurement_function, camera_coordinate,
state_vector, process_model, estimator_prediction, estimator_update, target_measurement_condition,
usv_measurement_condition) and of its lifecycle, schedules, baselines and bound.

Conventions: local ENU; camera FLU with x the optical axis; pod pitch positive down, yaw positive
left; azimuth alpha positive left, elevation epsilon positive down; radians.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import replace

import numpy as np
import pytest

from auslun_core.cli.bench.estimation import fused_rows, simulate_runs
from auslun_core.estimation import (
    DirectConversion,
    GateParams,
    MeanFilter,
    NoiseParams,
    RangeSource,
    Reason,
    TrackerParams,
    VesselTracker,
    model,
)
from auslun_core.estimation.ekf import CVFilter
from auslun_core.estimation.gating import FrameCue, bearing_gate, range_gate
from auslun_core.estimation.pcrlb import pcrlb
from auslun_core.estimation.tracker import BearingObservation, initial_state
from auslun_core.frames import R_L_C, wrap_angle_rad
from auslun_core.measlog import observations
from auslun_core.sim.measurement_chain import ChainParams, simulate_run

D = math.radians
SIG = D(0.71)  # the paper's bearing sigma (NoiseParams default)
SIG_H = 2.24  # the paper's altitude sigma (NoiseParams default)

#: a measurement chain without outliers, dropouts, missed detections, low confidence or range gaps
CLEAN = ChainParams(outlier_rate_hz=0.0, dropout_rate_hz=0.0, detection_prob=1.0, low_confidence_prob=0.0,
                    range_gap_prob=0.0)


def random_pose(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A random UAV position and camera rotation (UAV attitude times pod angles)."""
    p_u = np.array([rng.uniform(-50, 50), rng.uniform(-50, 50), rng.uniform(2, 60)])
    R = R_L_C(rng.uniform(-0.5, 1.5), rng.uniform(-math.pi, math.pi), rng.uniform(-0.3, 0.3),
              rng.uniform(-0.3, 0.3), rng.uniform(-math.pi, math.pi))
    return p_u, R


def state_at(p_u: np.ndarray, R: np.ndarray, pc: np.ndarray, v: np.ndarray | None = None) -> np.ndarray:
    """The state whose camera-frame position is ``pc``."""
    return np.concatenate([p_u + R @ pc, np.zeros(3) if v is None else v])


def h_err(run, ests) -> np.ndarray:
    X = np.array([e.x for e in ests])
    return np.hypot(X[:, 0] - run.truth_xyz_m[:, 0], X[:, 1] - run.truth_xyz_m[:, 1])


# ============================================================================ 1. measurement model
def test_conversion_then_measure_round_trips_on_random_poses():
    rng = np.random.default_rng(101)
    for _ in range(300):
        p_u, R = random_pose(rng)
        rho, a, e = rng.uniform(5, 2000), rng.uniform(-1.2, 1.2), rng.uniform(-1.2, 1.2)
        p = model.bearing_range_to_local(rho, a, e, p_u, R)
        z = model.measure(np.concatenate([p, rng.normal(0, 3, 3)]), p_u, R)
        np.testing.assert_allclose(z[:3], [rho, a, e], rtol=1e-10, atol=1e-10)
        assert z[3] == pytest.approx(p_u[2] - p[2], abs=1e-9)
        # the conversion is a point at distance rho from the camera
        assert np.linalg.norm(p - p_u) == pytest.approx(rho, rel=1e-12)


def test_hand_example_pod_45_deg_down_from_10_m():
    p_u = np.array([0.0, 0.0, 10.0])
    R = R_L_C(D(45), 0.0)  # level UAV, pod pitch 45 deg down, yaw 0
    p = model.bearing_range_to_local(10 * math.sqrt(2), 0.0, 0.0, p_u, R)
    np.testing.assert_allclose(p, [10.0, 0.0, 0.0], atol=1e-12)
    z = model.measure(np.array([10.0, 0.0, 0.0, 1.0, 2.0, 3.0]), p_u, R)
    np.testing.assert_allclose(z, [10 * math.sqrt(2), 0.0, 0.0, 10.0], atol=1e-12)


def test_hand_example_off_axis_bearings():
    # pod pitch 45 deg down: a point 10 m north of (10, 0, 0) is left of the optical axis
    # p_C = R^T (10, 10, -10) = (10 sqrt2, 10, 0): alpha = atan(10 / 10 sqrt2), epsilon = 0
    p_u = np.array([0.0, 0.0, 10.0])
    z = model.measure(np.array([10.0, 10.0, 0.0, 0, 0, 0]), p_u, R_L_C(D(45), 0.0))
    np.testing.assert_allclose(z, [math.sqrt(300.0), math.atan(1 / math.sqrt(2)), 0.0, 10.0], atol=1e-12)


def test_vessel_left_of_the_optical_axis_has_positive_alpha():
    # pod looking north (yaw +90 deg, level): left is west (-x)
    p_u = np.array([0.0, 0.0, 10.0])
    R = R_L_C(0.0, D(90))
    z = model.measure(np.array([-20.0, 100.0, 10.0, 0, 0, 0]), p_u, R)
    assert z[1] == pytest.approx(math.atan(0.2), abs=1e-12)
    assert z[1] > 0
    z = model.measure(np.array([20.0, 100.0, 10.0, 0, 0, 0]), p_u, R)
    assert z[1] == pytest.approx(-math.atan(0.2), abs=1e-12)


def test_vessel_below_the_optical_axis_has_positive_epsilon():
    p_u = np.array([0.0, 0.0, 10.0])
    R = R_L_C(0.0, D(90))  # level camera looking north
    z = model.measure(np.array([0.0, 100.0, 0.0, 0, 0, 0]), p_u, R)
    assert z[2] == pytest.approx(math.atan(0.1), abs=1e-12)
    assert z[2] > 0
    assert z[3] == pytest.approx(10.0)
    # and the direct conversion puts a positive elevation below the axis
    p = model.bearing_range_to_local(100.0, 0.0, D(5), p_u, R)
    assert p[2] < p_u[2]
    p = model.bearing_range_to_local(100.0, D(5), 0.0, p_u, R)
    assert p[0] < 0  # positive alpha is to the left (west when looking north)


# ============================================================================ 2. Jacobians
def fd_measure_jacobian(x: np.ndarray, p_u: np.ndarray, R: np.ndarray, h: float = 1e-4) -> np.ndarray:
    """Central finite differences of ``measure``, angle differences wrapped."""
    J = np.zeros((4, 6))
    for j in range(6):
        dx = np.zeros(6)
        dx[j] = h
        d = model.measure(x + dx, p_u, R) - model.measure(x - dx, p_u, R)
        d[1] = wrap_angle_rad(float(d[1]))
        d[2] = wrap_angle_rad(float(d[2]))
        J[:, j] = d / (2 * h)
    return J


def jacobian_cases() -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(202)
    cases = []
    for k in range(200):
        p_u, R = random_pose(rng)
        if k % 4 == 0:  # pod yaw near +-180 deg
            R = R_L_C(rng.uniform(-0.2, 0.6), rng.choice([-1, 1]) * (math.pi - rng.uniform(0, 1e-3)),
                      rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1))
        # mostly in front of the camera; some behind it (alpha and epsilon near +-pi)
        rng_m = rng.uniform(20, 1500)
        a, e = rng.uniform(-1.3, 1.3), rng.uniform(-1.3, 1.3)
        pc = rng_m * np.array([math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), -math.sin(e)])
        if k % 5 == 0:
            pc[0] = -pc[0]
        cases.append((state_at(p_u, R, pc, rng.normal(0, 5, 3)), p_u, R))
    # straddling the atan2 branch cut: behind the camera with y_c, z_c within the FD step of 0
    p_u, R = np.array([0.0, 0.0, 7.5]), R_L_C(0.01, math.pi - 1e-4)
    cases.append((state_at(p_u, R, np.array([-300.0, 2e-5, -1e-5])), p_u, R))
    cases.append((state_at(p_u, R, np.array([-300.0, -2e-5, 1e-5])), p_u, R))
    return cases


def test_fd_helper_detects_a_wrong_jacobian():
    # the finite-difference check must be able to fail: a sign error in the elevation row shows
    x, p_u, R = jacobian_cases()[1]
    H = model.jacobian(x, p_u, R)
    H[2] = -H[2]
    assert not np.allclose(H, fd_measure_jacobian(x, p_u, R), rtol=1e-5, atol=1e-9)


_CASES: list | None = None


def jacobian_cases_cached():
    global _CASES
    if _CASES is None:
        _CASES = jacobian_cases()
    return _CASES


def test_jacobian_matches_finite_differences():
    for x, p_u, R in jacobian_cases_cached():
        H = model.jacobian(x, p_u, R)
        H_fd = fd_measure_jacobian(x, p_u, R)
        np.testing.assert_allclose(H, H_fd, rtol=0, atol=1e-6 * np.abs(H_fd).max() + 1e-9)
        np.testing.assert_array_equal(H[:, 3:], 0.0)  # velocity columns
        np.testing.assert_array_equal(H[3], [0, 0, -1, 0, 0, 0])  # h = p_u,z - z


def test_branch_cut_cases_really_straddle_the_cut():
    # the two last cases: the raw alpha/epsilon jump by ~2 pi across the FD step
    for x, p_u, R in jacobian_cases_cached()[-2:]:
        dx = np.zeros(6)
        dx[:3] = R @ np.array([0.0, 1e-4, -1e-4])
        d = model.measure(x + dx, p_u, R) - model.measure(x - dx, p_u, R)
        assert abs(d[1]) > 6 or abs(d[2]) > 6


def test_measure_and_jacobian_agrees_with_measure_and_jacobian():
    for x, p_u, R in jacobian_cases_cached():
        hz, Hp = model.measure_and_jacobian(x, p_u, R)
        np.testing.assert_allclose(hz, model.measure(x, p_u, R), rtol=1e-13, atol=1e-12)
        assert Hp.shape == (4, 3)
        np.testing.assert_allclose(Hp, model.jacobian(x, p_u, R)[:, :3], rtol=1e-12, atol=1e-15)
        H_fd = fd_measure_jacobian(x, p_u, R)
        np.testing.assert_allclose(Hp, H_fd[:, :3], rtol=0, atol=1e-6 * np.abs(H_fd).max() + 1e-9)


def test_measure_and_jacobian_many_agrees_with_measure_and_jacobian_per_position():
    """The IMM's stacked form: each row of n positions as the single-position function."""
    cases = jacobian_cases_cached()
    for x, p_u, R in cases:
        xs = np.array([x[:3], x[:3] + [30.0, -20.0, 0.0], x[:3] + [-15.0, 40.0, 1.0]])
        hz, Hp = model.measure_and_jacobian_many(xs, p_u, R)
        assert hz.shape == (3, 4) and Hp.shape == (3, 4, 3)
        for k, pos in enumerate(xs):
            h1, H1 = model.measure_and_jacobian(np.r_[pos, 0.0, 0.0, 0.0], p_u, R)
            np.testing.assert_allclose(hz[k], h1, rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(Hp[k], H1, rtol=1e-10, atol=1e-14)


@pytest.mark.parametrize("rows", [model.FULL, model.BEARING_ONLY, model.RANGE_ONLY, (1, 3), (0, 2)])
def test_residual_many_is_the_residual_of_each_row_with_its_angles_wrapped(rows):
    """The stacked residual, on predictions whose angles lie across the +-pi cut from z's."""
    rng = np.random.default_rng(11)
    z = np.array([900.0, math.pi - 0.01, -(math.pi - 0.02), 50.0])[list(rows)]
    hz = np.column_stack([rng.uniform(800, 1000, 5), rng.uniform(-math.pi, math.pi, 5),
                          rng.uniform(-math.pi, math.pi, 5), rng.uniform(40, 60, 5)])[:, list(rows)]
    y = model.residual_many(z, hz, rows)
    for k in range(len(hz)):
        np.testing.assert_allclose(y[k], model.residual(z, hz[k], rows), rtol=0, atol=1e-12)
    angle_cols = [k for k, r in enumerate(rows) if r in (1, 2)]
    assert np.all(np.abs(y[:, angle_cols]) <= math.pi)

def test_conversion_jacobian_matches_finite_differences():
    rng = np.random.default_rng(303)
    for _ in range(200):
        p_u, R = random_pose(rng)
        u = np.array([rng.uniform(5, 2000), rng.uniform(-1.3, 1.3), rng.uniform(-1.3, 1.3)])
        J = model.conversion_jacobian(*u, R)
        J_fd = np.zeros((3, 3))
        for j, h in enumerate((1e-4, 1e-7, 1e-7)):
            du = np.zeros(3)
            du[j] = h
            J_fd[:, j] = (model.bearing_range_to_local(*(u + du), p_u, R)
                          - model.bearing_range_to_local(*(u - du), p_u, R)) / (2 * h)
        np.testing.assert_allclose(J, J_fd, rtol=1e-5, atol=1e-6 * np.abs(J_fd).max())


def test_conversion_jacobian_hand_example():
    # camera level along +x, alpha = eps = 0: d p / d(rho, alpha, eps) = diag(1, rho, -rho)
    J = model.conversion_jacobian(500.0, 0.0, 0.0, np.eye(3))
    np.testing.assert_allclose(J, np.diag([1.0, 500.0, -500.0]), atol=1e-12)


# ============================================================================ 3. process model
def test_process_noise_is_the_dwna_matrix():
    dt, s = 0.5, 2.0
    Q = model.process_noise(dt, s)
    # dt^4/4 s^2 = 0.0625, dt^3/2 s^2 = 0.25, dt^2 s^2 = 1.0
    expected = np.zeros((6, 6))
    for i in range(3):
        expected[i, i] = 0.0625
        expected[i, i + 3] = expected[i + 3, i] = 0.25
        expected[i + 3, i + 3] = 1.0
    np.testing.assert_allclose(Q, expected, rtol=1e-14, atol=1e-16)
    Q = model.process_noise(0.1, 1.0)
    assert Q[0, 0] == pytest.approx(0.1**4 / 4)
    assert Q[1, 4] == pytest.approx(0.1**3 / 2)
    assert Q[5, 5] == pytest.approx(0.1**2)
    assert Q[0, 1] == Q[0, 4] == Q[3, 4] == Q[2, 3] == 0.0


def test_transition_propagates_constant_velocity():
    x = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    np.testing.assert_allclose(model.transition(0.5) @ x, [3.0, 4.5, 6.0, 4.0, 5.0, 6.0], atol=1e-15)
    np.testing.assert_array_equal(model.transition(0.0), np.eye(6))


def test_cv_filter_predict_moves_by_v_dt_and_grows_P_by_FPFt_plus_Q():
    rng = np.random.default_rng(404)
    A = rng.normal(size=(6, 6))
    P0 = A @ A.T + 0.5 * np.eye(6)
    x0 = np.array([100.0, -50.0, 0.5, 3.0, -2.0, 0.1])
    f = CVFilter(x0, P0, t_s=10.0, accel_sigma_m_s2=2.0)
    f.predict(10.5)
    np.testing.assert_allclose(f.x, [101.5, -51.0, 0.55, 3.0, -2.0, 0.1], atol=1e-12)
    F = np.eye(6)
    F[0, 3] = F[1, 4] = F[2, 5] = 0.5
    Q = np.zeros((6, 6))
    for i in range(3):
        Q[i, i], Q[i, i + 3], Q[i + 3, i], Q[i + 3, i + 3] = 0.0625, 0.25, 0.25, 1.0
    np.testing.assert_allclose(f.P, F @ P0 @ F.T + Q, rtol=1e-12, atol=1e-12)
    assert f.t_s == 10.5
    # a repeated interval (cached F, Q) gives the same step
    P1, x1 = f.P.copy(), f.x.copy()
    f.predict(11.0)
    np.testing.assert_allclose(f.P, F @ P1 @ F.T + Q, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(f.x, F @ x1, atol=1e-12)
    # no time step: nothing happens; backwards: refused
    P2 = f.P.copy()
    f.predict(11.0)
    np.testing.assert_array_equal(f.P, P2)
    with pytest.raises(ValueError, match="time order"):
        f.predict(10.9)


def test_cv_filter_update_is_the_paper_kalman_update():
    rng = np.random.default_rng(505)
    p_u, R = np.array([0.0, 0.0, 7.5]), R_L_C(D(0.5), D(20))
    x_true = state_at(p_u, R, np.array([400.0, 10.0, -3.0]), np.array([2.0, -1.0, 0.0]))
    A = rng.normal(size=(6, 6))
    P0 = A @ A.T + np.diag([25.0, 25.0, 4.0, 1.0, 1.0, 0.1])
    x0 = x_true + rng.multivariate_normal(np.zeros(6), P0)
    Rm = NoiseParams().R(True)
    z = model.measure(x_true, p_u, R) + np.array([0.7, -0.003, 0.002, 0.5])
    for rows in (model.FULL, model.BEARING_ONLY, model.RANGE_ONLY, (0,), (3,)):
        f = CVFilter(x0, P0, 0.0, 1.0)
        y, S_inv, PHt, nis = f.innovation(z, rows, p_u, R, Rm)
        f.update(y, S_inv, PHt)
        idx = list(rows)
        H = model.jacobian(x0, p_u, R)[idx]
        S = H @ P0 @ H.T + Rm[np.ix_(idx, idx)]
        K = P0 @ H.T @ np.linalg.inv(S)
        y_ref = z[idx] - model.measure(x0, p_u, R)[idx]
        np.testing.assert_allclose(y, y_ref, atol=1e-12)
        assert nis == pytest.approx(float(y_ref @ np.linalg.solve(S, y_ref)), rel=1e-9)
        np.testing.assert_allclose(f.x, x0 + K @ y_ref, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(f.P, (np.eye(6) - K @ H) @ P0, rtol=1e-8, atol=1e-8)


def test_residual_wraps_angles_only():
    y = model.residual(np.array([10.0, math.pi - 0.01, -math.pi + 0.01, 5.0]),
                       np.array([4.0, -math.pi + 0.01, math.pi - 0.01, 2.0]), model.FULL)
    np.testing.assert_allclose(y, [6.0, -0.02, 0.02, 3.0], atol=1e-12)


# ============================================================================ 4. noise
def test_measurement_noise_with_and_without_quantization():
    n = NoiseParams()
    assert n.R(quantized=True)[0, 0] == pytest.approx(1 + 10**2 / 12, rel=1e-15)
    assert n.R(quantized=False)[0, 0] == 1.0
    np.testing.assert_allclose(np.diag(n.R(True))[1:], [SIG**2, SIG**2, SIG_H**2], rtol=1e-15)
    R = n.R(True)
    np.testing.assert_array_equal(R, np.diag(np.diag(R)))


def test_quantization_is_a_datalink_property():
    assert TrackerParams(source=RangeSource.LASER).quantized is False
    assert TrackerParams(source=RangeSource.DATALINK).quantized is True
    assert TrackerParams(model_quantization=False).quantized is False
    assert TrackerParams().paper_faithful().quantized is False
    assert VesselTracker(TrackerParams(source=RangeSource.LASER))._R_full[0, 0] == 1.0


def _truncated_moments(m, S, lo, hi):
    """Mean and variance of N(m, S) truncated to [lo, hi], by quadrature."""
    w = np.linspace(lo, hi, 200_001)
    p = np.exp(-0.5 * (w - m) ** 2 / S)
    mu = np.trapezoid(w * p, w) / np.trapezoid(p, w)
    return mu, np.trapezoid((w - mu) ** 2 * p, w) / np.trapezoid(p, w)


@pytest.mark.parametrize("m, hph", [(1054.0, 4.0), (1047.0, 9.0), (1050.0, 25.0), (1058.0, 6.0)])
def test_quantized_bin_equivalent_reproduces_the_truncated_normal_posterior(m, hph):
    z_eq, var = model.quantized_range_equivalent(m, hph, 1050.0, 10.0, 1.0)
    S = hph + 1.0
    R_w = var - 1.0  # fused as a range of sigma_rho^2 + R_w: a measurement of w = rho + n of variance R_w
    post_mu = m + S / (S + R_w) * (z_eq - m)
    post_var = S * R_w / (S + R_w)
    mu, v = _truncated_moments(m, S, 1045.0, 1055.0)
    assert post_mu == pytest.approx(mu, abs=1e-6)
    assert post_var == pytest.approx(v, rel=1e-6)


def test_quantized_bin_equivalent_limits():
    # a prediction much wider than the bin: the usual model, the reading with q^2/12 plus the sensor's
    z_eq, var = model.quantized_range_equivalent(990.0, 1e6, 1000.0, 10.0, 1.0)
    assert z_eq == pytest.approx(1000.0, abs=0.05)
    assert var == pytest.approx(1.0 + 100.0 / 12.0, rel=0.02)
    # a narrow prediction in the middle of the bin: the reading adds next to nothing
    _, var = model.quantized_range_equivalent(1050.0, 1.0, 1050.0, 10.0, 1.0)
    assert var > 100.0
    # a prediction far outside the bin (the gate's business) or no bin at all: nothing to fuse
    assert model.quantized_range_equivalent(1200.0, 1.0, 1050.0, 10.0, 1.0) is None
    assert model.quantized_range_equivalent(1050.0, 1.0, 1050.0, 0.0, 1.0) is None


@pytest.mark.parametrize("bins", [True, False])
def test_repeated_datalink_bins_are_not_counted_as_independent_evidence(bins):
    """A still vessel 2 m from its bin's centre reads the same 10 m bin 60 times: one error,
    not 60.  Fused as bins the track stays honest about it; counted as independent readings it
    claims a range sigma that puts the truth beyond 2 sigma."""
    p = TrackerParams(quantized_bins=bins, noise=NoiseParams(accel_sigma_m_s2=0.05))
    tr = VesselTracker(p)
    p_u, R = np.array([0.0, 0.0, 7.5]), np.eye(3)
    truth = np.array([1052.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    z = model.measure(truth, p_u, R)
    for k in range(600):
        est = tr.step(BearingObservation(k * 0.1, p_u, R, float(z[1]), float(z[2]), True, 1.0, 0.0, 0.0, True,
                                         None, 1050.0 if k % 10 == 0 else None))
    z_score = abs(est.x[0] - truth[0]) / math.sqrt(est.P[0, 0])
    if bins:
        assert z_score < 1.5
    else:
        assert z_score > 2.0


@pytest.mark.parametrize("kw", [{"range_sigma_m": 0.0}, {"azimuth_sigma_rad": -1.0},
                                {"accel_sigma_m_s2": math.nan}, {"datalink_quantum_m": -1.0}])
def test_noise_params_refuse_bad_values(kw):
    with pytest.raises(ValueError, match=next(iter(kw))):
        NoiseParams(**kw)


# ============================================================================ 5. gates
def expected_reason(terms: dict[str, bool], required: list[str]) -> Reason:
    """The first failing required term, in the order of the measurement condition."""
    names = {"detected": Reason.NO_DETECTION, "confident": Reason.LOW_CONFIDENCE, "centred": Reason.OFF_CENTRE,
             "settled": Reason.NOT_SETTLED, "range": Reason.NO_RANGE}
    for t in required:
        if not terms[t]:
            return names[t]
    return Reason.ACCEPTED


def cue_of(detected: bool, confident: bool, centred: bool, settled: bool, has_range: bool) -> FrameCue:
    c = 0.01 if centred else 0.2
    return FrameCue(detected, 0.95 if confident else 0.85, c, 0.0 if centred else -c * 0.5, settled,
                    850.0 if has_range else None)


COMBOS = list(itertools.product([True, False], repeat=5))
GATE_CONFIGS = {
    # (source, gate parameters, the terms of the range gate in order)
    "laser": (RangeSource.LASER, GateParams(), ["detected", "confident", "centred", "settled", "range"]),
    "datalink": (RangeSource.DATALINK, GateParams(), ["detected", "confident", "range"]),
    "datalink paper": (RangeSource.DATALINK, GateParams().paper_literal(),
                       ["detected", "confident", "centred", "range"]),
}


@pytest.mark.parametrize("config", list(GATE_CONFIGS))
@pytest.mark.parametrize(("detected", "confident", "centred", "settled", "has_range"), COMBOS)
def test_range_gate_truth_table(config, detected, confident, centred, settled, has_range):
    source, gp, required = GATE_CONFIGS[config]
    terms = {"detected": detected, "confident": confident, "centred": centred, "settled": settled,
             "range": has_range}
    got = range_gate(cue_of(detected, confident, centred, settled, has_range), source, gp)
    assert got is expected_reason(terms, required)


@pytest.mark.parametrize(("detected", "confident", "centred", "settled", "has_range"), COMBOS)
def test_bearing_gate_truth_table(detected, confident, centred, settled, has_range):
    cue = cue_of(detected, confident, centred, settled, has_range)
    terms = {"detected": detected, "confident": confident, "settled": settled}
    assert bearing_gate(cue, GateParams()) is expected_reason(terms, ["detected", "confident"])
    assert bearing_gate(cue, GateParams(settled_for_bearing=True)) is expected_reason(
        terms, ["detected", "confident", "settled"])


def test_paper_literal_only_adds_datalink_centring():
    p = GateParams().paper_literal()
    assert p.centring_for_datalink is True
    assert replace(p, centring_for_datalink=False) == GateParams()


@pytest.mark.parametrize("rho", [None, math.nan, 0.0, -5.0, math.inf])
@pytest.mark.parametrize("source", list(RangeSource))
def test_an_unusable_range_is_no_range(rho, source):
    assert range_gate(FrameCue(True, 0.99, 0.0, 0.0, True, rho), source, GateParams()) is Reason.NO_RANGE


def test_a_detection_without_an_image_point_is_no_detection():
    assert bearing_gate(FrameCue(True, 0.99, math.nan, 0.0, True, 500.0), GateParams()) is Reason.NO_DETECTION


def test_gate_thresholds_are_inclusive_and_parametrised():
    p = GateParams()
    cue = FrameCue(True, 0.9, 0.0, 0.049, True, 500.0)
    assert range_gate(cue, RangeSource.LASER, p) is Reason.ACCEPTED
    assert range_gate(replace(cue, v=0.051), RangeSource.LASER, p) is Reason.OFF_CENTRE
    assert range_gate(replace(cue, confidence=0.8999), RangeSource.LASER, p) is Reason.LOW_CONFIDENCE
    assert range_gate(replace(cue, v=0.08), RangeSource.LASER, GateParams(centre_tolerance=0.1)) is Reason.ACCEPTED
    assert range_gate(replace(cue, settled=False), RangeSource.LASER,
                      GateParams(settled_for_laser=False)) is Reason.ACCEPTED


# ============================================================================ 6. initialisation
P_U = np.array([0.0, 0.0, 7.5])


def obs_at(t: float, *, detected: bool = True, conf: float = 0.95, rng_m: float | None = 500.0,
           alpha: float = 0.0, eps: float = 0.0, R: np.ndarray | None = None, laser: float | None = None,
           settled: bool = True, u: float = 0.0, v: float = 0.0) -> BearingObservation:
    return BearingObservation(t, P_U.copy(), np.eye(3) if R is None else R, alpha if detected else math.nan,
                              eps if detected else math.nan, detected, conf, u, v, settled, laser, rng_m)


def test_with_the_papers_rule_the_first_gated_bearing_range_frame_initialises():
    tr = VesselTracker(TrackerParams(init_frames=1))
    frames = [obs_at(0.0, detected=False), obs_at(0.1, rng_m=None), obs_at(0.2, conf=0.5), obs_at(0.3)]
    ests = [tr.step(o) for o in frames]
    assert [e.valid for e in ests] == [False, False, False, True]
    assert [e.reason for e in ests] == ["no_detection", "no_range", "low_confidence", "accepted"]
    assert all(np.isnan(e.x).all() and np.isnan(e.P).all() for e in ests[:3])
    assert [e.event for e in ests[:3]] == [None, None, None]
    assert ests[3].event == "initialised from the first gated bearing-range frame"
    assert ests[3].updated and not any(e.updated for e in ests[:3])
    assert tr.counters == {"no_detection": 1, "no_range": 1, "low_confidence": 1, "accepted": 1, "frames": 4}
    assert not tr.confirmed  # a new track is tentative


def test_a_track_starts_on_two_consistent_gated_frames_not_on_one():
    tr = VesselTracker()  # init_frames=2
    first = tr.step(obs_at(0.0))
    assert not first.valid and first.reason == "initialising" and first.event is None
    second = tr.step(obs_at(1.0, rng_m=505.0))  # 5 m on in 1 s: the same vessel
    assert second.valid and second.event == "initialised from 2 consistent gated bearing-range frames"
    assert second.x[0] == pytest.approx(505.0, abs=1.0)  # started on the newer frame
    assert tr.counters["initialising"] == 1 and tr.counters["accepted"] == 1


@pytest.mark.parametrize("offset_m", [40.0, -40.0, 120.0, -200.0])
def test_an_outlier_range_does_not_start_a_track_and_is_left_behind(offset_m):
    tr = VesselTracker()
    ests = [tr.step(obs_at(0.0, rng_m=500.0 + offset_m)),  # the outlier comes first
            tr.step(obs_at(1.0, rng_m=500.0)), tr.step(obs_at(2.0, rng_m=500.0))]
    assert [e.valid for e in ests] == [False, False, True]  # two true ranges agree; the outlier agrees with none
    assert ests[2].x[0] == pytest.approx(500.0, abs=1.0)


def test_frames_closer_than_the_separation_do_not_vouch_for_each_other():
    tr = VesselTracker(TrackerParams(init_separation_s=1.5))
    assert not tr.step(obs_at(0.0)).valid
    assert not tr.step(obs_at(1.0)).valid  # 1 s apart: could be one outlier burst
    assert tr.step(obs_at(2.0)).valid  # 2 s after the first: it vouches


def test_frames_further_apart_than_the_window_do_not_start_a_track():
    tr = VesselTracker(TrackerParams(init_window_s=3.0))
    assert not tr.step(obs_at(0.0)).valid
    assert not tr.step(obs_at(5.0)).valid  # the first is too old to vouch for it
    assert tr.step(obs_at(6.0)).valid


def test_initial_covariance_hand_example():
    # level camera along +x at 7.5 m, alpha = eps = 0, rho = 500: J = diag(1, rho, -rho)
    p = TrackerParams()
    x, P = initial_state(obs_at(0.0), 500.0, p)
    np.testing.assert_allclose(x, [500.0, 0.0, 7.5, 0.0, 0.0, 0.0], atol=1e-12)
    expected = np.zeros((6, 6))
    expected[:3, :3] = np.diag([1 + 100 / 12, 500.0**2 * SIG**2, 500.0**2 * SIG**2])
    expected[3:, 3:] = (p.max_speed_m_s / 2) ** 2 * np.eye(3)  # the vessel class's top speed at 2 sigma
    np.testing.assert_allclose(P, expected, rtol=1e-12, atol=1e-12)
    # laser: no quantization term
    _, P = initial_state(obs_at(0.0), 500.0, replace(p, source=RangeSource.LASER, init_speed_sigma_m_s=2.0))
    assert P[0, 0] == pytest.approx(1.0)
    np.testing.assert_allclose(P[3:, 3:], 4.0 * np.eye(3))


def test_initial_covariance_is_J_R_Jt_of_the_conversion():
    rng = np.random.default_rng(606)
    p = TrackerParams()
    Rm = np.diag([1 + 100 / 12, SIG**2, SIG**2])
    for _ in range(50):
        p_u, R = random_pose(rng)
        rho, a, e = rng.uniform(100, 1500), rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3)
        o = BearingObservation(0.0, p_u, R, a, e, True, 0.95, 0.0, 0.0, True, None, rho)
        x, P = initial_state(o, rho, p)
        J = np.zeros((3, 3))  # finite differences of the conversion, independent of conversion_jacobian
        for j, h in enumerate((1e-4, 1e-7, 1e-7)):
            du = np.zeros(3)
            du[j] = h
            u = np.array([rho, a, e])
            J[:, j] = (model.bearing_range_to_local(*(u + du), p_u, R)
                       - model.bearing_range_to_local(*(u - du), p_u, R)) / (2 * h)
        np.testing.assert_allclose(P[:3, :3], J @ Rm @ J.T, rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(x[:3], model.bearing_range_to_local(rho, a, e, p_u, R), atol=1e-9)
        np.testing.assert_array_equal(x[3:], 0.0)
        np.testing.assert_array_equal(P[:3, 3:], 0.0)
        np.testing.assert_allclose(P[3:, 3:], p.speed_prior_sigma_m_s**2 * np.eye(3))
        assert np.all(np.linalg.eigvalsh(P[:3, :3]) > 0)
        assert not np.allclose(P, 0) and not np.allclose(P, np.eye(6))


def test_initialisation_fuses_the_water_plane_constraint():
    # hand example: z is uncorrelated with x, y; scalar update of z with h = p_u,z - z, z_meas = p_u,z
    tr = VesselTracker(TrackerParams(init_frames=1))
    e = tr.step(obs_at(0.0))
    pzz = 500.0**2 * SIG**2
    S = pzz + SIG_H**2
    assert e.P[2, 2] == pytest.approx(pzz * SIG_H**2 / S, rel=1e-9)
    assert e.x[2] == pytest.approx(7.5 * SIG_H**2 / S, rel=1e-9)  # pulled from 7.5 m towards the water
    assert e.x[0] == pytest.approx(500.0)
    assert e.P[0, 0] == pytest.approx(1 + 100 / 12)


# ============================================================================ 7. noise-free convergence
TINY = NoiseParams(range_sigma_m=1e-3, azimuth_sigma_rad=1e-6, elevation_sigma_rad=1e-6, datalink_quantum_m=0.0)
NOISE_FREE = replace(CLEAN, noise=TINY, pixel_sigma=0.0)
#: the tracker told that its measurements are accurate (default R lags a turning vessel by ~1 m)
ACCURATE = TrackerParams(noise=NoiseParams(range_sigma_m=0.01, azimuth_sigma_rad=1e-5, elevation_sigma_rad=1e-5,
                                           datalink_quantum_m=0.0))


@pytest.mark.parametrize(("motion", "seed", "params"), [
    ("straight", 11, ACCURATE), ("straight", 12, ACCURATE), ("curved", 13, ACCURATE), ("curved", 14, ACCURATE),
    ("straight", 15, TrackerParams()),
])
def test_noise_free_run_converges(motion, seed, params):
    run = simulate_run(np.random.default_rng(seed), motion=motion, params=NOISE_FREE)
    tr = VesselTracker(params)
    ests = [tr.step(o) for o in observations(run.columns)]
    err = h_err(run, ests)
    assert err[-1] < 0.5
    assert err[-300:].max() < 0.5  # the last 30 s, not just one lucky frame
    first = err[np.isfinite(err)][0]
    assert first > 10 * err[-1] or first < 0.5  # it did converge from the direct conversion
    assert tr.counters.get("reinitialisations", 0) == 0
    assert ests[-1].x[3:5] == pytest.approx(run.truth_v_m_s[-1, :2], abs=0.05)


# ============================================================================ 8. NEES consistency
# 99 % two-sided chi-square interval for 2N = 80 degrees of freedom.  scipy is installed in the
# venv and used when importable; the fallback values are scipy.stats.chi2.ppf([0.005, 0.995], 80).
N_NEES = 40
try:
    from scipy.stats import chi2 as _chi2

    CHI2_LO, CHI2_HI = (float(v) for v in _chi2.ppf([0.005, 0.995], 2 * N_NEES))
except ImportError:  # pragma: no cover
    CHI2_LO, CHI2_HI = 51.17193189, 116.32105651


def test_final_nees_of_stationary_runs_is_within_chi_square_bounds():
    # Gaussian chain (no quantization, no outlier bursts, which the model does not describe).
    # accel sigma 1e-4 m/s^2 rather than 0.01: with 0.01 the filter keeps a random-walk memory of
    # ~20 s while the truth does not move, so it is conservative (pooled NEES ~1.73 instead of 2;
    # the final-frame sum fell below the 0.5 % quantile for 2 of 8 seeds tried).  1e-4 matches a
    # stationary truth over a 150 s run (pooled NEES 1.95-2.18 over those 8 seeds).
    chain = replace(ChainParams(), noise=NoiseParams(datalink_quantum_m=0.0), outlier_rate_hz=0.0)
    params = TrackerParams(noise=NoiseParams(accel_sigma_m_s2=1e-4, datalink_quantum_m=0.0))
    assert params.noise.R(params.quantized)[0, 0] == 1.0
    rng = np.random.default_rng(2024)
    nees = []
    for _ in range(N_NEES):
        run = simulate_run(rng, motion="stationary", source="datalink", params=chain)
        tr = VesselTracker(params)
        for o in observations(run.columns):
            e = tr.step(o)
        d = e.x[:2] - run.truth_xyz_m[-1, :2]
        nees.append(float(d @ np.linalg.solve(e.P[:2, :2], d)))
    total = float(np.mean(nees)) * N_NEES
    assert CHI2_LO < total < CHI2_HI, (total, CHI2_LO, CHI2_HI)


def test_pooled_per_axis_nees_of_default_runs():
    runs = simulate_runs(2026, 20)
    assert {r.motion for r in runs} == {"straight", "curved"}
    z2, beyond, n = np.zeros(2), 0, 0
    for run in runs:
        tr = VesselTracker()
        ests = [tr.step(o) for o in observations(run.columns)]
        X = np.array([e.x for e in ests])
        P = np.array([e.P for e in ests])
        ok = np.isfinite(X[:, 0])
        ex = (X[ok, :2] - run.truth_xyz_m[ok, :2]) / np.sqrt(np.stack([P[ok, 0, 0], P[ok, 1, 1]], axis=1))
        z2 += (ex**2).sum(axis=0)
        beyond += int(np.any(np.abs(ex) > 3, axis=1).sum())
        n += int(ok.sum())
    nees_axis = z2 / n
    assert n > 20 * 1400
    assert np.all((nees_axis >= 0.6) & (nees_axis <= 1.6)), nees_axis
    assert beyond / n < 0.02


# ============================================================================ 9. outliers
def burst_run(seed: int, start: int, n: int, offset_deg: float = 5.0, motion: str = "straight",
              params: TrackerParams | None = None):
    """A clean run whose frames ``start`` .. ``start + n - 1`` carry a constant azimuth error."""
    run = simulate_run(np.random.default_rng(seed), motion=motion, params=CLEAN)
    cols = {k: v.copy() for k, v in run.columns.items()}
    cols["pod_yaw_deg"][start:start + n] += offset_deg  # +5 deg azimuth error by default
    tr = VesselTracker(params)
    ests = [tr.step(o) for o in observations(cols)]
    return run, tr, ests


@pytest.mark.parametrize("seed", [21, 22, 23])
def test_a_short_outlier_burst_is_rejected_without_reinitialisation(seed):
    b = 700
    run, tr, ests = burst_run(seed, b, 10)
    err = h_err(run, ests)
    assert [e.reason for e in ests[b:b + 10]].count("outlier") >= 9
    assert tr.counters["outlier"] >= 9
    pre = err[b - 50:b].max()
    assert err[b:b + 60].max() < 3 * pre
    assert tr.counters.get("reinitialisations", 0) == 0
    assert [e.event for e in ests if e.event] == ["initialised from 2 consistent gated bearing-range frames"]
    # without the innovation gate the same burst drags the estimate off (the test can fail)
    tr = VesselTracker(TrackerParams(innovation_gate=False))
    cols = {k: v.copy() for k, v in run.columns.items()}
    cols["pod_yaw_deg"][b:b + 10] += 5.0
    err_ungated = h_err(run, [tr.step(o) for o in observations(cols)])
    assert err_ungated[b:b + 60].max() > 3 * pre


@pytest.mark.parametrize("seed", [21, 22, 23])
def test_a_4_s_burst_is_ridden_out_on_the_ranges(seed):
    # 40 frames of +5 deg: the bearings are refused, the ranges still agree and are fused
    b = 700
    run, tr, ests = burst_run(seed, b, 40)
    err = h_err(run, ests)
    assert tr.counters.get("reinitialisations", 0) == 0
    assert tr.counters.get("bearing_outliers", 0) >= 3
    assert [e.reason for e in ests[b:b + 40]].count("outlier") >= 30
    pre = err[b - 50:b].max()
    assert err[b:b + 80].max() < 4 * pre
    assert err[-1] < 3 * pre


def test_a_burst_longer_than_the_bearing_limit_reinitialises_once_and_recovers():
    b = 300
    n = 150  # 15 s of +5 deg > max_bearing_rejects (50 frames)
    run, tr, ests = burst_run(21, b, n)
    err = h_err(run, ests)
    reinit = [(k, e.event) for k, e in enumerate(ests) if e.event and e.event.startswith("re-initialised")]
    assert tr.counters["reinitialisations"] == len(reinit)
    assert 1 <= len(reinit) <= 2
    k0, text = reinit[0]
    assert "bearing rejections" in text
    assert k0 >= b + 50  # not before max_bearing_rejects refused bearings
    assert err[-1] < 3 * err[b - 50:b].max()


def test_with_the_papers_rule_a_track_started_on_an_outlier_frame_is_reinitialised_within_2_s():
    run = simulate_run(np.random.default_rng(21), motion="straight", params=CLEAN)
    cols = {k: v.copy() for k, v in run.columns.items()}
    cols["pod_yaw_deg"][0:3] += 5.0
    tr = VesselTracker(TrackerParams(init_frames=1))
    ests = [tr.step(o) for o in observations(cols)]
    err = h_err(run, ests)
    assert ests[0].event == "initialised from the first gated bearing-range frame"
    assert err[0] > 30  # it did start on the outlier
    reinit = [(e.t_s, e.event) for e in ests if e.event and e.event.startswith("re-initialised")]
    assert len(reinit) == 1
    t, text = reinit[0]
    assert t <= 2.0 and "tentative" in text
    assert err[int(round(t * 10)) + 10] < 15
    assert err[-1] < 10


def test_a_tentative_track_started_inside_a_bearing_burst_restarts_on_the_true_bearings_at_its_range():
    # frames 7-20 (1.4 s) carry +8 deg bearings with correct ranges (ranges at 1 Hz): the
    # ranged frame at 0 s disagrees with the one at 1 s, but the two of the burst (1 s, 2 s)
    # agree with each other and start the track 40+ m off; the true bearings that follow
    # disagree with it, and the track is started again on them at its own predicted range
    # without waiting for the next ranged frame (t = 3 s)
    run, tr, ests = burst_run(21, 7, 14, 8.0)
    err = h_err(run, ests)
    first = next(k for k, e in enumerate(ests) if e.valid)
    assert ests[first].event == "initialised from 2 consistent gated bearing-range frames"
    assert err[first] > 30  # it did start on the burst
    reinit = [(k, e.event) for k, e in enumerate(ests) if e.event and e.event.startswith("re-initialised")]
    assert len(reinit) == 1
    k, text = reinit[0]
    assert "consistent bearings the tentative track refused" in text
    assert first == 20
    assert k == 20 + TrackerParams().tentative_max_rejects  # on the third true bearing
    assert err[k] < 15 and err[k:k + 20].max() < 15
    assert tr.counters["reinit_bearings"] == 1 and tr.counters["reinitialisations"] == 1
    frames = sum(v for key, v in tr.counters.items() if key in {r.value for r in Reason} | {
        "bearing_only", "range_only", "initialising"})
    assert frames == tr.counters["frames"] == len(ests)  # one outcome per frame
    # without it, the track waits for the next ranged frame and is still off at t = 2.5 s
    _, _, ests_off = burst_run(21, 7, 14, 8.0, params=TrackerParams(bearing_reinit=False))
    assert h_err(run, ests_off)[25] > 30


def test_a_burst_right_after_a_start_on_true_bearings_is_not_followed_for_long():
    # the converse: the track starts on true frames, then a 1.5 s burst comes while it is
    # tentative; it restarts on the burst (and is confirmed there), but the true bearings after
    # it, refused by the new track and accepted by the one before, undo the restart
    run, tr, ests = burst_run(22, 12, 15)
    err = h_err(run, ests)
    events = [(k, e.event) for k, e in enumerate(ests) if e.event and e.event.startswith("re-initialised")]
    assert [text.split(":")[0] for _, text in events] == [
        "re-initialised on 3 consistent bearings the tentative track refused (at the track's range)",
        "re-initialised back onto the track before the last bearing re-initialisation"]
    k_on, k_back = events[0][0], events[1][0]
    assert 12 < k_on < 27 and err[k_on] > 30  # it did restart on the burst
    assert 27 <= k_back <= 27 + TrackerParams().tentative_max_rejects  # undone on the third true bearing
    assert tr.counters["reinit_bearings"] == tr.counters["reinit_bearings_undone"] == 1
    assert tr.counters["reinitialisations"] == 2
    assert err[k_back:k_back + 30].max() < 15
    assert err[-1] < 10


# ============================================================================ 10. schedules
@pytest.fixture(scope="module")
def default_run():
    return simulate_run(np.random.default_rng(31), motion="curved")


def gated_frames(run) -> np.ndarray:
    """Frames passing the default datalink condition, from the log columns directly."""
    c = run.columns
    return (c["det_valid"] >= 0.5) & (np.nan_to_num(c["conf"]) >= 0.9) & np.isfinite(c["datalink_range_m"])


def test_paper_schedule_updates_exactly_on_range_gated_frames(default_run):
    obs = list(observations(default_run.columns))
    gated = gated_frames(default_run)
    via_gate = np.array([range_gate(o.cue(RangeSource.DATALINK), RangeSource.DATALINK, GateParams())
                         is Reason.ACCEPTED for o in obs])
    np.testing.assert_array_equal(gated, via_gate)
    assert 0 < gated.sum() < len(obs) / 5
    tr = VesselTracker(TrackerParams(schedule="paper", innovation_gate=False))
    ests = [tr.step(o) for o in obs]
    updated = np.array([e.updated for e in ests])
    initialising = np.array([e.reason == "initialising" for e in ests])
    assert initialising.sum() == 1  # the first gated frame waits for a consistent second one
    np.testing.assert_array_equal(updated, gated & ~initialising)
    assert "bearing_only" not in tr.counters
    # with the innovation gate, every gated frame is an update, an outlier or waits to start the track
    tr = VesselTracker(TrackerParams(schedule="paper"))
    ests = [tr.step(o) for o in obs]
    updated = np.array([e.updated for e in ests])
    assert not updated[~gated].any()
    assert updated.sum() + tr.counters.get("outlier", 0) + tr.counters.get("initialising", 0) == gated.sum()
    assert "bearing_only" not in tr.counters and tr.counters["frames"] == len(obs)


def test_async_schedule_fuses_bearing_only_frames_and_ranges_only_where_they_arrived(default_run):
    obs = list(observations(default_run.columns))
    tr = VesselTracker()
    ests = [tr.step(o) for o in obs]
    has_range = np.isfinite(default_run.columns["datalink_range_m"])
    updated = np.array([e.updated for e in ests])
    reasons = np.array([e.reason for e in ests])
    assert tr.counters["bearing_only"] > 5 * tr.counters["accepted"]
    assert (updated & ~has_range).sum() > 0.7 * (~has_range).sum()  # most frames without a range update
    assert tr.counters["accepted"] <= has_range.sum()
    assert np.all(has_range[reasons == "accepted"])  # a range is fused only on its own frame
    assert not np.any(reasons[~has_range] == "accepted")
    c = tr.counters
    assert c["frames"] == len(obs) == sum(v for k, v in c.items() if k not in (
        "frames", "reinitialisations", "range_outliers") and not k.startswith("range_"))


def test_paper_schedule_error_exceeds_async_error(default_run):
    obs = list(observations(default_run.columns))
    errs = {}
    for sched in ("paper", "async"):
        tr = VesselTracker(TrackerParams(schedule=sched))
        errs[sched] = np.nanmean(h_err(default_run, [tr.step(o) for o in obs]))
    assert errs["async"] < errs["paper"]


# ============================================================================ 11. baselines
def test_direct_conversion_converts_gated_frames_and_holds_between(default_run):
    obs = list(observations(default_run.columns))
    gated = gated_frames(default_run)
    d = DirectConversion()
    last = None
    for o, g in zip(obs, gated, strict=True):
        e = d.step(o)
        if g:
            p = model.bearing_range_to_local(o.datalink_range_m, o.alpha_rad, o.epsilon_rad, o.uav_position_m, o.R_L_C)
            np.testing.assert_allclose(e.x[:3], p, rtol=1e-12, atol=1e-9)
            assert np.isnan(e.x[3:]).all() and e.updated
            last = e
        elif last is None:
            assert np.isnan(e.x).all() and not e.updated
        else:
            np.testing.assert_array_equal(e.x, last.x)
            np.testing.assert_array_equal(e.P, last.P)
            assert not e.updated and e.reason == "held"
    assert d.counters["accepted"] == gated.sum()


def test_mean_filter_is_the_running_mean_of_direct_estimates(default_run):
    obs = list(observations(default_run.columns))
    d, m = DirectConversion(), MeanFilter()
    pts, covs = [], []
    for o in obs:
        ed, em = d.step(o), m.step(o)
        if ed.updated:
            pts.append(ed.x[:3])
            covs.append(ed.P[:3, :3])
            assert em.updated
        if pts:
            np.testing.assert_allclose(em.x[:3], np.mean(pts, axis=0), rtol=1e-12, atol=1e-9)
            np.testing.assert_allclose(em.P[:3, :3], np.sum(covs, axis=0) / len(covs)**2, rtol=1e-10)
        else:
            assert np.isnan(em.x).all()
    assert len(pts) > 50


# ============================================================================ 12. PCRLB
def test_pcrlb_is_spd_nan_before_first_fused_frame_and_async_is_tighter(default_run):
    run = default_run
    obs = list(observations(run.columns))
    truth = np.column_stack([run.truth_xyz_m, run.truth_v_m_s])
    pa, pp = TrackerParams(), TrackerParams(schedule="paper")
    rows_a, rows_p = fused_rows(obs, run.outlier, pa), fused_rows(obs, run.outlier, pp)
    # async fuses at least every row the paper schedule fuses
    for ra, rp in zip(rows_a, rows_p, strict=True):
        if rp is not None:
            assert ra == rp == model.FULL
    assert sum(r == model.BEARING_ONLY for r in rows_a) > 500
    first = next(k for k, r in enumerate(rows_p) if r == model.FULL)
    assert first == next(k for k, r in enumerate(rows_a) if r == model.FULL)
    bounds = {}
    for name, rows, p in (("async", rows_a, pa), ("paper", rows_p, pp)):
        B = pcrlb(truth, obs, rows, p)
        assert B.shape == (len(obs), 6, 6)
        assert np.isnan(B[:first]).all()
        defined = B[first:]
        assert np.isfinite(defined).all()
        np.testing.assert_allclose(defined, np.transpose(defined, (0, 2, 1)), rtol=0, atol=1e-9)
        assert np.all(np.linalg.eigvalsh(defined) > 0)
        bounds[name] = B
    tr = lambda B: float(np.trace(B[-1, :3, :3]))  # noqa: E731
    assert tr(bounds["async"]) <= tr(bounds["paper"])
    # the first bound is the initial covariance at the true measurement, with the water plane fused
    o = obs[first]
    z = model.measure(truth[first], o.uav_position_m, o.R_L_C)
    ideal = BearingObservation(o.t_s, o.uav_position_m, o.R_L_C, float(z[1]), float(z[2]), True, 1.0, 0.0, 0.0)
    _, P0 = initial_state(ideal, float(z[0]), pa)
    H = model.jacobian(truth[first], o.uav_position_m, o.R_L_C)[3:4]
    np.testing.assert_allclose(bounds["async"][first], np.linalg.inv(np.linalg.inv(P0) + H.T @ H / SIG_H**2),
                               rtol=1e-7, atol=1e-9)


def test_pcrlb_without_fused_frames_is_all_nan(default_run):
    obs = list(observations(default_run.columns))[:30]
    truth = np.column_stack([default_run.truth_xyz_m, default_run.truth_v_m_s])[:30]
    B = pcrlb(truth, obs, [model.BEARING_ONLY] * 30, TrackerParams())
    assert np.isnan(B).all()


@pytest.mark.parametrize(("dt", "sigma"), [(0.1, 1.0), (1.0, 0.3), (0.37, 2.5)])
def test_process_noise_is_filterpys_discrete_white_noise(dt, sigma):
    from filterpy.common import Q_discrete_white_noise

    want = Q_discrete_white_noise(dim=2, dt=dt, var=sigma**2, block_size=3, order_by_dim=False)
    assert np.allclose(model.process_noise(dt, sigma), want, rtol=1e-12, atol=0)


def test_the_4x4_innovation_inverse_on_floats_is_numpys_and_symmetric():
    """The bearing-range frame's S^-1 by its Cholesky factor on plain floats: as accurate as
    numpy's general inverse on realistic, badly scaled S (m^2 against rad^2), and exactly
    symmetric."""
    from auslun_core.estimation.ekf import inv_small

    rng = np.random.default_rng(11)
    R = NoiseParams().R(True)
    for _ in range(500):
        p_u, Rc = random_pose(rng)
        x = state_at(p_u, Rc, np.array([rng.uniform(100, 2000), rng.uniform(-100, 100), rng.uniform(-100, 100)]))
        H = model.jacobian(x, p_u, Rc)[:, :3]
        A = rng.standard_normal((3, 3))
        S = H @ (A @ A.T * rng.uniform(0.1, 1e4)) @ H.T + R
        S_inv = inv_small(S)
        assert np.array_equal(S_inv, S_inv.T)
        D = np.diag(np.sqrt(np.diag(S)))  # judged on the unit-diagonal scaling
        err = np.abs(D @ S_inv @ D @ (np.linalg.inv(D) @ S @ np.linalg.inv(D)) - np.eye(4)).max()
        assert err < 1e-9
        np.testing.assert_allclose(S_inv, np.linalg.inv(S), rtol=1e-6, atol=1e-12 * np.abs(S_inv).max())

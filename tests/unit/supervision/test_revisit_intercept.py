"""Moving targets: the intercept point (closed-form cases), the revisit scheduler (when it
fires, when it must not), the target's prediction and the forgotten confirm-window velocity."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auslun_core.estimation import RangeSource, TrackerParams, VesselTracker
from auslun_core.estimation.tracker import BearingObservation
from auslun_core.supervision.guidance import intercept, intercept_command, navigation_command, time_to_intercept_s
from auslun_core.supervision.revisit import RevisitParams, next_interval_s, revisit_due

S = 3.0  # USV cruise speed (m/s)


# ============================================================================ intercept geometry
def state(x: float, y: float, vx: float = 0.0, vy: float = 0.0) -> np.ndarray:
    return np.array([x, y, 0.0, vx, vy, 0.0])


@pytest.mark.parametrize("d, v, expected", [
    ((1000.0, 0.0), (0.0, 0.0), 1000.0 / S),  # stationary: time to its position
    ((1000.0, 0.0), (-1.0, 0.0), 1000.0 / (S + 1.0)),  # coming toward the USV
    ((1000.0, 0.0), (1.0, 0.0), 1000.0 / (S - 1.0)),  # running away, slower than the USV
    ((1000.0, 0.0), (0.0, 1.0), 1000.0 / math.sqrt(S * S - 1.0)),  # crossing at right angles
])
def test_time_to_intercept_closed_form(d, v, expected):
    assert time_to_intercept_s(np.array(d), np.array(v), S) == pytest.approx(expected, rel=1e-12)


def test_a_faster_target_running_away_is_pursued_to_its_present_position():
    assert time_to_intercept_s(np.array([600.0, 0.0]), np.array([4.0, 0.0]), S) == pytest.approx(200.0)


def test_the_meeting_point_is_where_both_arrive_together():
    rng = np.random.default_rng(3)
    for _ in range(50):
        pt, pu = rng.uniform(-1500, 1500, 2), rng.uniform(-200, 200, 2)
        v = rng.uniform(-1.5, 1.5, 2)
        ic = intercept(state(*pt, *v), np.eye(6), state(*pu), np.eye(6), S)
        assert np.allclose(ic.point_m, pt + v * ic.time_to_go_s)
        assert np.hypot(*(ic.point_m - pu)) == pytest.approx(S * ic.time_to_go_s, rel=1e-9)


def test_for_a_stationary_target_the_command_is_the_papers():
    Pt = np.diag([25.0, 16.0, 1.0, 1e-10, 1e-10, 1e-10])  # a velocity known to be zero
    Pu = np.diag([4.0, 9.0, 1.0, 1.0, 1.0, 1.0])
    nav, ic = intercept_command(0.0, state(800.0, 300.0), Pt, state(10.0, -20.0), Pu, S)
    ref = navigation_command(0.0, np.array([800.0, 300.0, 0.0]), Pt[:3, :3], np.array([10.0, -20.0, 0.0]),
                             Pu[:3, :3])
    assert np.allclose(nav.vector_m, ref.vector_m) and nav.heading_rad == pytest.approx(ref.heading_rad)
    assert np.allclose(nav.covariance_m2[:2, :2], ref.covariance_m2[:2, :2], rtol=1e-3)
    assert nav.heading_sigma_rad == pytest.approx(ref.heading_sigma_rad, rel=1e-3)
    assert np.allclose(ic.point_m, [800.0, 300.0])


def test_a_drifting_target_is_led_and_its_velocity_uncertainty_reaches_the_heading():
    Pu = np.diag([4.0, 4.0, 1.0, 1.0, 1.0, 1.0])
    sure = np.diag([4.0, 4.0, 1.0, 1e-4, 1e-4, 1e-4])
    unsure = np.diag([4.0, 4.0, 1.0, 0.25, 0.25, 1e-4])
    nav, ic = intercept_command(0.0, state(1000.0, 0.0, 0.0, 1.0), sure, state(0.0, 0.0), Pu, S)
    assert ic.point_m[1] == pytest.approx(1000.0 / math.sqrt(S * S - 1.0))  # ahead of the target, not at it
    assert nav.heading_rad == pytest.approx(math.atan2(ic.point_m[1], 1000.0))
    nav2, _ = intercept_command(0.0, state(1000.0, 0.0, 0.0, 1.0), unsure, state(0.0, 0.0), Pu, S)
    assert nav2.heading_sigma_rad > 5 * nav.heading_sigma_rad


# ============================================================================ scheduler
P = RevisitParams()


def test_a_revisit_is_due_when_the_predicted_sigma_exceeds_its_share_of_the_distance():
    why = revisit_due(100.0, 70.0, 40.0, 600.0, P)  # need max(10, 0.05 * 600) = 30 m
    assert why is not None and "sigma 40 m exceeds 30 m" in why
    assert revisit_due(100.0, 70.0, 29.0, 600.0, P) is None


def test_a_revisit_is_due_every_t_revisit_at_the_latest():
    why = revisit_due(100.0, 100.0 - P.max_interval_s, 1.0, 600.0, P)
    assert why is not None and "T_revisit" in why
    assert revisit_due(100.0, 100.0 - P.max_interval_s + 1.0, 1.0, 600.0, P) is None


def test_never_twice_within_the_least_interval_nor_when_disabled():
    assert revisit_due(100.0, 100.0 - P.min_interval_s + 0.5, 500.0, 600.0, P) is None
    assert revisit_due(100.0, 0.0, 500.0, 600.0, RevisitParams(enabled=False)) is None


def test_close_in_only_the_uncertainty_rule_applies_with_its_floor():
    close = 0.75 * P.close_m
    assert revisit_due(100.0, 0.0, 5.0, close, P) is None  # interval passed, but close and sure
    why = revisit_due(100.0, 0.0, 25.0, close, P)  # close, but the target is not where it is thought
    assert why is not None and "exceeds 10 m" in why
    # just outside close_m the interval rule still applies
    assert "T_revisit" in (revisit_due(100.0, 0.0, 5.0, 1.25 * P.close_m, P) or "")


def test_a_large_correction_shortens_the_interval_and_small_ones_grow_it_back():
    # a revisit that moved the target 40 m after 60 s of prediction: a turn's error grows with
    # the square of time, so 10 m is reached after 60 * sqrt(10 / 40) = 30 s
    short = next_interval_s(P.max_interval_s, 60.0, 40.0, P)
    assert short == pytest.approx(30.0)
    why = revisit_due(100.0, 100.0 - 31.0, 1.0, 600.0, P, short)
    assert why is not None and "shortened" in why and "T_revisit 30 s" in why
    assert revisit_due(100.0, 100.0 - 29.0, 1.0, 600.0, P, short) is None
    # never below the least interval, never above T_revisit
    assert next_interval_s(P.max_interval_s, 60.0, 1e4, P) == P.min_interval_s
    assert next_interval_s(P.max_interval_s, 60.0, 1.0, P) == P.max_interval_s
    # a correction within sigma_min_m grows the current interval back by sqrt(10 / c)
    assert next_interval_s(30.0, 30.0, 2.5, P) == pytest.approx(min(60.0, 30.0 * 2.0))
    assert next_interval_s(30.0, 30.0, 10.0, P) == pytest.approx(30.0)
    # off: T_revisit stays
    off = RevisitParams(adaptive_interval=False)
    assert next_interval_s(off.max_interval_s, 60.0, 40.0, off) == off.max_interval_s


@pytest.mark.parametrize("kw, field", [({"max_interval_s": 0.0}, "revisit.max_interval_s"),
                                       ({"updates": 0}, "revisit.updates"),
                                       ({"min_interval_s": 90.0}, "revisit.min_interval_s"),
                                       ({"sigma_min_m": -1.0}, "revisit.sigma_min_m")])
def test_revisit_parameters_are_validated(kw, field):
    with pytest.raises(ValueError, match=field):
        RevisitParams(**kw)


# ============================================================================ prediction
def laser_frame(t: float, x_m: float) -> BearingObservation:
    """A frame of a target straight ahead of a camera at the origin (optical axis +x)."""
    p_u = np.array([0.0, 0.0, 7.5])
    eps = math.atan2(7.5, x_m)
    return BearingObservation(t, p_u, np.eye(3), 0.0, eps, True, 0.95, 0.0, 0.0, True, x_m, None)


def test_a_predicted_track_grows_its_covariance_and_counts_no_frame():
    tr = VesselTracker(TrackerParams(source=RangeSource.LASER))
    assert not tr.predict(1.0).valid
    for k in range(12):
        tr.step(laser_frame(float(k), 500.0))
    frames = tr.counters["frames"]
    now = tr.predict(11.0)
    later = tr.predict(71.0)
    assert later.reason == "predicted" and not later.updated
    assert later.position_sigma_m > 3 * now.position_sigma_m
    assert tr.counters["frames"] == frames
    assert later.t_s == pytest.approx(71.0) and tr.filter is not None and tr.filter.t_s == pytest.approx(71.0)


def test_forgetting_the_velocity_keeps_the_position_and_restarts_the_velocity_from_the_prior():
    tr = VesselTracker(TrackerParams(source=RangeSource.LASER))
    for k in range(12):
        tr.step(laser_frame(float(k), 500.0 + 2.0 * k))  # moving 2 m/s along x
    f = tr.filter
    assert f is not None and f.x[3] > 1.0
    x_before, Ppos_before = f.x[:3].copy(), f.P[:3, :3].copy()
    tr.forget_velocity(1.0)
    assert np.allclose(f.x[:3], x_before) and np.allclose(f.P[:3, :3], Ppos_before)
    assert np.allclose(f.x[3:], 0.0)
    assert f.P[3, 3] == f.P[4, 4] == 1.0 and np.allclose(f.P[:3, 3:], 0.0)
    assert np.all(np.linalg.eigvalsh(f.P) > 0)


def test_the_intercept_jacobian_matches_central_differences():
    from auslun_core.supervision.guidance import _intercept_jacobian, _numeric_jacobian

    rng = np.random.default_rng(11)
    for _ in range(100):
        xt = state(*rng.uniform(-1500, 1500, 2), *rng.uniform(-1.5, 1.5, 2))
        xu = state(*rng.uniform(-200, 200, 2))
        _, _, J = _intercept_jacobian(xt, xu, S)
        assert np.allclose(J, _numeric_jacobian(xt, xu, S), rtol=1e-3, atol=1e-4)  # differences: O(h^2)

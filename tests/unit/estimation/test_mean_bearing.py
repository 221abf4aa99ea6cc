"""Bearings fused as their mean over a short window (the target seen in passing in GUIDE),
and the continuous white-noise acceleration of the target's moving mode."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auslun_core.estimation import model
from auslun_core.estimation.gating import RangeSource
from auslun_core.estimation.imm import ContinuousCVFilter, IMMFilter, IMMParams
from auslun_core.estimation.model import NoiseParams
from auslun_core.estimation.track import BearingObservation, TrackerParams, mean_bearing
from auslun_core.estimation.tracker import VesselTracker
from auslun_core.frames import R_L_C

P_U = np.array([0.0, 0.0, 60.0])


def _frame(t: float, xy: np.ndarray, rng: np.random.Generator, noise_rad: float, *, rng_m: float | None = None,
           pod_jitter_rad: float = 0.0) -> BearingObservation:
    """A frame of a vessel at ``xy`` on the water, seen from ``P_U`` (the UAV hovering within
    centimetres) with the pod pointed near it, the bearing with noise."""
    p_u = P_U + rng.normal(0.0, 0.02, 3)
    d = np.r_[xy, 0.0] - p_u
    R = R_L_C(math.atan2(-d[2], math.hypot(d[0], d[1])) + rng.normal(0, pod_jitter_rad),
              math.atan2(d[1], d[0]) + rng.normal(0, pod_jitter_rad))
    h = model.measure(np.r_[xy, 0.0, 0.0, 0.0, 0.0], p_u, R)
    return BearingObservation(t, p_u, R, float(h[1] + rng.normal(0, noise_rad)), float(h[2] + rng.normal(0, noise_rad)),
                              True, 0.95, 0.0, 0.0, True, laser_range_m=rng_m)


def _line_of_sight(o: BearingObservation) -> np.ndarray:
    d = o.R_L_C @ np.array([1.0, math.tan(o.alpha_rad), -math.tan(o.epsilon_rad)])
    return d / np.linalg.norm(d)


def test_mean_bearing_is_the_mean_line_of_sight_at_the_mean_time():
    rng = np.random.default_rng(5)
    frames = [_frame(10.0 + 0.1 * k, np.array([900.0, 300.0]), rng, math.radians(0.7), pod_jitter_rad=0.01)
              for k in range(5)]
    m = mean_bearing(frames)
    want = sum(_line_of_sight(o) for o in frames)
    got = _line_of_sight(m)
    assert np.allclose(got, want / np.linalg.norm(want), atol=1e-12)
    assert m.t_s == pytest.approx(10.2) and m.angle_frames == 5
    assert np.allclose(m.uav_position_m, np.mean([o.uav_position_m for o in frames], axis=0))
    assert m.laser_range_m is None and m.datalink_range_m is None
    assert mean_bearing(frames[:1]) is frames[0]
    with pytest.raises(ValueError, match="frames"):
        mean_bearing([])


def test_the_mean_of_n_bearings_carries_the_information_of_n_updates():
    # a still vessel under the target's quiet motion model (sigma_a 0.02 m/s^2): fused frame by
    # frame, or in windows of 5 frames as their mean, the track ends within a small part of its
    # sigma of the same place, with the same covariance (under the paper's sigma_a of a USV,
    # 0.5 m/s^2, the window would lose a third: the mean is for slow vessels)
    truth = np.array([1100.0, -250.0])
    params = TrackerParams(source=RangeSource.LASER, noise=NoiseParams(accel_sigma_m_s2=0.02))
    rng = np.random.default_rng(21)
    start = [_frame(0.1 * k, truth, rng, math.radians(0.71), rng_m=float(np.hypot(*truth)) + rng.normal(0, 1.0))
             for k in range(12)]
    frames = [_frame(1.2 + 0.1 * k, truth, rng, math.radians(0.71)) for k in range(400)]
    one, mean = VesselTracker(params), VesselTracker(params)
    for o in start:
        one.step(o)
        mean.step(o)
    assert one.filter is not None and mean.filter is not None
    for o in frames:
        one.step(o)
    for k in range(0, len(frames), 5):
        mean.step(mean_bearing(frames[k:k + 5]))
    t_end = frames[-1].t_s
    a, b = one.predict(t_end), mean.predict(t_end)
    sigma = math.sqrt(a.P[0, 0] + a.P[1, 1])
    assert np.linalg.norm(a.x[:2] - b.x[:2]) < 0.05 * sigma
    ratio = np.trace(b.P[:2, :2]) / np.trace(a.P[:2, :2])
    assert 0.97 < ratio < 1.03
    # one update per window
    assert mean.counters["bearing_only"] == len(frames) // 5


def test_angle_frames_below_one_is_refused():
    t = VesselTracker(TrackerParams(source=RangeSource.LASER))
    o = _frame(0.0, np.array([500.0, 0.0]), np.random.default_rng(0), 0.0)
    with pytest.raises(ValueError, match="angle_frames"):
        t._R_of(BearingObservation(o.t_s, o.uav_position_m, o.R_L_C, o.alpha_rad, o.epsilon_rad, True, 0.9,
                                   0.0, 0.0, angle_frames=0))


@pytest.mark.parametrize("dt, psd", [(0.1, 4e-5), (0.5, 1e-3), (2.0, 0.3)])
def test_continuous_process_noise_is_filterpys(dt, psd):
    from filterpy.common import Q_continuous_white_noise

    want = Q_continuous_white_noise(dim=2, dt=dt, spectral_density=psd, block_size=3, order_by_dim=False)
    assert np.allclose(model.process_noise_continuous(dt, psd), want, rtol=1e-12, atol=0)


def test_the_moving_mode_grows_alike_in_any_steps():
    # the continuous model: ten steps of 0.1 s and one of 1 s give the same covariance (the
    # discrete one does not: its velocity variance per second scales with the step)
    P0 = np.diag([4.0, 4.0, 1.0, 0.01, 0.01, 0.0001])
    x0 = np.array([500.0, 100.0, 0.0, 0.4, 0.1, 0.0])
    fine, coarse = ContinuousCVFilter(x0, P0, 0.0, 1e-3), ContinuousCVFilter(x0, P0, 0.0, 1e-3)
    for k in range(1, 11):
        fine.predict(0.1 * k)
    coarse.predict(1.0)
    assert np.allclose(fine.P, coarse.P, rtol=1e-9, atol=1e-12)
    imm = IMMFilter(x0, P0, 0.0, 0.02, IMMParams(moving_accel_psd_m2_s3=1e-3))
    assert isinstance(imm.models[1], ContinuousCVFilter)
    with pytest.raises(ValueError, match="moving_accel_psd_m2_s3"):
        IMMParams(moving_accel_psd_m2_s3=0.0)


def test_an_estimate_is_carried_to_a_later_frame_at_its_velocity():
    # the target's estimate stays at its in-passing bearings' mean time; the intercept and the
    # handoff error carry it to their own time (track.carried), its velocity and P kept
    from auslun_core.estimation.track import TrackEstimate, carried

    x = np.array([100.0, -50.0, 0.0, 0.4, -0.3, 0.0])
    est = TrackEstimate(10.0, x, np.eye(6), True, "bearing_only")
    at = carried(est, 10.25)
    np.testing.assert_allclose(at, [100.1, -50.075, 0.0, 0.4, -0.3, 0.0])
    assert est.x[0] == 100.0  # the estimate itself is not moved
    assert carried(est, 10.0) is est.x

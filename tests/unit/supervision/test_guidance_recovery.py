"""Guidance (eqs. navigation_vector, navigation_heading) and recovery (eqs. fov_expansion,
spiral_scan) against hand values."""

import math

import numpy as np
import pytest

from auslun_core.supervision.guidance import navigation_command
from auslun_core.supervision.recovery import RecoveryParams, RecoveryScan, expanded_hfov, spiral_offsets

DEG = math.pi / 180


def test_navigation_vector_and_heading():
    cmd = navigation_command(3.0, np.array([100.0, 200.0, 0.0]), np.eye(3), np.array([100.0, 100.0, 0.0]), np.eye(3))
    assert np.allclose(cmd.vector_m, [0.0, 100.0, 0.0])
    assert math.isclose(cmd.heading_rad, math.pi / 2)  # due north = +y = 90 deg CCW from east
    assert math.isclose(cmd.distance_m, 100.0)
    # independent tracks: covariances add
    assert np.allclose(cmd.covariance_m2, 2 * np.eye(3))
    # heading sigma: lateral sigma sqrt(2) m at 100 m
    assert math.isclose(cmd.heading_sigma_rad, math.sqrt(2) / 100.0, rel_tol=1e-12)
    assert math.isclose(cmd.distance_sigma_m, math.sqrt(2), rel_tol=1e-12)


def test_heading_quadrants():
    for ang in (-170, -90, -10, 0, 45, 135, 179):
        t = np.array([math.cos(math.radians(ang)), math.sin(math.radians(ang)), 0.0]) * 500
        cmd = navigation_command(0.0, t, np.zeros((3, 3)), np.zeros(3), np.zeros((3, 3)))
        assert math.isclose(cmd.heading_rad, math.radians(ang), abs_tol=1e-12)


def test_fov_expansion_is_capped():
    assert math.isclose(expanded_hfov(2.36 * DEG, 63.49 * DEG, 1.5), 3.54 * DEG)
    assert expanded_hfov(50 * DEG, 63.49 * DEG, 1.5) == 63.49 * DEG


def test_spiral_offsets_follow_the_equation():
    p = RecoveryParams()
    for t in (0.0, 3.75, 7.5, 15.0, 22.0):
        dp, dy = spiral_offsets(t, p)
        assert math.isclose(dp, 0.01 * DEG * t * math.sin(2 * math.pi * t / 15.0), abs_tol=1e-15)
        assert math.isclose(dy, 0.033 * DEG * t * math.cos(2 * math.pi * t / 15.0), abs_tol=1e-15)
    # the envelope grows: after one period the yaw offset is A_y * T
    assert math.isclose(spiral_offsets(15.0, p)[1], 0.033 * DEG * 15.0)


def test_recovery_scan_expands_holds_then_spirals_rate_limited():
    p = RecoveryParams(rate_limit_rad_s=10 * DEG, expansion_hold_s=2.0, yaw_envelope_rate_rad_s=5 * DEG,
                       pitch_envelope_rate_rad_s=5 * DEG)
    scan = RecoveryScan(10.0, 3 * DEG, 20 * DEG, 4 * DEG, 60 * DEG, p)
    pitch, yaw, hfov = scan.command(11.0)
    assert (pitch, yaw) == (3 * DEG, 20 * DEG) and math.isclose(hfov, 6 * DEG)
    assert scan.phase(11.0) == "expand" and scan.phase(12.5) == "spiral"
    prev = scan.command(12.0)
    for k in range(1, 200):
        t = 12.0 + 0.1 * k
        cur = scan.command(t)
        step = max(abs(cur[0] - prev[0]), abs(cur[1] - prev[1]))
        assert step <= 10 * DEG * 0.1 + 1e-12
        prev = cur
    assert prev != (3 * DEG, 20 * DEG, 6 * DEG)  # the spiral moved the pod


def test_rate_limit_binds_on_a_fast_spiral():
    p = RecoveryParams(rate_limit_rad_s=0.5 * DEG, expansion_hold_s=0.0, yaw_envelope_rate_rad_s=5 * DEG,
                       pitch_envelope_rate_rad_s=5 * DEG)
    scan = RecoveryScan(0.0, 0.0, 0.0, 4 * DEG, 60 * DEG, p)
    t, prev = 0.0, scan.command(0.0)
    for _ in range(50):
        t += 0.1
        cur = scan.command(t)
        assert max(abs(cur[0] - prev[0]), abs(cur[1] - prev[1])) <= 0.5 * DEG * 0.1 + 1e-15
        prev = cur
    dp, dy = spiral_offsets(t, p)
    assert abs(prev[1] - dy) > 1 * DEG  # the limited command lags the unlimited spiral


def test_invalid_recovery_parameters():
    with pytest.raises(ValueError, match="fov_expansion"):
        RecoveryParams(fov_expansion=0.5)
    with pytest.raises(ValueError, match="scan_period_s"):
        RecoveryParams(scan_period_s=0)

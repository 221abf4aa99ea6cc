"""Unit tests for auslun_core.frames (ENU local frame, FLU body/camera, pitch down, yaw left)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from auslun_core.frames import R_B_C, R_L_B, R_L_C, rot_x, rot_y, rot_z, wrap_angle_deg, wrap_angle_rad

D = math.radians
C30, S30 = math.sqrt(3.0) / 2.0, 0.5
ANGLES = [0.0, 0.3, -1.2, math.pi / 2, math.pi, 2.5, -3.0, 7.0]


# --------------------------------------------------------------------------- elementary rotations
@pytest.mark.parametrize("rot", [rot_x, rot_y, rot_z])
@pytest.mark.parametrize("angle", ANGLES)
def test_elementary_rotations_are_proper(rot, angle):
    R = rot(angle)
    assert R.shape == (3, 3)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-14)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-14)
    # the inverse rotation is the rotation by -angle
    np.testing.assert_allclose(rot(angle) @ rot(-angle), np.eye(3), atol=1e-14)


@pytest.mark.parametrize("rot", [rot_x, rot_y, rot_z])
def test_zero_rotation_is_identity(rot):
    np.testing.assert_array_equal(rot(0.0), np.eye(3))


def test_rot_x_is_right_handed():
    # +y rotates towards +z
    np.testing.assert_allclose(rot_x(D(90)) @ [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], atol=1e-15)
    np.testing.assert_allclose(rot_x(D(30)) @ [0.0, 1.0, 0.0], [0.0, C30, S30], atol=1e-15)


def test_rot_z_is_counter_clockwise_from_above():
    # +x (east) rotates towards +y (north)
    np.testing.assert_allclose(rot_z(D(90)) @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(rot_z(D(30)) @ [1.0, 0.0, 0.0], [C30, S30, 0.0], atol=1e-15)


@pytest.mark.parametrize("deg", [1.0, 30.0, 45.0, 89.0])
def test_rot_y_positive_tilts_forward_axis_down(deg):
    a = D(deg)
    v = rot_y(a) @ [1.0, 0.0, 0.0]
    assert v[2] < 0.0
    np.testing.assert_allclose(v, [math.cos(a), 0.0, -math.sin(a)], atol=1e-15)
    # and +z (up) tilts forward
    np.testing.assert_allclose(rot_y(a) @ [0.0, 0.0, 1.0], [math.sin(a), 0.0, math.cos(a)], atol=1e-15)


# --------------------------------------------------------------------------- pod and body rotations
def test_R_B_C_pitch30_down_yaw90_left_optical_axis():
    v = R_B_C(D(30), D(90)) @ [1.0, 0.0, 0.0]
    np.testing.assert_allclose(v, [0.0, C30, -S30], atol=1e-15)


def test_R_B_C_full_matrix_is_Rz_yaw_times_Ry_pitch():
    # Columns computed by hand: camera x -> (0, cos30, -sin30); camera y (left) is unaffected by the
    # pitch and is then yawed to -x; camera z -> Ry: (sin30, 0, cos30) -> Rz(90): (0, sin30, cos30).
    # (The reverse order Ry @ Rz would send camera x to (0, 1, 0).)
    expected = np.array([[0.0, -1.0, 0.0], [C30, 0.0, S30], [-S30, 0.0, C30]])
    np.testing.assert_allclose(R_B_C(D(30), D(90)), expected, atol=1e-15)


def test_R_B_C_pure_pitch_and_pure_yaw():
    np.testing.assert_allclose(R_B_C(D(90), 0.0) @ [1.0, 0.0, 0.0], [0.0, 0.0, -1.0], atol=1e-15)  # nadir
    np.testing.assert_allclose(R_B_C(0.0, D(-90)) @ [1.0, 0.0, 0.0], [0.0, -1.0, 0.0], atol=1e-15)  # right


def test_R_L_B_yaw90_maps_forward_to_north():
    R = R_L_B(0.0, 0.0, D(90))
    np.testing.assert_allclose(R @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(R @ [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], atol=1e-15)  # left -> west
    np.testing.assert_allclose(R @ [0.0, 0.0, 1.0], [0.0, 0.0, 1.0], atol=1e-15)


def test_R_L_B_positive_roll_raises_left_wing():
    np.testing.assert_allclose(R_L_B(D(30), 0.0, 0.0) @ [0.0, 1.0, 0.0], [0.0, C30, S30], atol=1e-15)


def test_R_L_B_positive_pitch_is_nose_down():
    np.testing.assert_allclose(R_L_B(0.0, D(30), 0.0) @ [1.0, 0.0, 0.0], [C30, 0.0, -S30], atol=1e-15)


def test_R_L_B_is_zyx_order():
    # roll 90 then pitch 90: body left -> (Rx) up -> (Ry) forward.  The order Rx @ Ry would give up.
    np.testing.assert_allclose(R_L_B(D(90), D(90), 0.0) @ [0.0, 1.0, 0.0], [1.0, 0.0, 0.0], atol=1e-15)
    # pitch then yaw: forward -> down-forward -> yawed left
    np.testing.assert_allclose(R_L_B(0.0, D(30), D(90)) @ [1.0, 0.0, 0.0], [0.0, C30, -S30], atol=1e-15)


@pytest.mark.parametrize("att", [(0.1, -0.2, 2.0), (-0.4, 0.3, -1.0), (1.0, 1.2, 3.0)])
def test_R_L_B_is_proper(att):
    R = R_L_B(*att)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-14)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-14)


def test_R_L_C_composes_body_and_pod():
    # UAV yawed 90 left, pod yawed 90 right: optical axis points east.
    np.testing.assert_allclose(
        R_L_C(0.0, D(-90), yaw_left_rad=D(90)) @ [1.0, 0.0, 0.0], [1.0, 0.0, 0.0], atol=1e-15
    )
    # UAV nose 10 down, pod 20 down: axis 30 below the horizon.
    np.testing.assert_allclose(
        R_L_C(D(20), 0.0, pitch_down_rad=D(10)) @ [1.0, 0.0, 0.0], [C30, 0.0, -S30], atol=1e-15
    )
    # default attitude is level
    np.testing.assert_allclose(R_L_C(D(30), D(90)), R_B_C(D(30), D(90)), atol=1e-15)


# --------------------------------------------------------------------------- wrapping
@pytest.mark.parametrize(
    ("x", "expected"),
    [
        (0.0, 0.0),
        (0.5, 0.5),
        (-0.5, -0.5),
        (math.pi, -math.pi),
        (-math.pi, -math.pi),
        (3 * math.pi, -math.pi),
        (1.5 * math.pi, -0.5 * math.pi),
        (-1.5 * math.pi, 0.5 * math.pi),
        (7.0, 7.0 - 2 * math.pi),
        (-7.0, -7.0 + 2 * math.pi),
        (10.0, 10.0 - 4 * math.pi),
    ],
)
def test_wrap_angle_rad_scalar(x, expected):
    got = wrap_angle_rad(x)
    assert isinstance(got, float)
    assert got == pytest.approx(expected, abs=1e-12)


def test_wrap_angle_rad_int_input_returns_float():
    got = wrap_angle_rad(4)
    assert isinstance(got, float)
    assert got == pytest.approx(4 - 2 * math.pi, abs=1e-12)


def test_wrap_angle_rad_array():
    x = np.array([[-3 * math.pi, -math.pi, 0.0], [math.pi, 1.5 * math.pi, 10.0]])
    got = wrap_angle_rad(x)
    assert isinstance(got, np.ndarray)
    assert got.shape == (2, 3)
    expected = np.array([[-math.pi, -math.pi, 0.0], [-math.pi, -0.5 * math.pi, 10.0 - 4 * math.pi]])
    np.testing.assert_allclose(got, expected, atol=1e-12)
    assert np.all(got >= -math.pi) and np.all(got < math.pi)


@pytest.mark.parametrize(
    ("x", "expected"),
    [
        (0.0, 0.0),
        (179.0, 179.0),
        (180.0, -180.0),
        (-180.0, -180.0),
        (190.0, -170.0),
        (-190.0, 170.0),
        (360.0, 0.0),
        (720.5, 0.5),
        (-540.0, -180.0),
    ],
)
def test_wrap_angle_deg_scalar(x, expected):
    got = wrap_angle_deg(x)
    assert isinstance(got, float)
    assert got == pytest.approx(expected, abs=1e-12)


def test_wrap_angle_deg_array():
    got = wrap_angle_deg(np.array([-190.0, 180.0, 359.0, 45.0]))
    assert isinstance(got, np.ndarray)
    np.testing.assert_allclose(got, [170.0, -180.0, -1.0, 45.0], atol=1e-12)


@settings(database=None, deadline=None)
@given(st.floats(min_value=-1e6, max_value=1e6, allow_nan=False))
def test_wrap_angle_rad_property(x):
    w = wrap_angle_rad(x)
    assert -math.pi <= w <= math.pi
    # same angle
    assert math.cos(w) == pytest.approx(math.cos(x), abs=1e-9)
    assert math.sin(w) == pytest.approx(math.sin(x), abs=1e-9)
    # array form agrees with scalar form
    assert float(wrap_angle_rad(np.array([x]))[0]) == pytest.approx(w, abs=1e-12)


@settings(database=None, deadline=None)
@given(st.floats(min_value=-1e6, max_value=1e6, allow_nan=False))
def test_wrap_angle_deg_property(x):
    w = wrap_angle_deg(x)
    assert -180.0 <= w < 180.0
    k = (x - w) / 360.0
    assert k == pytest.approx(round(k), abs=1e-9)


@pytest.mark.parametrize(
    ("fn", "x", "half"),
    [
        (wrap_angle_rad, float(np.nextafter(-math.pi, -math.inf)), math.pi),
        (wrap_angle_deg, float(np.nextafter(-180.0, -math.inf)), 180.0),
    ],
    ids=["rad", "deg"],
)
def test_wrap_just_below_lower_bound_stays_half_open(fn, x, half):
    w = fn(x)
    assert -half <= w < half


def test_written_out_rotations_equal_their_products():
    # R_L_B, R_B_C and R_L_C are written out on floats: held to the rotation products they stand for
    rng = np.random.default_rng(11)
    for roll, pitch, yaw in rng.uniform(-math.pi, math.pi, (200, 3)):
        np.testing.assert_allclose(R_L_B(roll, pitch, yaw), rot_z(yaw) @ rot_y(pitch) @ rot_x(roll), atol=1e-14)
        np.testing.assert_allclose(R_B_C(pitch, yaw), rot_z(yaw) @ rot_y(pitch), atol=1e-14)
    # and R_L_C, the product of the two, written out as well
    for roll, pitch, yaw, pp, py in rng.uniform(-math.pi, math.pi, (200, 5)):
        np.testing.assert_allclose(R_L_C(pp, py, roll, pitch, yaw), R_L_B(roll, pitch, yaw) @ R_B_C(pp, py), atol=1e-14)

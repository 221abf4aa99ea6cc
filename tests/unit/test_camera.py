"""Unit tests for auslun_core.camera (paper eqs. target_pixel_to_angles, target_camera_position,
target_inertial_position, measurement_function, camera_coordinate; the true footprint)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely import affinity
from shapely.geometry import LineString, Polygon

from auslun_core.camera import (
    ZoomModel,
    angles_to_pixel,
    bearing_range_to_camera,
    camera_to_bearing_range,
    camera_to_local,
    footprint,
    footprint_xy,
    hfov_from_vfov,
    image_ray_ground_hits,
    local_to_camera,
    measure,
    pixel_to_angles,
    vfov_from_hfov,
)
from auslun_core.frames import R_L_B, R_L_C, rot_y
from auslun_core.params import HFOV_MAX_DEG, HFOV_MIN_DEG

D = math.radians
HYP = settings(database=None, deadline=None, max_examples=200)


# --------------------------------------------------------------------------- field of view
def test_vfov_hand_value_16_9():
    hfov = D(60.0)
    expected = 2.0 * math.atan(math.tan(D(30.0)) * 9.0 / 16.0)
    got = vfov_from_hfov(hfov, 16.0 / 9.0)
    assert got == pytest.approx(expected, rel=1e-13)
    assert math.degrees(got) == pytest.approx(35.98, abs=0.01)
    # not the naive linear scaling 60 * 9/16 = 33.75 deg
    assert math.degrees(got) != pytest.approx(33.75, abs=0.5)


def test_vfov_aspect_one_is_hfov_and_hfov_from_vfov_hand_value():
    assert vfov_from_hfov(D(50.0), 1.0) == pytest.approx(D(50.0), rel=1e-14)
    # tan(V/2) = tan(45 deg) = 1 and aspect 2 -> H = 2 atan(2)
    assert hfov_from_vfov(D(90.0), 2.0) == pytest.approx(2.0 * math.atan(2.0), rel=1e-14)


@HYP
@given(
    st.floats(min_value=D(0.5), max_value=D(170.0)),
    st.floats(min_value=0.25, max_value=4.0),
)
def test_fov_conversions_are_inverse(hfov, aspect):
    v = vfov_from_hfov(hfov, aspect)
    assert 0.0 < v < math.pi
    assert hfov_from_vfov(v, aspect) == pytest.approx(hfov, rel=1e-10)


# --------------------------------------------------------------------------- pixel <-> angles
def test_pixel_centre_is_on_axis():
    assert pixel_to_angles(0.0, 0.0, D(60), D(34)) == (0.0, 0.0)


def test_pixel_signs_and_edges():
    H, V = D(60.0), D(40.0)
    a, e = pixel_to_angles(1.0, 0.0, H, V)  # right edge
    assert a < 0.0 and e == 0.0
    assert a == pytest.approx(-H / 2, rel=1e-14)
    a, e = pixel_to_angles(-1.0, 0.0, H, V)  # left edge
    assert a == pytest.approx(H / 2, rel=1e-14)
    a, e = pixel_to_angles(0.0, 1.0, H, V)  # bottom edge
    assert e > 0.0 and a == 0.0
    assert e == pytest.approx(V / 2, rel=1e-14)
    a, e = pixel_to_angles(0.0, -1.0, H, V)  # top edge
    assert e == pytest.approx(-V / 2, rel=1e-14)


def test_pixel_to_angles_is_not_linear_in_u():
    # HFOV 90: tan(45) = 1, so u = 0.5 -> alpha = -atan(0.5) (not -22.5 deg)
    a, e = pixel_to_angles(0.5, -0.5, D(90.0), D(90.0))
    assert a == pytest.approx(-math.atan(0.5), rel=1e-14)
    assert e == pytest.approx(-math.atan(0.5), rel=1e-14)
    assert math.degrees(a) != pytest.approx(-22.5, abs=0.1)


@HYP
@given(
    st.floats(min_value=-1.0, max_value=1.0),
    st.floats(min_value=-1.0, max_value=1.0),
    st.floats(min_value=D(HFOV_MIN_DEG), max_value=D(HFOV_MAX_DEG)),
    st.floats(min_value=1.0, max_value=2.5),
)
def test_pixel_angles_round_trip(u, v, hfov, aspect):
    vfov = vfov_from_hfov(hfov, aspect)
    a, e = pixel_to_angles(u, v, hfov, vfov)
    assert abs(a) <= hfov / 2 + 1e-15 and abs(e) <= vfov / 2 + 1e-15
    u2, v2 = angles_to_pixel(a, e, hfov, vfov)
    assert u2 == pytest.approx(u, abs=1e-12)
    assert v2 == pytest.approx(v, abs=1e-12)


def test_angles_to_pixel_outside_image():
    u, v = angles_to_pixel(D(-40.0), D(30.0), D(60.0), D(40.0))
    assert u > 1.0 and v > 1.0


# --------------------------------------------------------------------------- bearing-range <-> camera
@pytest.mark.parametrize(
    ("rng", "a_deg", "e_deg", "expected"),
    [
        (5.0, 0.0, 0.0, (5.0, 0.0, 0.0)),
        (math.sqrt(2.0), 45.0, 0.0, (1.0, 1.0, 0.0)),  # left -> +y
        (math.sqrt(2.0), -45.0, 0.0, (1.0, -1.0, 0.0)),  # right -> -y
        (math.sqrt(2.0), 0.0, 45.0, (1.0, 0.0, -1.0)),  # down -> -z
        (2.0 * math.sqrt(3.0), 45.0, 45.0, (2.0, 2.0, -2.0)),
    ],
)
def test_bearing_range_to_camera_hand_values(rng, a_deg, e_deg, expected):
    np.testing.assert_allclose(bearing_range_to_camera(rng, D(a_deg), D(e_deg)), expected, atol=1e-14)


@HYP
@given(
    st.floats(min_value=0.1, max_value=5000.0),
    st.floats(min_value=-1.4, max_value=1.4),
    st.floats(min_value=-1.4, max_value=1.4),
)
def test_bearing_range_to_camera_matches_paper_equation(rng, a, e):
    p = bearing_range_to_camera(rng, a, e)
    assert np.linalg.norm(p) == pytest.approx(rng, rel=1e-12)
    # direction along (1, tan a, -tan e), in front of the camera
    assert p[0] > 0.0
    np.testing.assert_allclose(p / p[0], [1.0, math.tan(a), -math.tan(e)], rtol=1e-11, atol=1e-12)
    # and back
    r2, a2, e2 = camera_to_bearing_range(p)
    assert r2 == pytest.approx(rng, rel=1e-12)
    assert a2 == pytest.approx(a, abs=1e-12)
    assert e2 == pytest.approx(e, abs=1e-12)


@pytest.mark.parametrize(
    ("p", "expected"),
    [
        ((3.0, 0.0, 0.0), (3.0, 0.0, 0.0)),
        ((1.0, 1.0, 0.0), (math.sqrt(2.0), math.pi / 4, 0.0)),
        ((1.0, 0.0, -1.0), (math.sqrt(2.0), 0.0, math.pi / 4)),
        ((1.0, 0.0, 1.0), (math.sqrt(2.0), 0.0, -math.pi / 4)),
        ((3.0, -4.0, 0.0), (5.0, -math.atan2(4.0, 3.0), 0.0)),
    ],
)
def test_camera_to_bearing_range_hand_values(p, expected):
    got = camera_to_bearing_range(np.array(p))
    assert got == pytest.approx(expected, abs=1e-14)


# --------------------------------------------------------------------------- camera <-> local
def test_hand_example_pitch45_centre_pixel():
    p_uav = np.array([0.0, 0.0, 10.0])
    R = R_L_C(D(45.0), 0.0)
    a, e = pixel_to_angles(0.0, 0.0, D(60.0), vfov_from_hfov(D(60.0), 16 / 9))
    p_C = bearing_range_to_camera(10.0 * math.sqrt(2.0), a, e)
    p_L = camera_to_local(p_C, p_uav, R)
    np.testing.assert_allclose(p_L, [10.0, 0.0, 0.0], atol=1e-12)
    # measured in the camera frame: the point is on the optical axis
    np.testing.assert_allclose(measure(p_L, p_uav, R), [10.0 * math.sqrt(2.0), 0.0, 0.0, 10.0], atol=1e-12)
    # the same point seen by a level camera is 45 deg down
    np.testing.assert_allclose(measure(p_L, p_uav, np.eye(3)), [10.0 * math.sqrt(2.0), 0.0, D(45.0), 10.0],
                               atol=1e-12)


def test_hand_example_yaw_left_and_offset_uav():
    # pod 45 down, 90 left, UAV at (1, 2, 10): the axis hits the water 10 m north of the foot.
    p_uav = np.array([1.0, 2.0, 10.0])
    R = R_L_C(D(45.0), D(90.0))
    p_L = camera_to_local(bearing_range_to_camera(10.0 * math.sqrt(2.0), 0.0, 0.0), p_uav, R)
    np.testing.assert_allclose(p_L, [1.0, 12.0, 0.0], atol=1e-12)


def test_hand_example_off_axis_pixel():
    # level camera, target on the right edge of an HFOV-90 image, 45 deg to the right: y < 0.
    p_uav = np.array([0.0, 0.0, 5.0])
    a, e = pixel_to_angles(1.0, 0.0, D(90.0), D(60.0))
    p_L = camera_to_local(bearing_range_to_camera(math.sqrt(2.0), a, e), p_uav, np.eye(3))
    np.testing.assert_allclose(p_L, [1.0, -1.0, 5.0], atol=1e-12)


def test_local_to_camera_hand_value():
    # camera looking straight down (pitch 90): its x axis points down and its z axis east, so a
    # water point 1 m east of the foot, 3 m below the camera, is at x_c = 3, z_c = 1.
    R = R_L_C(D(90.0), 0.0)
    p_C = local_to_camera(np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 3.0]), R)
    np.testing.assert_allclose(p_C, [3.0, 0.0, 1.0], atol=1e-12)


def test_measure_round_trip_random_attitudes():
    rng = np.random.default_rng(20240611)
    for _ in range(300):
        roll, pitch = rng.uniform(-0.3, 0.3, size=2)
        yaw = rng.uniform(-math.pi, math.pi)
        pod_pitch = rng.uniform(D(-20.0), D(90.0))
        pod_yaw = rng.uniform(-math.pi, math.pi)
        hfov = rng.uniform(D(HFOV_MIN_DEG), D(HFOV_MAX_DEG))
        vfov = vfov_from_hfov(hfov, 16.0 / 9.0)
        u, v = rng.uniform(-1.0, 1.0, size=2)
        rho = rng.uniform(1.0, 3000.0)
        p_uav = np.array([rng.uniform(-500, 500), rng.uniform(-500, 500), rng.uniform(2.0, 120.0)])
        R = R_L_C(pod_pitch, pod_yaw, roll, pitch, yaw)

        a, e = pixel_to_angles(u, v, hfov, vfov)
        p_C = bearing_range_to_camera(rho, a, e)
        p_L = camera_to_local(p_C, p_uav, R)

        assert np.linalg.norm(p_L - p_uav) == pytest.approx(rho, rel=1e-12)
        np.testing.assert_allclose(local_to_camera(p_L, p_uav, R), p_C, atol=1e-9)
        z = measure(p_L, p_uav, R)
        assert z.shape == (4,)
        np.testing.assert_allclose(z, [rho, a, e, p_uav[2]], rtol=1e-10, atol=1e-10)
        u2, v2 = angles_to_pixel(z[1], z[2], hfov, vfov)
        assert (u2, v2) == pytest.approx((u, v), abs=1e-8)


@HYP
@given(
    st.tuples(*[st.floats(min_value=-1e3, max_value=1e3)] * 3),
    st.tuples(*[st.floats(min_value=-1e3, max_value=1e3)] * 3),
    st.tuples(
        st.floats(min_value=-0.5, max_value=0.5),
        st.floats(min_value=-0.5, max_value=0.5),
        st.floats(min_value=-math.pi, max_value=math.pi),
        st.floats(min_value=-0.5, max_value=1.6),
        st.floats(min_value=-math.pi, max_value=math.pi),
    ),
)
def test_camera_local_inverse(p_C, p_uav, angles):
    roll, pitch, yaw, pp, py = angles
    R = R_L_C(pp, py, roll, pitch, yaw)
    p_L = camera_to_local(np.array(p_C), np.array(p_uav), R)
    np.testing.assert_allclose(local_to_camera(p_L, np.array(p_uav), R), p_C, atol=1e-9)


# --------------------------------------------------------------------------- zoom model
def test_zoom_defaults_are_paper_limits():
    z = ZoomModel()
    assert z.hfov_min_rad == pytest.approx(D(2.36))
    assert z.hfov_max_rad == pytest.approx(D(63.49))
    assert z.continuous


@pytest.mark.parametrize(
    ("lo", "hi", "steps"),
    [
        (0.0, 1.0, ()),
        (-0.1, 1.0, ()),
        (0.5, 0.4, ()),
        (0.1, math.pi, ()),
        (0.1, 4.0, ()),
        (float("nan"), 1.0, ()),
        (0.1, 1.0, (0.5, 0.2)),
    ],
)
def test_zoom_validation(lo, hi, steps):
    with pytest.raises(ValueError):
        ZoomModel(lo, hi, steps)


def test_zoom_equal_limits_allowed():
    z = ZoomModel(0.3, 0.3)
    assert z.at_most(0.3) == 0.3


def test_zoom_at_most_continuous():
    z = ZoomModel(0.1, 1.0)
    assert z.continuous
    assert z.at_most(0.5) == 0.5
    assert z.at_most(0.1) == 0.1
    assert z.at_most(1.0) == 1.0
    assert z.at_most(2.0) == 1.0
    assert z.at_most(0.05) is None
    assert z.clamp(0.05) == 0.1 and z.clamp(2.0) == 1.0 and z.clamp(0.4) == 0.4


def test_zoom_at_most_stepped():
    z = ZoomModel(0.1, 1.0, (0.1, 0.2, 0.4, 1.0))
    assert not z.continuous
    assert z.at_most(0.3) == 0.2
    assert z.at_most(0.4) == 0.4
    assert z.at_most(0.99) == 0.4
    assert z.at_most(1.0) == 1.0
    assert z.at_most(5.0) == 1.0
    assert z.at_most(0.1) == 0.1
    assert z.at_most(0.15) == 0.1
    assert z.at_most(0.09) is None


def test_zoom_geometric_steps():
    z = ZoomModel.geometric(0.1, 1.6, 5)
    assert len(z.steps_rad) == 5
    assert z.steps_rad[0] == 0.1
    assert z.steps_rad[-1] == 1.6
    np.testing.assert_allclose(z.steps_rad, [0.1, 0.2, 0.4, 0.8, 1.6], rtol=1e-12)
    assert z.hfov_min_rad == 0.1 and z.hfov_max_rad == 1.6
    assert not z.continuous


@pytest.mark.parametrize("count", [2, 3, 7, 30])
def test_zoom_geometric_endpoints_and_ratio(count):
    lo, hi = D(HFOV_MIN_DEG), D(HFOV_MAX_DEG)
    z = ZoomModel.geometric(lo, hi, count)
    s = np.array(z.steps_rad)
    assert len(s) == count
    assert s[0] == lo and s[-1] == hi
    assert np.all(np.diff(s) > 0)
    np.testing.assert_allclose(s[1:] / s[:-1], (hi / lo) ** (1.0 / (count - 1)), rtol=1e-10)


@pytest.mark.parametrize("count", [1, 0, -3])
def test_zoom_geometric_needs_two_steps(count):
    with pytest.raises(ValueError):
        ZoomModel.geometric(0.1, 1.0, count)


# --------------------------------------------------------------------------- footprint
def _aligned_vertex_sets_match(a: np.ndarray, b: np.ndarray, tol: float) -> None:
    assert len(a) == len(b)
    for p in a:
        assert np.min(np.linalg.norm(b - p, axis=1)) < tol
    for p in b:
        assert np.min(np.linalg.norm(a - p, axis=1)) < tol


@pytest.mark.parametrize(
    ("pitch_deg", "yaw_deg", "hfov_deg", "aspect", "h"),
    [
        (40.0, 0.0, 30.0, 16 / 9, 7.5),
        (60.0, 25.0, 50.0, 16 / 9, 20.0),
        (20.0, -70.0, 10.0, 4 / 3, 7.5),
        (89.0, 170.0, 63.49, 1.0, 50.0),
    ],
)
def test_footprint_equals_corner_polygon_below_horizon(pitch_deg, yaw_deg, hfov_deg, aspect, h):
    p, y, H = D(pitch_deg), D(yaw_deg), D(hfov_deg)
    assert p > vfov_from_hfov(H, aspect) / 2  # whole image below the horizon
    hits = image_ray_ground_hits(p, y, H, aspect_ratio=aspect, altitude_m=h)
    assert len(hits) == 4 and all(c is not None for c in hits)
    corners = np.array(hits, dtype=float)
    far = float(np.max(np.linalg.norm(corners, axis=1)))
    xy = footprint_xy(p, y, H, aspect_ratio=aspect, altitude_m=h, max_range_m=3.0 * far)
    corner_poly = Polygon(corners)
    assert corner_poly.is_valid
    assert Polygon(xy).area == pytest.approx(corner_poly.area, rel=1e-9)
    _aligned_vertex_sets_match(xy, corners, 1e-6 * far)

    # the shapely version, shifted to the UAV, is the same polygon
    fp = footprint(p, y, H, aspect_ratio=aspect, uav_xy_m=(30.0, -40.0), altitude_m=h, max_range_m=3.0 * far)
    shifted = affinity.translate(corner_poly, 30.0, -40.0)
    assert fp.area == pytest.approx(corner_poly.area, rel=1e-9)
    assert shapely.symmetric_difference(fp, shifted).area < 1e-9 * corner_poly.area


def test_image_ray_ground_hits_corner_hand_value():
    # yaw 0, pitch p: top-left corner ray in camera (1, +th, +tv)
    # -> L (cos p + tv sin p, th, tv cos p - sin p)
    p, H, a, h = D(40.0), D(30.0), 16 / 9, 7.5
    th = math.tan(H / 2)
    tv = th / a
    t = h / (math.sin(p) - tv * math.cos(p))
    hits = image_ray_ground_hits(p, 0.0, H, aspect_ratio=a, altitude_m=h)
    tl, tr, br, bl = hits
    assert tl == pytest.approx((t * (math.cos(p) + tv * math.sin(p)), t * th), rel=1e-12)
    assert tr == pytest.approx((tl[0], -tl[1]), rel=1e-12)  # right is -y
    assert bl[0] < tl[0] and bl[1] > 0 and br[1] < 0  # bottom is nearer


def test_image_ray_ground_hits_above_horizon_is_none():
    hits = image_ray_ground_hits(
        D(5.0), 0.0, D(60.0), aspect_ratio=16 / 9, altitude_m=10.0, samples_per_edge=2
    )
    assert len(hits) == 8
    tl, tr, br, bl = hits[:4]
    assert tl is None and tr is None
    assert br is not None and bl is not None


@pytest.mark.parametrize(
    ("pitch_deg", "hfov_deg", "aspect", "h"),
    [(40.0, 30.0, 16 / 9, 7.5), (60.0, 63.49, 16 / 9, 20.0), (30.0, 20.0, 1.0, 100.0)],
)
def test_footprint_near_and_far_edges_on_axis(pitch_deg, hfov_deg, aspect, h):
    p, H = D(pitch_deg), D(hfov_deg)
    V = vfov_from_hfov(H, aspect)
    near, far = h / math.tan(p + V / 2), h / math.tan(p - V / 2)
    xy = footprint_xy(p, 0.0, H, aspect_ratio=aspect, altitude_m=h, max_range_m=10.0 * far)
    on_axis = Polygon(xy).intersection(LineString([(-20.0 * far, 0.0), (20.0 * far, 0.0)]))
    x0, _, x1, _ = on_axis.bounds
    assert x0 == pytest.approx(near, rel=1e-9)
    assert x1 == pytest.approx(far, rel=1e-9)
    # symmetric about the axis at yaw 0
    ys = xy[:, 1]
    assert ys.max() == pytest.approx(-ys.min(), rel=1e-9)


def test_footprint_nadir_square():
    xy = footprint_xy(D(90.0), 0.0, D(90.0), aspect_ratio=1.0, altitude_m=10.0, max_range_m=1000.0)
    poly = Polygon(xy)
    assert len(xy) == 4
    assert poly.area == pytest.approx(400.0, rel=1e-9)
    assert poly.bounds == pytest.approx((-10.0, -10.0, 10.0, 10.0), abs=1e-9)
    fp = footprint(D(90.0), 0.0, D(90.0), aspect_ratio=1.0, uav_xy_m=(5.0, 5.0), altitude_m=10.0,
                   max_range_m=1000.0)
    assert fp.area == pytest.approx(400.0, rel=1e-9)
    assert fp.bounds == pytest.approx((-5.0, -5.0, 15.0, 15.0), abs=1e-9)


def test_footprint_clipped_at_max_range_when_top_edge_above_horizon():
    p, H, a, h, R = D(5.0), D(60.0), 16 / 9, 10.0, 500.0
    V = vfov_from_hfov(H, a)
    assert p < V / 2
    cx, cy = 100.0, -50.0

    xy = footprint_xy(p, 0.0, H, aspect_ratio=a, altitude_m=h, max_range_m=R)
    assert len(xy) >= 3
    assert np.max(np.abs(xy)) <= R + 1e-9
    assert np.max(np.abs(xy)) == pytest.approx(R, rel=1e-12)  # cut by the square

    fp = footprint(p, 0.0, H, aspect_ratio=a, uav_xy_m=(cx, cy), altitude_m=h, max_range_m=R)
    assert fp.geom_type == "Polygon" and not fp.is_empty
    pts = np.array(fp.exterior.coords) - [cx, cy]
    dist = np.linalg.norm(pts, axis=1)
    assert dist.max() <= R * (1 + 1e-9)
    assert dist.max() >= R * (1 - 1e-4)
    assert fp.area < Polygon(xy).area  # the disk removes the square's corners
    # along the axis: from the bottom-edge hit out to max range
    seg = fp.intersection(LineString([(cx - 2 * R, cy), (cx + 2 * R, cy)]))
    x0, _, x1, _ = seg.bounds
    assert x0 - cx == pytest.approx(h / math.tan(p + V / 2), rel=1e-9)
    assert x1 - cx == pytest.approx(R, rel=1e-6)


def test_footprint_looking_up_is_empty():
    p = D(-40.0)  # whole image above the horizon
    xy = footprint_xy(p, 0.0, D(30.0), aspect_ratio=16 / 9, altitude_m=10.0, max_range_m=500.0)
    assert xy.shape == (0, 2)
    fp = footprint(
        p, 0.0, D(30.0), aspect_ratio=16 / 9, uav_xy_m=(0.0, 0.0), altitude_m=10.0, max_range_m=500.0
    )
    assert fp.is_empty


@pytest.mark.parametrize(
    ("pitch_deg", "yaw_deg"),
    [(40.0, 0.0), (60.0, 33.0), (5.0, 0.0), (10.0, -120.0)],  # the last two are range-clipped
)
def test_footprint_yaw_rotation(pitch_deg, yaw_deg):
    kw = {"aspect_ratio": 16 / 9, "uav_xy_m": (20.0, 30.0), "altitude_m": 10.0, "max_range_m": 400.0}
    p, y, H = D(pitch_deg), D(yaw_deg), D(50.0)
    a = footprint(p, y, H, **kw)
    b = footprint(p, y + D(90.0), H, **kw)
    assert a.area > 0
    assert b.area == pytest.approx(a.area, rel=1e-9)
    a_rot = affinity.rotate(a, 90.0, origin=(20.0, 30.0))
    assert shapely.symmetric_difference(a_rot, b).area < 1e-7 * a.area
    # a 90 deg yaw really moves it (unless it were symmetric about the UAV, which it is not)
    assert shapely.symmetric_difference(a, b).area > 0.5 * a.area


def test_footprint_xy_with_uav_attitude():
    kw = {"aspect_ratio": 16 / 9, "altitude_m": 10.0, "max_range_m": 400.0}
    H = D(40.0)
    base = footprint_xy(D(50.0), D(90.0), H, **kw)
    # UAV yawed 90 left with pod at yaw 0 == level UAV with pod at yaw 90
    via_uav_yaw = footprint_xy(D(50.0), 0.0, H, R_L_B_=R_L_B(0.0, 0.0, D(90.0)), **kw)
    assert shapely.symmetric_difference(Polygon(base), Polygon(via_uav_yaw)).area < 1e-9 * Polygon(base).area
    # UAV nose 20 down with pod 30 down == pod 50 down
    via_uav_pitch = footprint_xy(D(30.0), 0.0, H, R_L_B_=rot_y(D(20.0)), **kw)
    ref = footprint_xy(D(50.0), 0.0, H, **kw)
    assert shapely.symmetric_difference(Polygon(ref), Polygon(via_uav_pitch)).area < 1e-9 * Polygon(ref).area
    # identity attitude is the default
    np.testing.assert_allclose(footprint_xy(D(50.0), 0.3, H, R_L_B_=np.eye(3), **kw),
                               footprint_xy(D(50.0), 0.3, H, **kw))

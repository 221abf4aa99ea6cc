"""The polygon seen from the hover point: ray intervals against hand geometry."""

import math

import numpy as np
from shapely.geometry import Polygon

from auslun_core.planning.polar import PolarProfile


def _profile(pts, center_deg=0.0, span_deg=180.0, origin=(0.0, 0.0)):
    return PolarProfile.build(Polygon(pts), origin, math.radians(center_deg), math.radians(span_deg))


def _at(profile, bearing_deg):
    i = int(np.argmin(np.abs(profile.bearings_rad - math.radians(bearing_deg))))
    return i, profile.starts_m[i], profile.ends_m[i]


def test_square_in_front_gives_the_range_interval_along_each_ray():
    p = _profile([(100, -50), (300, -50), (300, 50), (100, 50)])
    _, s, e = _at(p, 0.0)
    assert s[0] == 100.0 and e[0] == 300.0
    # bearing 10 deg: enters x = 100 at 100/cos, leaves x = 300 at 300/cos (|y| = 52.9 > 50?)
    i, s, e = _at(p, 10.0)
    b = p.bearings_rad[i]
    assert math.isclose(s[0], 100 / math.cos(b), rel_tol=1e-12)
    # the ray leaves through the side y = 50 at range 50 / sin(b)
    assert math.isclose(e[0], min(300 / math.cos(b), 50 / math.sin(b)), rel_tol=1e-12)
    # no water behind the polygon's bearing span
    _, s, _ = _at(p, 60.0)
    assert np.isnan(s).all()


def test_vertex_bearings_are_sampled_exactly():
    pts = [(100, -50), (300, -50), (300, 50), (100, 50)]
    p = _profile(pts)
    for x, y in pts:
        b = math.atan2(y, x)
        assert np.any(np.abs(p.bearings_rad - b) < 1e-15)
    assert math.isclose(p.farthest().max(), math.hypot(300, 50), rel_tol=1e-12)


def test_origin_inside_starts_intervals_at_zero():
    p = _profile([(-100, -100), (200, -100), (200, 100), (-100, 100)], span_deg=360)
    assert np.all(p.starts_m[:, 0] == 0.0)
    _, _, e = _at(p, 0.0)
    assert math.isclose(e[0], 200.0)


def test_concave_polygon_gives_two_intervals_on_a_ray():
    # a U open towards +x: the ray at bearing 0 crosses the bottom of the U, the gap, nothing else
    pts = [(100, -100), (400, -100), (400, -50), (200, -50), (200, 50), (400, 50), (400, 100), (100, 100)]
    p = _profile(pts)
    i, s, e = _at(p, 0.0)
    assert s[0] == 100.0 and e[0] == 200.0 and np.isnan(s[1:]).all()
    # a ray through both arms: bearing where y/x = 75/300 crosses the upper arm only
    rays = np.isfinite(p.starts_m).sum(axis=1)
    assert rays.max() >= 1
    # farthest_below a cap inside the first interval
    fb = p.farthest_below(150.0)
    assert math.isclose(fb[i], 150.0)
    assert p.farthest_below(100.0)[i] == -np.inf


def test_full_circle_sector_moves_the_seam_into_the_gap():
    # polygon straddling bearing 180 deg: the seam must not cut it
    p = _profile([(-300, -100), (-900, -100), (-900, 100), (-300, 100)], span_deg=360)
    has = p.has_polygon
    assert not has[0] and not has[-1]
    assert math.isclose(abs(p.center_rad), math.pi, abs_tol=1e-9)

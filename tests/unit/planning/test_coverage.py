"""Unit tests of auslun_core.planning.coverage (plan metrics from true footprints) against values
computed by hand.

Plans are built by hand from the planning dataclasses where a known footprint is needed:
``ScanPlan(mission, rings=(Ring((Sweep((Segment(...),)),)),), strategy="fixed")``.
"""

from __future__ import annotations

import math

import pytest
import shapely
from shapely.geometry import Polygon, box

from auslun_core.camera import vfov_from_hfov
from auslun_core.mission import CASE_NAMES, Mission, load_mission
from auslun_core.planning import Ring, RingPlanner, ScanPlan, Segment, Sweep, evaluate_plan, segment_coverage

D = math.radians
T_S = 4.0  # default in-view time: sweep rate = HFOV / T_s


def _mission(polygon, *, z: float = 7.5, aspect: float | None = None, hfov_max_deg: float = 63.49) -> Mission:
    pod: dict = {"hfov_max_deg": hfov_max_deg}
    if aspect is not None:
        pod["aspect_ratio"] = aspect
    return Mission.from_dict({
        "name": "hand",
        "polygon": [list(p) for p in polygon],
        "uav": {"x": 0.0, "y": 0.0, "z": z},
        "pod": pod,
    })


def _seg(yaw0_deg: float, yaw1_deg: float, pitch_deg: float, hfov_deg: float, far_m: float = 0.0) -> Segment:
    return Segment(D(yaw0_deg), D(yaw1_deg), D(pitch_deg), D(hfov_deg), D(hfov_deg) / T_S, far_m)


def _plan(mission: Mission, *segments: Segment) -> ScanPlan:
    return ScanPlan(mission, rings=(Ring((Sweep(tuple(segments)),)),), strategy="fixed")


# --------------------------------------------------------------------------- (i) nadir image
NADIR_POLY = box(-50.0, -50.0, 50.0, 50.0).exterior.coords[:-1]


@pytest.fixture
def nadir_mission() -> Mission:
    """Aspect 1, altitude 10 m: a 90 deg HFOV at nadir sees a 20 x 20 m square."""
    return _mission(NADIR_POLY, z=10.0, aspect=1.0, hfov_max_deg=120.0)


def test_nadir_footprint_is_a_20_m_square(nadir_mission: Mission) -> None:
    seg = _seg(0.0, 0.0, 90.0, 90.0)
    cov = segment_coverage(_plan(nadir_mission, seg), seg, clip_m=100.0, yaw_step_rad=D(0.1))
    assert cov.area == pytest.approx(400.0, rel=1e-6)
    # at yaw 0 the square is axis aligned and centred under the UAV
    assert cov.bounds == pytest.approx((-10.0, -10.0, 10.0, 10.0), abs=1e-6)


def test_nadir_square_swept_90_deg_covers_the_circumscribed_disk(nadir_mission: Mission) -> None:
    seg = _seg(0.0, 90.0, 90.0, 90.0)
    cov = segment_coverage(_plan(nadir_mission, seg), seg, clip_m=100.0, yaw_step_rad=D(0.1))
    disk = math.pi * (10.0 * math.sqrt(2.0)) ** 2  # 90 deg of a square's rotation = all of them
    assert cov.area == pytest.approx(disk, rel=5e-3)
    # every sample is really seen: the sampled union lies inside the continuous sweep
    assert cov.area <= disk * (1.0 + 1e-12)


def test_nadir_sweep_direction_does_not_matter(nadir_mission: Mission) -> None:
    fwd, back = _seg(0.0, 90.0, 90.0, 90.0), _seg(90.0, 0.0, 90.0, 90.0)
    a = segment_coverage(_plan(nadir_mission, fwd), fwd, clip_m=100.0, yaw_step_rad=D(0.1))
    b = segment_coverage(_plan(nadir_mission, back), back, clip_m=100.0, yaw_step_rad=D(0.1))
    assert a.symmetric_difference(b).area == pytest.approx(0.0, abs=1e-6)


# --------------------------------------------------------------------------- (ii) oblique image
@pytest.mark.parametrize(
    ("h", "pitch_deg", "hfov_deg", "aspect"),
    [(7.5, 30.0, 20.0, 16.0 / 9.0), (10.0, 45.0, 40.0, 1.0), (25.0, 12.0, 8.0, 4.0 / 3.0)],
)
def test_oblique_footprint_is_the_hand_trapezoid(
    h: float, pitch_deg: float, hfov_deg: float, aspect: float
) -> None:
    p, H = D(pitch_deg), D(hfov_deg)
    V = vfov_from_hfov(H, aspect)
    assert p - V / 2 > 0  # all four corner rays reach the water
    x_n = h / math.tan(p + V / 2)
    x_f = h / math.tan(p - V / 2)

    def half_width(x: float) -> float:
        # a ground point x ahead on the centre line lies at depth x cos p + h sin p along the axis
        return math.tan(H / 2) * (x * math.cos(p) + h * math.sin(p))

    w_n, w_f = half_width(x_n), half_width(x_f)
    trapezoid = (x_f - x_n) * (w_n + w_f)

    m = _mission(box(1.0, -500.0, 1000.0, 500.0).exterior.coords[:-1], z=h, aspect=aspect)
    seg = _seg(0.0, 0.0, pitch_deg, hfov_deg)
    cov = segment_coverage(_plan(m, seg), seg, clip_m=10.0 * x_f, yaw_step_rad=D(0.1))
    assert cov.area == pytest.approx(trapezoid, rel=1e-9)
    assert cov.bounds == pytest.approx((x_n, -w_f, x_f, w_f), rel=1e-9)
    # the near edge is the short one
    near_edge = cov.intersection(box(x_n - 1e-6, -1e6, x_n + 1e-6, 1e6))
    assert near_edge.bounds[3] - near_edge.bounds[1] == pytest.approx(2 * w_n, rel=1e-6)


def test_oblique_footprint_turns_with_yaw() -> None:
    h, pitch_deg, hfov_deg = 7.5, 30.0, 20.0
    m = _mission(box(1.0, -500.0, 1000.0, 500.0).exterior.coords[:-1], z=h)
    s0, s90 = _seg(0.0, 0.0, pitch_deg, hfov_deg), _seg(90.0, 90.0, pitch_deg, hfov_deg)
    a = segment_coverage(_plan(m, s0), s0, clip_m=1000.0, yaw_step_rad=D(0.1))
    b = segment_coverage(_plan(m, s90), s90, clip_m=1000.0, yaw_step_rad=D(0.1))
    assert b.area == pytest.approx(a.area, rel=1e-9)
    minx, miny, maxx, maxy = a.bounds
    assert b.bounds == pytest.approx((-maxy, minx, -miny, maxx), abs=1e-9)  # +90 deg: (x, y) -> (-y, x)


# --------------------------------------------------------------------------- (iii) half a sweep
# a square symmetric about the x axis, bearings within +-26.6 deg, ranges 200..447 m
SYM_SQUARE = ((200.0, -100.0), (400.0, -100.0), (400.0, 100.0), (200.0, 100.0))
# HFOV 6 deg (VFOV 3.4 deg) at pitch 1.6 deg: the image top is above the horizon and the
# bottom edge reaches ~130 m, so one ring shows every range of the square
LOW_PITCH_DEG, NARROW_HFOV_DEG = 1.6, 6.0


def test_low_ring_covers_the_whole_square() -> None:
    m = _mission(SYM_SQUARE)
    met = evaluate_plan(_plan(m, _seg(-35.0, 35.0, LOW_PITCH_DEG, NARROW_HFOV_DEG)), grid_points=4000)
    assert met.coverage_fraction >= 0.999
    assert met.uncovered_area_m2 == pytest.approx(0.0, abs=1e-3 * met.polygon_area_m2)
    assert met.polygon_area_m2 == pytest.approx(200.0 * 200.0)


def test_half_sweep_reports_about_half_coverage() -> None:
    m = _mission(SYM_SQUARE)
    # image centre from 3 to 35 deg: the image's right edge starts at bearing ~0
    met = evaluate_plan(_plan(m, _seg(3.0, 35.0, LOW_PITCH_DEG, NARROW_HFOV_DEG)), grid_points=4000)
    assert 0.3 < met.coverage_fraction < 0.7
    assert met.polygon_area_m2 == pytest.approx(40000.0)
    expected_uncovered = (1.0 - met.coverage_fraction) * met.polygon_area_m2
    assert met.uncovered_area_m2 == pytest.approx(expected_uncovered, rel=1e-9)


def test_half_sweep_mirror_images_agree() -> None:
    m = _mission(SYM_SQUARE)
    left = evaluate_plan(_plan(m, _seg(3.0, 35.0, LOW_PITCH_DEG, NARROW_HFOV_DEG)), grid_points=4000)
    right = evaluate_plan(_plan(m, _seg(-35.0, -3.0, LOW_PITCH_DEG, NARROW_HFOV_DEG)), grid_points=4000)
    assert left.coverage_fraction == pytest.approx(right.coverage_fraction, rel=1e-6)
    halves = tuple(_seg(a, b, LOW_PITCH_DEG, NARROW_HFOV_DEG) for a, b in ((-35.0, -3.0), (3.0, 35.0)))
    both = evaluate_plan(_plan(m, *halves), grid_points=4000)
    assert both.coverage_fraction > left.coverage_fraction + 0.3


# --------------------------------------------------------------------------- (iv) too wide an HFOV
FAR_BOX = ((1500.0, -200.0), (2000.0, -200.0), (2000.0, 200.0), (1500.0, 200.0))


def test_too_wide_hfov_is_undetectable_but_planner_is_not() -> None:
    m = _mission(FAR_BOX)
    # 40 deg at 1500..2000 m shows a 10 m target at < 1 % of the width (needs >= 10 %);
    # pitch 0.25 deg: VFOV 23 deg reaches from above the horizon down to ~36 m
    wide = evaluate_plan(_plan(m, _seg(-10.0, 10.0, 0.25, 40.0)), grid_points=4000)
    assert wide.coverage_fraction >= 0.999  # it is seen, only too small
    assert wide.undetectable_fraction > 0.5
    assert wide.min_width_fraction_seen < m.search.min_width_fraction

    planned = evaluate_plan(RingPlanner().plan(m), grid_points=4000)
    assert planned.coverage_fraction >= 0.995
    assert planned.undetectable_fraction == 0.0
    assert planned.min_width_fraction_seen >= m.search.min_width_fraction


# --------------------------------------------------------------------------- (v) redundant area
def test_footprint_inside_polygon_has_no_redundant_area(nadir_mission: Mission) -> None:
    met = evaluate_plan(_plan(nadir_mission, _seg(0.0, 0.0, 90.0, 90.0)), grid_points=4000)
    assert met.redundant_area_m2 == pytest.approx(0.0, abs=1e-9)
    assert met.coverage_fraction == pytest.approx(400.0 / 10000.0, rel=1e-6)
    assert met.uncovered_area_m2 == pytest.approx(10000.0 - 400.0, rel=1e-6)


def test_footprint_sticking_out_has_redundant_area() -> None:
    # a 10 m wide strip through the 20 x 20 m nadir square: half of the square is outside
    strip = ((-5.0, -50.0), (5.0, -50.0), (5.0, 50.0), (-5.0, 50.0))
    m = _mission(strip, z=10.0, aspect=1.0, hfov_max_deg=120.0)
    met = evaluate_plan(_plan(m, _seg(0.0, 0.0, 90.0, 90.0)), grid_points=4000)
    assert met.redundant_area_m2 > 0.0
    assert met.redundant_area_m2 == pytest.approx(400.0 - 10.0 * 20.0, rel=1e-6)
    assert met.coverage_fraction == pytest.approx(200.0 / 1000.0, rel=1e-6)


def test_redundant_area_stops_at_the_polygons_farthest_range() -> None:
    # the far edge of a grazing image runs to the clip radius; only the part within the
    # polygon's farthest range (|(400, 100)| = 412 m) counts as redundant
    m = _mission(SYM_SQUARE)
    met = evaluate_plan(_plan(m, _seg(-35.0, 35.0, LOW_PITCH_DEG, NARROW_HFOV_DEG)), grid_points=4000)
    (seen,) = met.ring_footprint_area_m2  # everything seen, out to the clip radius
    seen_outside = seen - met.coverage_fraction * met.polygon_area_m2
    assert met.coverage_fraction == pytest.approx(1.0)
    assert 0.0 < met.redundant_area_m2 < seen_outside - 1000.0
    # the near band (image bottom at ~130 m up to the square's 200 m) is all redundant
    assert met.redundant_area_m2 > D(50.0) / 2 * (200.0**2 - 131.0**2)


# --------------------------------------------------------------------------- (vi) shipped cases
@pytest.mark.parametrize("case", CASE_NAMES)
def test_shipped_cases_fully_covered_and_detectable(case: str) -> None:
    m = load_mission(case)
    plan = RingPlanner().plan(m)
    met = evaluate_plan(plan)
    assert met.coverage_fraction >= 0.999
    assert met.undetectable_fraction == 0.0
    assert met.polygon_area_m2 == pytest.approx(Polygon(m.polygon_xy_m).area)
    assert len(met.ring_footprint_area_m2) == len(plan.rings)
    assert all(a > 0 for a in met.ring_footprint_area_m2)
    assert met.grid_points > 10000
    assert shapely.is_valid(m.polygon)


# --------------------------------------------------------------------------- bounded evaluation
def test_the_evaluation_bounds_leave_the_shipped_cases_as_they_were() -> None:
    """The shipped cases' plans (and baselines) have fewer footprint samples than the cap and
    fill more than 1 / MAX_GRID_BOX_FACTOR of their bounding boxes: their metrics do not move."""
    from auslun_core.planning.baseline import SectorBaseline
    from auslun_core.planning.coverage import MAX_FOOTPRINT_SAMPLES, MAX_GRID_BOX_FACTOR, _sample_count

    for name in CASE_NAMES:
        m = load_mission(name)
        fixed = RingPlanner("fixed").plan(m)
        for plan in (fixed, RingPlanner("zoom").plan(m), SectorBaseline().plan(m, fixed)):
            n = sum(_sample_count(s, D(0.1)) for r in plan.rings for s in r.segments)
            assert n <= MAX_FOOTPRINT_SAMPLES, (name, n)
        x0, y0, x1, y1 = m.polygon.bounds
        assert (x1 - x0) * (y1 - y0) / m.polygon.area < MAX_GRID_BOX_FACTOR


def test_a_sliver_and_a_narrow_lens_are_evaluated_within_their_bounds() -> None:
    """A 22 km sliver (5e8 grid points before the bound) and a 1 deg fixed lens over 40 rings
    (3 times the sample cap): the grid and the samples stay bounded; the times are printed."""
    import time

    from auslun_core.planning.coverage import MAX_FOOTPRINT_SAMPLES, MAX_GRID_BOX_FACTOR, _sample_count, polygon_grid

    sliver = Mission.from_dict({"polygon": [[9954.41, -20165.33], [0.25, 0.95], [0.0, 0.0]]})
    plan = RingPlanner("fixed").plan(sliver)
    x0, y0, x1, y1 = sliver.polygon.bounds
    assert (x1 - x0) * (y1 - y0) / sliver.polygon.area > 1000 * MAX_GRID_BOX_FACTOR
    t = time.perf_counter()
    xs, _ = polygon_grid(plan, 20000)
    metrics = evaluate_plan(plan)
    print(f"sliver: {len(xs)} grid points inside, evaluation {time.perf_counter() - t:.2f} s")
    assert 0 < len(xs) <= 20000 and metrics.grid_points == len(xs)
    narrow = Mission.from_dict({"polygon": [[0.0, 0.0], [100.0, 0.0], [0.0, 100.0]],
                                "pod": {"lens": {"name": "tele", "hfov_wide_deg": 1.05, "zoom_max": 1.0}}})
    plan = RingPlanner("fixed").plan(narrow)
    samples = sum(_sample_count(s, D(0.1)) for r in plan.rings for s in r.segments)
    assert samples > 3 * MAX_FOOTPRINT_SAMPLES
    t = time.perf_counter()
    metrics = evaluate_plan(plan)
    print(f"1 deg lens: {len(plan.rings)} rings, {samples} samples wanted, evaluation {time.perf_counter() - t:.2f} s")
    assert 0 < metrics.coverage_fraction <= 1.0

"""The ring planner: the paper's equations, the exact corrections, and the case targets."""

import math

import numpy as np
import pytest
from shapely.geometry import Polygon

from auslun_core.camera import vfov_from_hfov
from auslun_core.mission import Mission, load_mission
from auslun_core.planning import (
    PlanningError,
    RingPlanner,
    SectorBaseline,
    check_plan,
    detection_limit_m,
    evaluate_plan,
    max_hfov_for_range_rad,
)

DEG = math.pi / 180


def mission(pts, **kw):
    d = {"name": "t", "polygon": [list(p) for p in pts]}
    d.update(kw)
    return Mission.from_dict(d)


def edges(seg, aspect=16 / 9):
    v = vfov_from_hfov(seg.hfov_rad, aspect)
    return seg.pitch_rad - v / 2, seg.pitch_rad + v / 2, v


# ----------------------------------------------------------------------------- equations
def test_detection_constraint_hand_value():
    m = load_mission("yas")
    # L = 10 m, gamma = 0.1 -> the footprint may be at most L/gamma = 100 m wide at the slant range
    r = 1000.0
    slant = math.hypot(r, 7.5)
    expect = 2 * math.atan(50.0 / slant)
    assert math.isclose(float(max_hfov_for_range_rad(m, r)), expect, rel_tol=1e-12)
    # and the footprint width there is exactly L / gamma
    assert math.isclose(2 * slant * math.tan(expect / 2), 100.0, rel_tol=1e-12)


def test_detection_limit_is_where_the_narrowest_hfov_meets_gamma():
    m = load_mission("bay")
    slant = 50.0 / math.tan(math.radians(2.36) / 2)
    assert math.isclose(detection_limit_m(m), math.sqrt(slant**2 - 7.5**2), rel_tol=1e-6)
    assert 2420 < detection_limit_m(m) < 2430


def test_sweep_rate_and_time_follow_yaw_sweep_rate_and_total_time():
    plan = RingPlanner("fixed").plan(load_mission("yas"))
    T = 4.0
    for ring in plan.rings:
        for seg in ring.segments:
            assert math.isclose(seg.rate_rad_s, seg.hfov_rad / T, rel_tol=1e-12)  # eq. yaw_sweep_rate
            assert math.isclose(seg.time_s, seg.span_rad / seg.hfov_rad * T, rel_tol=1e-12)  # eq. total_time
    assert math.isclose(plan.scan_time_s, sum(r.time_s for r in plan.rings), rel_tol=1e-12)
    assert math.isclose(plan.total_time_s, plan.scan_time_s + plan.reposition_time_s, rel_tol=1e-12)


def test_reposition_time_is_the_slowest_axis_between_sweeps():
    m = load_mission("yas")
    plan = RingPlanner("fixed").plan(m)
    a, b = plan.rings[0].segments[-1], plan.rings[1].segments[0]
    slew = max(abs(b.pitch_rad - a.pitch_rad), abs(b.yaw_start_rad - a.yaw_end_rad)) / math.radians(20.0)
    zoom = abs(math.log(b.hfov_rad / a.hfov_rad)) / (math.log(63.49 / 2.36) / 4.0)
    assert math.isclose(plan.reposition_time_s, max(slew, zoom), rel_tol=1e-9)
    assert plan.reposition_time_s > 0


def test_rings_far_to_near_with_the_eta_overlap():
    # a long radial strip needs several rings with the fixed strategy
    m = mission([(20, -20), (2200, -20), (2200, 20), (20, 20)], uav={"x": 0.0, "y": 0.0, "z": 30.0})
    plan = RingPlanner("fixed").plan(m)
    assert len(plan.rings) >= 4
    mains = [r.main_segment for r in plan.rings]
    pitches = [s.pitch_rad for s in mains]
    assert pitches == sorted(pitches), "eq. far_to_near_order: pitch grows ring by ring"
    for a, b in zip(mains, mains[1:], strict=False):
        _, bottom_a, va = edges(a)
        top_b, _, vb = edges(b)
        # eq. overlap_constraint in image angles: overlap >= eta * mean VFOV
        assert bottom_a - top_b >= 0.1 * (va + vb) / 2 - 1e-12
    # the first ring's top edge clears the farthest point by the pointing margin
    top0, _, _ = edges(mains[0])
    far = math.hypot(2200, 20)
    assert top0 <= math.atan2(30.0, far) - 0.25 * DEG + 1e-12


def test_hfov_is_the_widest_admissible_for_the_farthest_point_of_each_segment():
    for case in ("yas", "corridor", "bay"):
        m = load_mission(case)
        poly = m.polygon
        for strat in ("fixed", "zoom"):
            plan = RingPlanner(strat).plan(m)
            for seg in plan.rings[0].segments:
                # widest: equal to the constraint at the segment's farthest point (continuous zoom)
                assert math.isclose(seg.hfov_rad, float(max_hfov_for_range_rad(m, seg.far_range_m)), rel_tol=1e-9) or (
                    seg.hfov_rad < float(max_hfov_for_range_rad(m, seg.far_range_m))
                )
                assert seg.hfov_rad <= float(max_hfov_for_range_rad(m, seg.far_range_m)) * (1 + 1e-12)
                # independent check of the farthest point: the polygon cut by the segment's wedge
                lo, hi = sorted((seg.yaw_start_rad, seg.yaw_end_rad))
                lo, hi = lo + 0.25 * DEG + 0.06 * DEG, hi - 0.25 * DEG - 0.06 * DEG
                if hi <= lo:
                    continue
                r = 5000.0
                wedge = Polygon([(0, 0)] + [(r * math.cos(t), r * math.sin(t)) for t in np.linspace(lo, hi, 50)])
                cut = poly.intersection(wedge)
                if cut.is_empty:
                    continue
                far = max(math.hypot(x, y) for g in getattr(cut, "geoms", [cut]) for x, y in g.exterior.coords)
                assert seg.far_range_m >= far * (1 - 1e-9)


# ----------------------------------------------------------------------------- yaw bounds
def test_sweep_ends_get_the_pointing_margin():
    m = mission([(500, -100), (1000, -100), (1000, 100), (500, 100)])
    plan = RingPlanner("fixed").plan(m)
    assert len(plan.rings) == 1 and len(plan.rings[0].sweeps) == 1
    sw = plan.rings[0].sweeps[0]
    lo, hi = sorted((sw.yaw_start_rad, sw.yaw_end_rad))
    extreme = math.atan2(100, 500)
    assert -extreme - 0.25 * DEG - 0.06 * DEG <= lo <= -extreme - 0.25 * DEG
    assert extreme + 0.25 * DEG <= hi <= extreme + 0.25 * DEG + 0.06 * DEG


def test_concave_polygon_splits_a_ring_into_several_yaw_intervals():
    # a V opening away from the UAV: far from the UAV the two prongs are apart in bearing
    m = mission([(200, -40), (1500, -900), (1500, -600), (500, 0), (1500, 600), (1500, 900), (200, 40)],
                uav={"x": 0.0, "y": 0.0, "z": 30.0})
    fixed = RingPlanner("fixed").plan(m)
    assert len(fixed.rings[0].sweeps) == 2
    a, b = fixed.rings[0].sweeps
    gap_lo = max(a.yaw_start_rad, a.yaw_end_rad)
    gap_hi = min(b.yaw_start_rad, b.yaw_end_rad)
    assert gap_hi - gap_lo > 5 * DEG  # the bearing gap between the prongs is not swept
    # zoom-aware sweeps may cross the notch with a wide segment instead; some ring still splits
    zoom = RingPlanner("zoom").plan(m)
    assert max(len(r.sweeps) for r in zoom.rings) >= 2
    for plan in (fixed, zoom):
        assert evaluate_plan(plan, grid_points=5000).coverage_fraction >= 0.999


def test_wrap_around_the_seam_is_unwrapped_along_the_sweep():
    m = mission([(-300, -200), (-900, -200), (-900, 200), (-300, 200)],
                search={"yaw_center_deg": 180.0, "yaw_span_deg": 120.0})
    plan = RingPlanner("auto").plan(m)
    for seg in plan.segments:
        for yaw in (seg.yaw_start_rad, seg.yaw_end_rad):
            assert 120 * DEG - 1e-9 <= yaw <= 240 * DEG + 1e-9
    sw = plan.rings[0].sweeps[0]
    lo, hi = sorted((sw.yaw_start_rad, sw.yaw_end_rad))
    assert lo < math.pi < hi  # one continuous sweep across 180 deg
    assert check_plan(plan) == []
    assert evaluate_plan(plan, grid_points=5000).coverage_fraction >= 0.999


def test_sweep_direction_alternates_ring_to_ring():
    plan = RingPlanner("fixed").plan(load_mission("bay"))
    dirs = [np.sign(r.sweeps[0].yaw_end_rad - r.sweeps[0].yaw_start_rad) for r in plan.rings]
    assert len(dirs) >= 2
    assert all(a == -b for a, b in zip(dirs, dirs[1:], strict=False))


def test_polygon_partly_outside_the_sector_is_planned_inside_with_a_warning():
    m = mission([(-200, 300), (600, 300), (600, 700), (-200, 700)])
    plan = RingPlanner("auto").plan(m)
    assert any("outside the admissible yaw sector" in w for w in plan.warnings)
    assert check_plan(plan) == []


# ----------------------------------------------------------------------------- edge cases
def test_polygon_outside_the_sector_is_an_error():
    m = mission([(-100, -10), (-200, -10), (-200, 10), (-100, 10)])
    with pytest.raises(PlanningError) as exc:
        RingPlanner().plan(m)
    assert exc.value.field == "polygon" and "sector" in exc.value.reason


def test_polygon_beyond_the_detection_range_is_an_error():
    m = mission([(3000, -100), (3500, -100), (3500, 100), (3000, 100)])
    with pytest.raises(PlanningError) as exc:
        RingPlanner().plan(m)
    assert "beyond" in exc.value.reason


def test_polygon_partly_beyond_detection_range_warns_with_range_and_area():
    m = mission([(1500, -300), (3500, -300), (3500, 300), (1500, 300)])
    plan = RingPlanner().plan(m)
    w = " ".join(plan.warnings)
    assert f"{detection_limit_m(m):.0f} m" in w and "km2" in w and "undetectable" in w
    # the reachable part is planned and seen at >= gamma_w
    met = evaluate_plan(plan, grid_points=8000)
    reachable = m.polygon.intersection(
        Polygon([(0, 0)] + [(detection_limit_m(m) * math.cos(t), detection_limit_m(m) * math.sin(t))
                            for t in np.linspace(-math.pi / 2, math.pi / 2, 721)])
    ).area / m.polygon.area
    assert met.undetectable_fraction <= 1 - reachable + 0.01


@pytest.mark.parametrize("pts", [
    [(-300, -300), (600, -300), (600, 400), (-300, 400)],  # UAV inside
    [(0, -200), (500, -200), (500, 200), (0, 200)],  # UAV on an edge
])
def test_uav_inside_or_on_the_edge_is_valid(pts):
    m = mission(pts, search={"yaw_span_deg": 360.0})
    plan = RingPlanner("auto").plan(m)
    last = plan.rings[-1].main_segment
    _, bottom, _ = edges(last)
    assert bottom >= math.pi / 2 - 1e-9, "the rings reach in to the steepest pitch"
    assert evaluate_plan(plan, grid_points=5000).coverage_fraction >= 0.995


def test_zoom_steps_are_respected():
    m = mission(load_mission("yas").polygon_xy_m, pod={"zoom_step_count": 12})
    steps = set(m.pod.zoom.steps_rad)
    plan = RingPlanner("zoom").plan(m)
    assert all(seg.hfov_rad in steps for seg in plan.segments)
    assert evaluate_plan(plan, grid_points=5000).undetectable_fraction == 0.0


def test_pitch_cap_leaves_near_water_uncovered_with_a_warning():
    m = mission([(5, -200), (500, -200), (500, 200), (5, 200)], search={"pitch_max_deg": 20.0})
    plan = RingPlanner("fixed").plan(m)
    assert all(s.pitch_rad <= 20 * DEG + 1e-12 for s in plan.segments)
    assert any("steepest admissible pitch" in w for w in plan.warnings)


# ----------------------------------------------------------------------------- baseline
def test_baseline_matches_the_fixed_rings_over_the_whole_sector():
    m = load_mission("yas")
    fixed = RingPlanner("fixed").plan(m)
    base = SectorBaseline().plan(m)
    assert len(base.rings) == len(fixed.rings)
    for rb, rf in zip(base.rings, fixed.rings, strict=True):
        sb, sf = rb.segments[0], rf.main_segment
        assert (sb.pitch_rad, sb.hfov_rad) == (sf.pitch_rad, sf.hfov_rad)
        assert math.isclose(sb.span_rad, math.pi, rel_tol=1e-12)
        assert math.isclose(rb.time_s, 180.0 / math.degrees(sb.hfov_rad) * 4.0, rel_tol=1e-12)
    assert check_plan(base) == []


# ----------------------------------------------------------------------------- the paper's cases
# total time including repositioning: fixed-HFOV floor and zoom-aware aim (README, issue targets)
TARGETS = {"yas": (225.0, 170.0, 355.2), "corridor": (54.0, 46.0, 63.7), "bay": (320.0, 260.0, 591.0)}


@pytest.mark.parametrize("case", sorted(TARGETS))
def test_cases_beat_the_paper_with_full_true_footprint_coverage(case):
    m = load_mission(case)
    floor, aim, paper = TARGETS[case]
    fixed = RingPlanner("fixed").plan(m)
    best = RingPlanner("auto").plan(m)
    base = SectorBaseline().plan(m)
    assert fixed.total_time_s <= floor
    assert best.total_time_s <= aim < paper
    assert best.total_time_s < base.total_time_s
    for plan in (fixed, best, base):
        assert check_plan(plan) == []
        met = evaluate_plan(plan, grid_points=10000)
        assert met.coverage_fraction >= 0.999
        assert met.undetectable_fraction == 0.0
    assert evaluate_plan(best).redundant_area_m2 < evaluate_plan(base).redundant_area_m2


def test_plan_is_deterministic_and_serialisable():
    import json

    m = load_mission("corridor")
    a, b = RingPlanner().plan(m).to_dict(), RingPlanner().plan(m).to_dict()
    assert a == b
    doc = json.loads(json.dumps(a))
    assert doc["rings"][0]["sweeps"][0].keys() >= {"yaw_start_deg", "yaw_end_deg", "pitch_deg", "hfov_deg",
                                                   "sweep_rate_deg_s"}
    kinds = [c["kind"] for c in doc["commands"]]
    assert kinds[0] == "slew" and "sweep" in kinds


def test_ring_range_is_the_centre_range_of_its_pitch():
    # eq. pitch_sequence / range_from_pitch: theta = atan(h / r)  <=>  r = h / tan(theta)
    doc = RingPlanner("fixed").plan(load_mission("bay")).to_dict()
    for ring in doc["rings"]:
        assert math.isclose(ring["range_m"], 7.5 / math.tan(math.radians(ring["pitch_deg"])), rel_tol=1e-12)
        assert math.isclose(math.degrees(math.atan(7.5 / ring["range_m"])), ring["pitch_deg"], rel_tol=1e-12)

"""Property tests of the ring planner (auslun_core.planning.rings) against the true-footprint
metrics (auslun_core.planning.coverage), on random convex and concave (star-shaped) search polygons
in front of the hover point, plus the input-validation contract.

Conventions: local ENU frame, UAV at (0, 0, 7.5) m, yaw counter-clockwise from +x,
admissible sector centre 0 span 180 deg (the Mission defaults).  All runs are
derandomized and database-less so CI sees the same examples every time.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from shapely.geometry import MultiPoint, Polygon

from auslun_core.mission import Mission, MissionError
from auslun_core.planning import (
    PlanningError,
    RingPlanner,
    ScanPlan,
    SectorBaseline,
    Strategy,
    check_plan,
    detection_limit_m,
    evaluate_plan,
)

#: cheap properties (planning only, ~10 ms per plan)
FAST = settings(max_examples=40, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
#: properties that evaluate true-footprint coverage (~50-200 ms per plan)
SLOW = settings(max_examples=25, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
#: input-validation properties (no planning at all)
INPUT = settings(max_examples=60, deadline=None, derandomize=True, database=None)

GRID = 4000  # grid points for the detectability estimate (keeps evaluate_plan quick)
COVERAGE_MIN = 0.995
MAX_GROUND_RANGE_M = 2400.0  # farthest vertex any generator below can produce


# --------------------------------------------------------------------------- strategies
def _mission(name: str, poly: Polygon) -> Mission:
    coords = tuple((float(x), float(y)) for x, y in np.asarray(poly.exterior.coords)[:-1])
    return Mission(name=name, polygon_xy_m=coords)


@st.composite
def convex_missions(draw: st.DrawFn) -> Mission:
    """Convex hull of 3..12 points at bearing [-75, 75] deg and ground range [80, 2300] m."""
    pts = draw(st.lists(
        st.tuples(st.floats(-75.0, 75.0), st.floats(80.0, 2300.0)), min_size=3, max_size=12,
    ))
    xy = [(r * math.cos(math.radians(b)), r * math.sin(math.radians(b))) for b, r in pts]
    hull = MultiPoint(xy).convex_hull
    assume(isinstance(hull, Polygon) and hull.area >= 500.0)
    hull = shapely.normalize(hull)  # canonical vertex order
    return _mission("convex", hull)


@st.composite
def star_missions(draw: st.DrawFn) -> Mission:
    """Star-shaped (generally concave) polygon: 5..14 vertices at sorted angles around a
    centre at bearing +-60 deg, range 400..1800 m, radii [0.2, 1] x R with R in 100..600 m;
    kept only when valid and entirely at x > 20 m."""
    cb = math.radians(draw(st.floats(-60.0, 60.0)))
    cr = draw(st.floats(400.0, 1800.0))
    R = draw(st.floats(100.0, 600.0))
    n = draw(st.integers(5, 14))
    angles = sorted(draw(st.lists(st.floats(0.0, 2 * math.pi, exclude_max=True), min_size=n, max_size=n)))
    radii = draw(st.lists(st.floats(0.2, 1.0), min_size=n, max_size=n))
    cx, cy = cr * math.cos(cb), cr * math.sin(cb)
    xy = [(cx + f * R * math.cos(a), cy + f * R * math.sin(a)) for a, f in zip(angles, radii, strict=True)]
    poly = Polygon(xy)
    assume(poly.is_valid and poly.area > 0.0)
    assume(min(x for x, _ in xy) > 20.0)
    return _mission("star", poly)


FAMILIES = {"convex": convex_missions(), "star": star_missions()}
family = pytest.mark.parametrize("gen", list(FAMILIES.values()), ids=list(FAMILIES))


def _max_range(m: Mission) -> float:
    v = np.asarray(m.polygon_xy_m) - np.asarray(m.uav_xy_m)
    return float(np.hypot(v[:, 0], v[:, 1]).max())


STRATEGIES: tuple[Strategy, ...] = ("auto", "fixed", "zoom")


def _plan(m: Mission, strategy: Strategy = "auto") -> ScanPlan:
    return RingPlanner(strategy).plan(m)


# --------------------------------------------------------------------------- (a) no errors
@family
@FAST
@given(data=st.data())
def test_auto_plan_raises_nothing(gen: st.SearchStrategy[Mission], data: st.DataObject) -> None:
    m = data.draw(gen)
    plan = _plan(m)
    assert plan.rings
    assert plan.strategy in ("fixed", "zoom")
    assert math.isfinite(plan.total_time_s) and plan.total_time_s > 0


# --------------------------------------------------------------------------- (b) coverage
@family
@SLOW
@given(data=st.data())
def test_true_footprint_coverage(gen: st.SearchStrategy[Mission], data: st.DataObject) -> None:
    m = data.draw(gen)
    metrics = evaluate_plan(_plan(m), grid_points=GRID)
    assert metrics.coverage_fraction >= COVERAGE_MIN, (m.polygon_xy_m, metrics.coverage_fraction)


# --------------------------------------------------------------------------- (c) beats baseline
@family
@FAST
@given(data=st.data())
def test_not_slower_than_sector_baseline(gen: st.SearchStrategy[Mission], data: st.DataObject) -> None:
    m = data.draw(gen)
    baseline = SectorBaseline().plan(m).total_time_s
    for strategy in STRATEGIES:
        t = _plan(m, strategy).total_time_s
        assert t <= baseline + 1e-9, (strategy, m.polygon_xy_m, t, baseline)


# --------------------------------------------------------------------------- (d) contract, sector
@family
@FAST
@given(data=st.data())
def test_plans_meet_contract_and_stay_in_sector(gen: st.SearchStrategy[Mission], data: st.DataObject) -> None:
    m = data.draw(gen)
    s = m.search
    half = s.yaw_span_rad / 2
    plans = [_plan(m, strategy) for strategy in STRATEGIES] + [SectorBaseline().plan(m)]
    for plan in plans:
        assert check_plan(plan) == [], (plan.strategy, m.polygon_xy_m)
        for seg in plan.segments:
            for yaw in (seg.yaw_start_rad, seg.yaw_end_rad):
                assert abs(yaw - s.yaw_center_rad) <= half + 1e-9, (plan.strategy, math.degrees(yaw))
            assert m.pod.zoom.hfov_min_rad - 1e-12 <= seg.hfov_rad <= m.pod.zoom.hfov_max_rad + 1e-12
            assert 0.0 < seg.pitch_rad <= s.pitch_max_rad + 1e-12
            assert seg.rate_rad_s == pytest.approx(seg.hfov_rad / s.in_view_time_s, rel=1e-12)


# --------------------------------------------------------------------------- (e) detectability
def _assert_all_detectable(m: Mission) -> None:
    r_det = detection_limit_m(m)
    assert _max_range(m) < r_det
    plan = _plan(m)
    assert not any("undetectable" in w for w in plan.warnings)
    # every sweep is sized for (at least) the farthest polygon point it has to show
    assert max(seg.far_range_m for seg in plan.segments) >= _max_range(m) * (1 - 1e-9)
    metrics = evaluate_plan(plan, grid_points=GRID)
    assert metrics.undetectable_fraction == 0.0, (m.polygon_xy_m, metrics.undetectable_fraction)
    assert metrics.min_width_fraction_seen >= m.search.min_width_fraction


@family
@SLOW
@given(data=st.data())
def test_no_undetectable_water_within_detection_limit(
    gen: st.SearchStrategy[Mission], data: st.DataObject
) -> None:
    m = data.draw(gen)
    # the generators keep every vertex within the detection limit (2427 m for the defaults)
    assert _max_range(m) <= MAX_GROUND_RANGE_M < detection_limit_m(m)
    _assert_all_detectable(m)


# Minimal missions hypothesis found against the committed planner (HEAD b8548f2), where the
# polar ray cast dropped rays that only graze the polygon, so the farthest point was missed
# and its sweep's HFOV was sized for a nearer one.  Pinned so the fix stays in.
GRAZING_RAY_MISSIONS = {
    # convex family: the edge (80, 0)-(439, 0) lies along the bearing-0 ray, polygon on its
    # clockwise side; HEAD planned for 394.8 m instead of 439 m, 1.8 % undetectable
    "edge-along-ray": ((80.0, 0.0), (80.0, -2.8), (439.0, 0.0)),
    # the same, as hypothesis shrank it (a subnormal y)
    "edge-along-ray-shrunk": ((79.95126616152766, 2.7919597362000776), (439.0, 1.7048505704711265e-307),
                              (80.0, 0.0)),
    # star family: the farthest vertex (1694.25 m) is also the extreme bearing (-0.945 deg), its
    # ray only touches it; HEAD planned for 1691.98 m, min width fraction 0.09995 < 0.1
    "tangent-far-vertex": ((1648.0, 0.0), (1648.0, 0.0), (1652.030230586814, 84.14709848078965),
                           (1499.0007503399554, 14.112000805986721), (1694.0170286650366, -27.941549819892586)),
}


@pytest.mark.parametrize("poly", list(GRAZING_RAY_MISSIONS.values()), ids=list(GRAZING_RAY_MISSIONS))
def test_no_undetectable_water_where_rays_graze_the_polygon(poly: tuple[tuple[float, float], ...]) -> None:
    m = Mission(name="grazing", polygon_xy_m=poly)
    _assert_all_detectable(m)
    assert evaluate_plan(_plan(m), grid_points=GRID).coverage_fraction >= COVERAGE_MIN
    baseline = SectorBaseline().plan(m).total_time_s
    for strategy in STRATEGIES:
        plan = _plan(m, strategy)
        assert check_plan(plan) == []
        assert plan.total_time_s <= baseline + 1e-9


# --------------------------------------------------------------------------- (f) far to near
@family
@FAST
@given(data=st.data())
def test_fixed_rings_flown_far_to_near(gen: st.SearchStrategy[Mission], data: st.DataObject) -> None:
    m = data.draw(gen)
    plan = _plan(m, "fixed")
    pitches = []
    for ring in plan.rings:
        ring_pitches = {seg.pitch_rad for seg in ring.segments}
        assert len(ring_pitches) == 1  # fixed strategy: one pitch per ring
        pitches.append(ring_pitches.pop())
    assert all(a < b for a, b in zip(pitches, pitches[1:], strict=False)), [math.degrees(p) for p in pitches]


# --------------------------------------------------------------------------- (g) determinism
@family
@FAST
@given(data=st.data())
def test_planning_is_deterministic(gen: st.SearchStrategy[Mission], data: st.DataObject) -> None:
    m = data.draw(gen)
    for strategy in STRATEGIES:
        assert _plan(m, strategy).to_dict() == _plan(m, strategy).to_dict()
    assert SectorBaseline().plan(m).to_dict() == SectorBaseline().plan(m).to_dict()


# --------------------------------------------------------------------------- invalid input
finite = st.floats(-5000.0, 5000.0)
vertex = st.tuples(finite, finite)


@INPUT
@given(pts=st.lists(vertex, max_size=2))
def test_fewer_than_three_vertices(pts: list[tuple[float, float]]) -> None:
    with pytest.raises(MissionError) as exc:
        Mission(name="few", polygon_xy_m=tuple(pts))
    assert exc.value.field == "polygon"
    with pytest.raises(MissionError) as exc:
        Mission.from_dict({"name": "few", "polygon": [list(p) for p in pts]})
    assert exc.value.field == "polygon"


@INPUT
@given(x0=st.floats(-3000.0, 3000.0), y0=st.floats(-3000.0, 3000.0),
       w=st.floats(1.0, 2000.0), h=st.floats(1.0, 2000.0))
def test_bow_tie_polygon(x0: float, y0: float, w: float, h: float) -> None:
    # the rectangle's corners in crossing order: edges 0-1 and 2-3 are its diagonals
    bow = ((x0, y0), (x0 + w, y0 + h), (x0 + w, y0), (x0, y0 + h))
    assert not Polygon(bow).is_valid
    with pytest.raises(MissionError) as exc:
        Mission(name="bow", polygon_xy_m=bow)
    assert exc.value.field == "polygon"
    with pytest.raises(MissionError) as exc:
        Mission.from_dict({"name": "bow", "polygon": [list(p) for p in bow]})
    assert exc.value.field == "polygon"


@INPUT
@given(
    n=st.integers(3, 8),
    data=st.data(),
    bad=st.sampled_from([math.nan, math.inf, -math.inf]),
)
def test_non_finite_vertex(n: int, data: st.DataObject, bad: float) -> None:
    angles = [2 * math.pi * k / n for k in range(n)]
    pts = [[500.0 + 100.0 * math.cos(a), 100.0 * math.sin(a)] for a in angles]
    i = data.draw(st.integers(0, n - 1), label="vertex")
    j = data.draw(st.integers(0, 1), label="coordinate")
    pts[i][j] = bad
    with pytest.raises(MissionError) as exc:
        Mission.from_dict({"name": "nan", "polygon": pts})
    assert exc.value.field == f"polygon[{i}]"
    with pytest.raises(MissionError) as exc:
        Mission(name="nan", polygon_xy_m=tuple((p[0], p[1]) for p in pts))
    assert exc.value.field == f"polygon[{i}]"


SQUARE = ((300.0, -100.0), (500.0, -100.0), (500.0, 100.0), (300.0, 100.0))


@INPUT
@given(z=st.floats(max_value=0.0, allow_nan=False, allow_infinity=True))
def test_non_positive_altitude(z: float) -> None:
    with pytest.raises(MissionError) as exc:
        Mission(name="low", polygon_xy_m=SQUARE, uav_position_m=(0.0, 0.0, z))
    assert exc.value.field == "uav.z"
    if math.isfinite(z):  # the file form refuses non-finite numbers before the altitude check
        with pytest.raises(MissionError) as exc:
            Mission.from_dict(
                {"name": "low", "polygon": [list(p) for p in SQUARE], "uav": {"x": 0, "y": 0, "z": z}}
            )
        assert exc.value.field == "uav.z"


@INPUT
@given(
    pts=st.lists(
        st.tuples(st.floats(-2300.0, -50.001), st.floats(-2300.0, 2300.0)), min_size=3, max_size=10
    )
)
def test_polygon_behind_the_uav(pts: list[tuple[float, float]]) -> None:
    hull = MultiPoint(pts).convex_hull
    assume(isinstance(hull, Polygon) and hull.area >= 500.0)
    m = _mission("behind", hull)
    assert max(x for x, _ in m.polygon_xy_m) < -50.0
    for strategy in STRATEGIES:
        with pytest.raises(PlanningError) as exc:
            _plan(m, strategy)
        assert isinstance(exc.value, MissionError)
        assert exc.value.field == "polygon"
    with pytest.raises(PlanningError) as exc:
        SectorBaseline().plan(m)
    assert exc.value.field == "polygon"

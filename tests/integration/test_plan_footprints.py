"""The map's truth of the plan: ``POST /api/plan`` gives each segment's footprint on the water as
an annular sector (near and far range of the image band, the yaws its axis sweeps), and the live
state says which segment is flown and how far it is swept (``scan``).

The footprints are checked against the plan itself (ranges from pitch, vertical FOV and
altitude; yaws and order of the segments) and against the polygon with shapely: where the plan
claims full coverage, the sectors cover the polygon and every vertex lies in some band, and on
a triangle (whose centre-range arcs miss the polygon) every sector meets it.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest
import shapely
from fastapi.testclient import TestClient

from auslun_core.camera import vfov_from_hfov
from auslun_core.mission import Mission
from auslun_core.planning.report import jsonable, plan_document
from auslun_core.sim.runner import Simulator
from auslun_core.sim.scenario import load_scenario
from auslun_core.supervision.modes import Mode
from auslun_core.supervision.run import ScanProgressState
from gcs_server.app import create_app
from gcs_server.schemas import StateMessage
from gcs_server.settings import Settings

CASES = Path(__file__).resolve().parents[2] / "auslun_core" / "cases"
UAV = {"x": 0.0, "y": 0.0, "z": 7.5}
SEARCH = {"yaw_center_deg": 0.0, "yaw_span_deg": 180.0}
SQUARE = {"name": "square", "polygon": [[250, -300], [750, -300], [750, 300], [250, 300]], "uav": UAV,
          "search": SEARCH}
TRIANGLE = {"name": "triangle", "polygon": [[250, -300], [750, 0], [250, 300]], "uav": UAV, "search": SEARCH}


@pytest.fixture(scope="module")
def client(tmp_path_factory: pytest.TempPathFactory) -> Any:
    app = create_app(Settings(data_dir=tmp_path_factory.mktemp("fp") / "var", speed=50.0, port=8000, viser_port=0))
    with TestClient(app) as c:
        yield c


def _case(name: str) -> dict[str, Any]:
    body: dict[str, Any] = json.loads((CASES / f"{name}.json").read_text())
    return body


def _sector(f: dict[str, Any]) -> Any:
    return shapely.make_valid(shapely.Polygon(f["polygon_xy_m"]))


@pytest.mark.parametrize("body", [_case("yas"), SQUARE, TRIANGLE], ids=["yas", "square", "triangle"])
def test_footprints_are_the_plan_segments_bands(client: Any, body: dict[str, Any]) -> None:
    doc = client.post("/api/plan", json=body).json()
    fps = doc["footprints"]
    segments = [sw for ring in doc["rings"] for sw in ring["sweeps"]]
    assert len(fps) == len(segments) > 0
    assert [f["segment"] for f in fps] == list(range(len(fps)))
    mission = Mission.from_dict(body)
    h, aspect = mission.altitude_m, mission.pod.aspect_ratio
    ux, uy = mission.uav_xy_m
    for f, sw in zip(fps, segments, strict=True):
        # the segment's own yaws, pitch and zoom, in flown order
        assert f["yaw_start_deg"] == pytest.approx(sw["yaw_start_deg"])
        assert f["yaw_end_deg"] == pytest.approx(sw["yaw_end_deg"])
        assert f["pitch_deg"] == pytest.approx(sw["pitch_deg"]) and f["hfov_deg"] == pytest.approx(sw["hfov_deg"])
        assert f["chain"] == sw["chain"]
        # near / far: the ground hits of the image's bottom and top edges, rho = h / tan(depression)
        vfov = vfov_from_hfov(math.radians(sw["hfov_deg"]), aspect)
        assert f["vfov_deg"] == pytest.approx(math.degrees(vfov))
        assert f["near_m"] == pytest.approx(h / math.tan(math.radians(sw["pitch_deg"]) + vfov / 2))
        top = math.radians(sw["pitch_deg"]) - vfov / 2
        if not f["far_capped"]:
            assert f["far_m"] == pytest.approx(h / math.tan(top))
        else:
            assert top <= 0 or h / math.tan(top) > f["far_m"]
        assert 0 < f["near_m"] < f["far_m"]
        assert f["near_m"] < f["axis_m"] <= f["far_m"]
        if not f["far_capped"]:
            assert f["axis_m"] == pytest.approx(h / math.tan(math.radians(sw["pitch_deg"])))
        # the outline lies in the band and within the swept yaws
        lo, hi = sorted((f["yaw_start_deg"], f["yaw_end_deg"]))
        for x, y in f["polygon_xy_m"]:
            r = math.hypot(x - ux, y - uy)
            assert f["near_m"] - 0.02 <= r <= f["far_m"] + 0.02
            a = math.degrees(math.atan2(y - uy, x - ux))
            tol = math.degrees(0.01 / r) + 1e-6  # the outline is rounded to the centimetre
            assert any(lo - tol <= a + k <= hi + tol for k in (-360.0, 0.0, 360.0)), (a, lo, hi)
    # the sectors tell the claimed coverage: the polygon is inside them, each vertex in some band
    poly = shapely.Polygon(body["polygon"])
    assert doc["coverage_fraction"] >= 0.999
    union = shapely.union_all([_sector(f) for f in fps])
    assert shapely.intersection(union, poly).area / poly.area >= 0.999
    for vx, vy in body["polygon"]:
        r, a = math.hypot(vx - ux, vy - uy), math.degrees(math.atan2(vy - uy, vx - ux))
        assert any(f["near_m"] - 1e-6 <= r <= f["far_m"] + 1e-6
                   and min(f["yaw_start_deg"], f["yaw_end_deg"]) - 1e-6 <= a
                   <= max(f["yaw_start_deg"], f["yaw_end_deg"]) + 1e-6 for f in fps), (vx, vy)


def test_triangle_footprints_meet_the_polygon_where_the_centre_arcs_do_not(client: Any) -> None:
    doc = client.post("/api/plan", json=TRIANGLE).json()
    poly = shapely.Polygon(TRIANGLE["polygon"])
    # the centre arc of the ring (what the map used to draw) misses the triangle ...
    ring = doc["rings"][0]
    arc = shapely.Point(0, 0).buffer(ring["range_m"], quad_segs=256).exterior
    assert not arc.intersects(poly)
    # ... each footprint meets it
    assert all(_sector(f).intersects(poly) for f in doc["footprints"])


def test_plan_keeps_its_fields_and_documents_the_footprints(client: Any) -> None:
    body = _case("corridor")
    doc = client.post("/api/plan", json=body).json()
    expected = jsonable(plan_document(Mission.from_dict(body), "auto", with_baseline=True))
    assert {k: v for k, v in doc.items() if k != "footprints"} == expected
    schemas = client.get("/openapi.json").json()["components"]["schemas"]
    props = schemas["FootprintOut"]["properties"]
    assert {"ring", "segment", "near_m", "far_m", "yaw_start_deg", "yaw_end_deg", "polygon_xy_m"} <= set(props)
    assert "scan" in schemas["StateMessage"]["properties"] and "ScanProgressOut" in schemas


def test_scan_progress_moves_along_the_segments_during_search() -> None:
    sim = Simulator(load_scenario("corridor"), 1)
    scan = sim.run.supervisor.scan
    seen: list[tuple[int, float]] = []
    while sim.run.supervisor.mode in (Mode.IDLE, Mode.SEARCH) and sim.t_s < 120 and not sim.done:
        sim.tick()
        st = sim.run.state()
        assert st.scan is not None
        if st.mode is Mode.SEARCH:
            seen.append((st.scan.segment, st.scan.swept_fraction))
            # plan_progress counts the finished segments' time; scan says which one is flown
            done = sum(s.time_s for s in scan.segments[: st.scan.segment])
            assert st.plan_progress == pytest.approx(done / sum(s.time_s for s in scan.segments))
            msg = StateMessage.of_run(st, status="running", run_id="r", wall_time=0.0, events=[])
            assert msg.scan is not None and msg.scan.segment == st.scan.segment
            assert msg.scan.swept_fraction == pytest.approx(st.scan.swept_fraction)
    assert len(seen) > 20
    assert seen == sorted(seen), "the scan went back without an interruption"
    assert seen[-1] > seen[0]
    assert any(0.05 < f < 0.95 for _, f in seen), "no segment was seen part-swept"


def test_scan_progress_at_an_interruption_resumes_half_an_image_back() -> None:
    sim = Simulator(load_scenario("corridor"), 1)
    while sim.run.supervisor.mode is not Mode.SEARCH:
        sim.tick()
    scan = sim.run.supervisor.scan
    while True:  # into the middle of a sweep
        sim.tick()
        st = ScanProgressState.of(scan, sim.t_s)
        seg = scan.segments[st.segment]
        if 0.3 < st.swept_fraction < 0.9 and seg.span_rad > 2 * seg.hfov_rad:
            break
    scan.interrupt(sim.t_s)
    after = ScanProgressState.of(scan, sim.t_s)
    assert after.segment == st.segment
    back = 0.5 * seg.hfov_rad / seg.span_rad
    assert after.swept_fraction == pytest.approx(st.swept_fraction - back, abs=1e-9)


def test_console_serves_the_map_stylesheet_and_nothing_else_under_css(client: Any) -> None:
    r = client.get("/css/map.css")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/css") and ".auslun-ctl" in r.text
    for path in ("/css/", "/css/missing.css", "/css/sub/map.css", "/css/map.txt"):
        assert client.get(path).status_code == 404, path

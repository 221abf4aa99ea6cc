"""Unit tests for auslun_core.mission (mission files, validation with named fields)."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import pytest

from auslun_core.camera import ZoomModel
from auslun_core.mission import CASE_NAMES, Mission, MissionError, PodParams, SearchParams, load_mission

SHARED_CASES = Path("/work/shared/cases")
D = math.radians

SQUARE = [[100.0, -50.0], [300.0, -50.0], [300.0, 150.0], [100.0, 150.0]]


def _base() -> dict:
    return {
        "name": "test square",
        "polygon": copy.deepcopy(SQUARE),
        "uav": {"x": 0.0, "y": 0.0, "z": 7.5},
        "search": {"yaw_center_deg": 10.0, "yaw_span_deg": 120.0, "ring_overlap": 0.2},
        "pod": {"hfov_min_deg": 3.0, "hfov_max_deg": 60.0, "aspect_ratio": 1.5},
    }


def _field_of(data) -> str:
    with pytest.raises(MissionError) as info:
        Mission.from_dict(data)
    return info.value.field


def _assert_missions_close(a: Mission, b: Mission) -> None:
    assert a.name == b.name
    assert len(a.polygon_xy_m) == len(b.polygon_xy_m)
    for p, q in zip(a.polygon_xy_m, b.polygon_xy_m, strict=True):
        assert p == pytest.approx(q, rel=1e-15, abs=0)
    assert a.uav_position_m == pytest.approx(b.uav_position_m, rel=1e-15)
    for f in SearchParams.__dataclass_fields__:
        assert getattr(a.search, f) == pytest.approx(getattr(b.search, f), rel=1e-13, abs=1e-15), f
    assert a.pod.aspect_ratio == pytest.approx(b.pod.aspect_ratio, rel=1e-15)
    assert a.pod.max_rate_rad_s == pytest.approx(b.pod.max_rate_rad_s, rel=1e-13)
    assert a.pod.zoom_full_range_s == pytest.approx(b.pod.zoom_full_range_s, rel=1e-15)
    assert a.pod.zoom.hfov_min_rad == pytest.approx(b.pod.zoom.hfov_min_rad, rel=1e-13)
    assert a.pod.zoom.hfov_max_rad == pytest.approx(b.pod.zoom.hfov_max_rad, rel=1e-13)
    assert a.pod.zoom.steps_rad == pytest.approx(b.pod.zoom.steps_rad, rel=1e-13)
    assert dict(a.extra) == dict(b.extra)


# --------------------------------------------------------------------------- shipped cases
@pytest.mark.parametrize("name", ["yas", "corridor", "bay"])
def test_load_shipped_case_matches_shared_file(name):
    assert name in CASE_NAMES
    m = load_mission(name)
    raw = json.loads((SHARED_CASES / f"{name}.json").read_text())

    assert m.name == raw["name"]
    assert len(m.polygon_xy_m) == len(raw["polygon"]) >= 3
    for p, q in zip(m.polygon_xy_m, raw["polygon"], strict=True):
        assert p == (q[0], q[1])
    assert m.uav_position_m == (raw["uav"]["x"], raw["uav"]["y"], raw["uav"]["z"])
    assert m.altitude_m == 7.5
    assert m.uav_xy_m == (0.0, 0.0)

    s = raw["search"]
    assert m.search.yaw_center_rad == pytest.approx(D(s["yaw_center_deg"]), abs=1e-15)
    assert m.search.yaw_span_rad == pytest.approx(math.pi, rel=1e-15)  # 180 deg
    assert m.search.target_length_m == s["target_length_m"]
    assert m.search.min_width_fraction == s["min_width_fraction"]
    assert m.search.ring_overlap == s["ring_overlap"]
    assert m.search.in_view_time_s == s["in_view_time_s"]

    p = raw["pod"]
    assert m.pod.zoom.hfov_min_rad == pytest.approx(D(p["hfov_min_deg"]), rel=1e-15)
    assert m.pod.zoom.hfov_max_rad == pytest.approx(D(p["hfov_max_deg"]), rel=1e-15)
    assert m.pod.zoom.hfov_min_rad == pytest.approx(2.36 * math.pi / 180.0, rel=1e-15)
    assert m.pod.zoom.hfov_max_rad == pytest.approx(63.49 * math.pi / 180.0, rel=1e-15)
    assert m.pod.zoom.continuous
    assert m.pod.aspect_ratio == pytest.approx(16.0 / 9.0, rel=1e-15)
    assert m.pod.max_rate_rad_s == pytest.approx(20.0 * math.pi / 180.0, rel=1e-15)

    # keys the module does not interpret are kept
    assert m.extra["paper_result"] == raw["paper_result"]
    assert m.extra["frame"] == raw["frame"]
    assert m.polygon.area > 0 and m.polygon.is_valid


def test_load_case_by_path_equals_by_name():
    _assert_missions_close(load_mission(SHARED_CASES / "corridor.json"), load_mission("corridor"))
    _assert_missions_close(load_mission(str(SHARED_CASES / "bay.json")), load_mission("bay"))


def test_defaults_when_sections_missing():
    m = Mission.from_dict({"polygon": SQUARE})
    assert m.name == "mission"
    assert m.uav_position_m == (0.0, 0.0, 7.5)
    assert m.search == SearchParams()
    assert m.search.yaw_span_rad == pytest.approx(math.pi)
    assert m.pod.aspect_ratio == pytest.approx(16 / 9)
    assert m.pod.zoom == ZoomModel()
    assert m.pod == PodParams()


def test_from_dict_converts_degrees():
    m = Mission.from_dict(_base())
    assert m.search.yaw_center_rad == pytest.approx(10.0 * math.pi / 180.0)
    assert m.search.yaw_span_rad == pytest.approx(2.0 * math.pi / 3.0)
    assert m.search.ring_overlap == 0.2
    assert m.pod.zoom.hfov_min_rad == pytest.approx(math.pi / 60.0)
    assert m.pod.zoom.hfov_max_rad == pytest.approx(math.pi / 3.0)
    assert m.pod.aspect_ratio == 1.5


@pytest.mark.parametrize(("raw", "expected"), [("16:9", 16 / 9), ("4:3", 4 / 3), ("1.5", 1.5), (2, 2.0)])
def test_aspect_ratio_forms(raw, expected):
    d = _base()
    d["pod"]["aspect_ratio"] = raw
    assert Mission.from_dict(d).pod.aspect_ratio == pytest.approx(expected, rel=1e-15)


# --------------------------------------------------------------------------- round trips
@pytest.mark.parametrize("name", ["yas", "corridor", "bay"])
def test_case_round_trip(name):
    m = load_mission(name)
    d = m.to_dict()
    json.dumps(d)  # serialisable
    assert d["search"]["yaw_span_deg"] == pytest.approx(180.0)
    assert d["pod"]["hfov_min_deg"] == pytest.approx(2.36)
    assert d["paper_result"] == m.extra["paper_result"]
    _assert_missions_close(Mission.from_dict(d), m)
    _assert_missions_close(Mission.from_dict(json.loads(json.dumps(d))), m)


def test_round_trip_with_zoom_steps_and_extras():
    d = _base()
    d["pod"]["zoom_steps_deg"] = [30.0, 3.0, 60.0, 10.0]
    d["pod"]["max_rate_deg_s"] = 15.0
    d["pod"]["zoom_full_range_s"] = 2.5
    d["search"]["pointing_margin_deg"] = 0.5
    d["search"]["pitch_max_deg"] = 80.0
    d["uav"] = {"x": 1.5, "y": -2.0, "z": 12.0}
    d["custom"] = {"a": [1, 2, 3]}
    m = Mission.from_dict(d)
    assert m.pod.zoom.steps_rad == pytest.approx([D(3.0), D(10.0), D(30.0), D(60.0)])  # sorted
    assert m.extra == {"custom": {"a": [1, 2, 3]}}
    out = m.to_dict()
    assert out["pod"]["zoom_steps_deg"] == pytest.approx([3.0, 10.0, 30.0, 60.0])
    assert out["uav"] == {"x": 1.5, "y": -2.0, "z": 12.0}
    assert out["custom"] == {"a": [1, 2, 3]}
    _assert_missions_close(Mission.from_dict(out), m)


def test_round_trip_with_zoom_step_count():
    d = _base()
    d["pod"]["zoom_step_count"] = 4
    m = Mission.from_dict(d)
    assert len(m.pod.zoom.steps_rad) == 4
    assert m.pod.zoom.steps_rad[0] == pytest.approx(D(3.0))
    assert m.pod.zoom.steps_rad[-1] == pytest.approx(D(60.0))
    back = Mission.from_dict(m.to_dict())
    _assert_missions_close(back, m)


def test_dict_round_trip_is_stable():
    d1 = load_mission("yas").to_dict()
    d2 = Mission.from_dict(d1).to_dict()
    assert d1.keys() == d2.keys()
    assert d1["polygon"] == d2["polygon"]
    for sec in ("search", "pod"):
        assert d1[sec].keys() == d2[sec].keys()
        for k in d1[sec]:
            assert d2[sec][k] == pytest.approx(d1[sec][k], rel=1e-13)


def test_closed_ring_is_deduplicated():
    d = _base()
    d["polygon"] = SQUARE + [SQUARE[0]]
    m = Mission.from_dict(d)
    assert len(m.polygon_xy_m) == 4
    assert m.polygon_xy_m == tuple(tuple(v) for v in SQUARE)
    assert m.polygon.area == pytest.approx(200.0 * 200.0)


# --------------------------------------------------------------------------- invalid input
def _with(path: str, value):
    d = _base()
    *head, last = path.split(".")
    sec = d
    for k in head:
        sec = sec[k]
    sec[last] = value
    return d


@pytest.mark.parametrize(
    ("data", "field"),
    [
        (_with("polygon", [[0.0, 0.0], [1.0, 0.0]]), "polygon"),
        (_with("polygon", [[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]]), "polygon"),  # closed 2-gon
        (_with("polygon", []), "polygon"),
        (_with("polygon", [[0.0, 0.0], [10.0, 10.0], [10.0, 0.0], [0.0, 10.0]]), "polygon"),  # bow-tie
        (_with("polygon", [[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]), "polygon"),  # zero area
        (_with("polygon", [[0.0, 0.0], [10.0, 0.0], [float("nan"), 5.0], [0.0, 10.0]]), "polygon[2]"),
        (_with("polygon", [[0.0, 0.0], [10.0, float("inf")], [10.0, 10.0]]), "polygon[1]"),
        (_with("polygon", [[0.0, 0.0], [10.0, 0.0], [10.0, -float("inf")]]), "polygon[2]"),
        (_with("polygon", [[0.0, 0.0], ["10", 0.0], [10.0, 10.0]]), "polygon[1]"),
        (_with("polygon", [[0.0, 0.0], [10.0, 0.0], [True, 10.0]]), "polygon[2]"),
        (_with("polygon", [[0.0, 0.0], [10.0, 0.0, 1.0], [10.0, 10.0]]), "polygon[1]"),
        (_with("polygon", [[0.0, 0.0], None, [10.0, 10.0]]), "polygon[1]"),
        (_with("polygon", "not a list"), "polygon"),
        (_with("uav.z", 0.0), "uav.z"),
        (_with("uav.z", -5.0), "uav.z"),
        (_with("uav.x", float("nan")), "uav.x"),
        (_with("uav", [0, 0, 7]), "uav"),
        (_with("search.ring_overlap", 1.0), "search.ring_overlap"),
        (_with("search.ring_overlap", -0.1), "search.ring_overlap"),
        (_with("search.min_width_fraction", 0.0), "search.min_width_fraction"),
        (_with("search.min_width_fraction", 1.5), "search.min_width_fraction"),
        (_with("search.yaw_span_deg", 0.0), "search.yaw_span_deg"),
        (_with("search.yaw_span_deg", 400.0), "search.yaw_span_deg"),
        (_with("search.yaw_span_deg", "wide"), "search.yaw_span_deg"),
        (_with("search.target_length_m", 0.0), "search.target_length_m"),
        (_with("search.in_view_time_s", float("inf")), "search.in_view_time_s"),
        (_with("search.pitch_max_deg", 95.0), "search.pitch_max_deg"),
        (_with("search", "nope"), "search"),
        (_with("pod.aspect_ratio", "16:0"), "pod.aspect_ratio"),
        (_with("pod.aspect_ratio", "wide"), "pod.aspect_ratio"),
        (_with("pod.aspect_ratio", -1.0), "pod.aspect_ratio"),
        (_with("pod.aspect_ratio", True), "pod.aspect_ratio"),
        (_with("pod.hfov_min_deg", 70.0), "pod.hfov_min_deg"),  # > hfov_max_deg 60
        (_with("pod.zoom_steps_deg", [2.0, 30.0]), "pod.zoom_steps_deg[0]"),  # below 3
        (_with("pod.zoom_steps_deg", [10.0, 61.0]), "pod.zoom_steps_deg[1]"),  # above 60
        (_with("pod.zoom_steps_deg", []), "pod.zoom_steps_deg"),
        (_with("pod.zoom_step_count", 1), "pod.zoom_step_count"),
        (_with("pod.max_rate_deg_s", 0.0), "pod.max_rate_deg_s"),
        (_with("name", ""), "name"),
    ],
)
def test_invalid_input_names_field(data, field):
    assert _field_of(data) == field


@pytest.mark.parametrize("value", [180.0, 0.0, -1.0])
def test_invalid_hfov_max_is_a_pod_hfov_error(value):
    # the error names the limit that is wrong
    assert _field_of(_with("pod.hfov_max_deg", value)) == "pod.hfov_max_deg"


def test_missing_polygon():
    d = _base()
    del d["polygon"]
    assert _field_of(d) == "polygon"


def test_not_an_object():
    assert _field_of([1, 2, 3]) == "mission"


def test_zoom_steps_and_count_together_rejected():
    d = _base()
    d["pod"]["zoom_steps_deg"] = [10.0]
    d["pod"]["zoom_step_count"] = 3
    assert _field_of(d) == "pod.zoom_steps_deg"


def test_mission_error_is_value_error_with_reason():
    with pytest.raises(ValueError, match=r"^search\.ring_overlap: ") as info:
        Mission.from_dict(_with("search.ring_overlap", 1.0))
    assert info.value.reason
    assert isinstance(info.value, MissionError)


def test_direct_constructor_validates():
    with pytest.raises(MissionError) as info:
        Mission(name="x", polygon_xy_m=((0.0, 0.0), (1.0, 0.0), (1.0, float("nan"))))
    assert info.value.field == "polygon[2]"
    with pytest.raises(MissionError) as info:
        Mission(name="x", polygon_xy_m=tuple(tuple(v) for v in SQUARE), uav_position_m=(0.0, 0.0, 0.0))
    assert info.value.field == "uav.z"
    with pytest.raises(MissionError) as info:
        SearchParams(ring_overlap=1.0)
    assert info.value.field == "search.ring_overlap"


def test_bad_json_file(tmp_path):
    f = tmp_path / "bad.json"
    f.write_text('{"polygon": [[0, 0], [1, 0], [1, 1]],')
    with pytest.raises(MissionError) as info:
        load_mission(f)
    assert info.value.field == "file"


def test_valid_file_from_tmp_path(tmp_path):
    f = tmp_path / "ok.json"
    f.write_text(json.dumps(_base()))
    m = load_mission(f)
    assert m.name == "test square"
    assert len(m.polygon_xy_m) == 4


def test_invalid_content_in_file_names_content_field(tmp_path):
    f = tmp_path / "alt.json"
    f.write_text(json.dumps(_with("uav.z", -1.0)))
    with pytest.raises(MissionError) as info:
        load_mission(f)
    assert info.value.field == "uav.z"


@pytest.mark.parametrize("name", ["does_not_exist.json", "nosuchcase"])
def test_missing_file(tmp_path, name):
    with pytest.raises(MissionError) as info:
        load_mission(tmp_path / name)
    assert info.value.field == "file"
    with pytest.raises(MissionError) as info:
        load_mission(str(tmp_path / name))
    assert info.value.field == "file"


def _with_pod(pod: dict) -> dict:
    return {"polygon": [[100, -100], [800, -100], [800, 100], [100, 100]], "uav": {"x": 0, "y": 0, "z": 120},
            "pod": pod}


def test_a_shipped_lens_sets_the_hfov_range_and_round_trips():
    m = Mission.from_dict(_with_pod({"lens": "siyi_zr10"}))
    lens = m.pod.lens
    assert lens is not None and lens.name == "siyi_zr10" and lens.zoom_max == 30.0
    assert math.degrees(m.pod.zoom.hfov_max_rad) == pytest.approx(62.0)
    assert m.pod.zoom.hfov_min_rad == pytest.approx(lens.hfov_narrow_rad)
    back = Mission.from_dict(m.to_dict())
    assert back.pod.lens == lens and back.pod.zoom == m.pod.zoom
    narrower = Mission.from_dict(_with_pod({"lens": "siyi_zr10", "hfov_max_deg": 40.0}))  # within the lens: kept
    assert math.degrees(narrower.pod.zoom.hfov_max_rad) == pytest.approx(40.0)


def test_an_operators_own_lens_record_with_a_measured_table():
    rec = {"name": "my pod", "hfov_wide_deg": 70.0, "zoom_max": 4.0, "zoom_step": 0.5,
           "table": [[1.0, 70.0], [2.0, 38.0], [4.0, 19.0]]}
    m = Mission.from_dict(_with_pod({"lens": rec}))
    assert m.pod.lens is not None and m.pod.lens.zoom_step == 0.5
    assert math.degrees(m.pod.zoom.hfov_min_rad) == pytest.approx(19.0)
    assert math.degrees(m.pod.lens.hfov_for_zoom(2.0)) == pytest.approx(38.0)
    assert Mission.from_dict(m.to_dict()).pod.lens == m.pod.lens


@pytest.mark.parametrize(("lens", "extra", "field"), [
    ("siyi_zz99", {}, "pod.lens"),
    ({"name": "x", "hfov_wide_deg": 200.0, "zoom_max": 4.0}, {}, "pod.lens.hfov_wide_deg"),
    ({"name": "x", "hfov_wide_deg": 60.0, "zoom_max": 4.0, "colour": "red"}, {}, "pod.lens.colour"),
    ("siyi_a8_mini", {"hfov_max_deg": 90.0}, "pod.hfov_max_deg"),  # wider than the lens
    ("siyi_a8_mini", {"hfov_min_deg": 5.0}, "pod.hfov_min_deg"),  # narrower than its 6x
])
def test_a_bad_lens_names_the_field(lens, extra, field):
    with pytest.raises(MissionError) as err:
        Mission.from_dict(_with_pod({"lens": lens, **extra}))
    assert err.value.field == field, str(err.value)

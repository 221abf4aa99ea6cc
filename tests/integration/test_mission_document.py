"""One mission document: POST/PUT /api/missions and POST /api/plan take the mission file as
`auslun plan` does (unknown keys kept and ignored, the same validation errors), geographic
polygons by content type, the deprecated envelope for one release; and the OpenAPI document
says so (every status code, the mission schema, 405 for undeclared methods)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from auslun_core.cli import main
from auslun_core.mission import Mission, MissionError
from gcs_server.app import create_app
from gcs_server.settings import Settings

ROOT = Path(__file__).resolve().parents[2]
SHARED = Path("/work/shared/cases")
CASE_FILES = sorted((ROOT / "auslun_core" / "cases").glob("*.json")) + (
    sorted(SHARED.glob("*.json")) if SHARED.is_dir() else [])
GEO = "application/geo+json"
KML = "application/vnd.google-earth.kml+xml"
LAT0, LON0 = 24.45, 54.60
RING = [[LON0 + 0.005, LAT0 - 0.003], [LON0 + 0.012, LAT0 - 0.003], [LON0 + 0.012, LAT0 + 0.003],
        [LON0 + 0.005, LAT0 + 0.003], [LON0 + 0.005, LAT0 - 0.003]]


@pytest.fixture
def client(tmp_path: Path) -> Any:
    app = create_app(Settings(data_dir=tmp_path / "var", speed=50.0, viser_port=0))
    with TestClient(app) as c:
        c.headers["Authorization"] = f"Bearer {app.state.token}"
        yield c


def _curl_d(path: Path) -> bytes:
    """What `curl -d @file` sends: the file without its carriage returns and newlines."""
    return path.read_bytes().replace(b"\r", b"").replace(b"\n", b"")


@pytest.mark.parametrize("path", CASE_FILES, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_a_shipped_case_uploads_as_curl_sends_it_and_round_trips_unchanged_in_meaning(client: Any, path: Path) -> None:
    r = client.post("/api/missions", content=_curl_d(path),
                    headers={"Content-Type": "application/x-www-form-urlencoded"})
    assert r.status_code == 201, r.text
    original = Mission.from_dict(json.loads(path.read_text()))
    got = client.get(f"/api/missions/{r.json()['id']}").json()
    assert got["name"] == original.name
    assert Mission.from_dict(got["mission"]) == original  # every field, the unknown keys too
    assert got["mission"]["paper_result"] == json.loads(path.read_text())["paper_result"]
    # the stored document uploads again as it is, to the same mission
    again = client.post("/api/missions", json=got["mission"]).json()
    assert Mission.from_dict(again["mission"]) == original
    # and /api/plan takes the very same bytes
    plan = client.post("/api/plan", content=path.read_bytes(), headers={"Content-Type": "application/json"})
    assert plan.status_code == 200 and plan.json()["rings"], plan.text


BAD = [
    {"name": "x"},  # no polygon
    {"polygon": [[100, 0], [200, 100], [200, 0], [100, 100]]},  # self-intersecting
    {"polygon": [[100, 0], [200, 0], [200, 100]], "uav": {"z": 0}},
    {"polygon": [[100, 0], [200, 0], [200, 100]], "search": {"ring_overlap": 1.0}},
    {"polygon": [[100, 0], [200, 0], [200, 100]], "pod": {"hfov_min_deg": 70, "hfov_max_deg": 60}},
    {"polygon": [[100, 0], [200, 0], [200, 100]], "pod": {"aspect_ratio": "16/9"}},
    {"polygon": [[100, 0], [200, 0], [200, 100]], "pod": {"lens": "nikon"}},
    {"polygon": [[100, 0], [200, 0], [200, 100]], "name": "   "},
    {"polygon": [[1e6, 0], [200, 0], [200, 100]]},
]


@pytest.mark.parametrize("doc", BAD, ids=lambda d: ",".join(sorted(d)))
def test_a_bad_document_gets_the_command_lines_error(client: Any, doc: dict[str, Any], tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(MissionError) as info:
        Mission.from_dict(doc)
    f = tmp_path / "bad.json"
    f.write_text(json.dumps(doc))
    assert main(["plan", str(f)]) == 2
    assert f"error: {info.value.field}: {info.value.reason}" in capsys.readouterr().err
    for method, url in (("POST", "/api/missions"), ("POST", "/api/plan")):
        r = client.request(method, url, json=doc)
        assert r.status_code == 422, r.text
        d = r.json()["detail"][0]
        assert (d["field"], d["reason"]) == (info.value.field, info.value.reason)
    assert client.get("/api/missions").json() == []  # nothing stored


def test_names_envelope_and_replacement(client: Any) -> None:
    corridor = json.loads((ROOT / "auslun_core" / "cases" / "corridor.json").read_text())
    r = client.post("/api/missions", json=corridor, params={"name": "from the query"})
    assert r.status_code == 201 and r.json()["name"] == "from the query" == r.json()["mission"]["name"]
    mid = r.json()["id"]
    # the envelope of earlier releases (deprecated): still read, its name replaces the document's
    r = client.put(f"/api/missions/{mid}", json={"mission": corridor, "name": "enveloped"})
    assert r.status_code == 200 and r.json()["name"] == "enveloped"
    # a body with more than the envelope's keys is a document: it needs its polygon
    r = client.post("/api/missions", json={"mission": corridor, "name": "x", "note": "n"})
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "polygon"
    r = client.put(f"/api/missions/{mid}", json={**corridor, "name": "bare", "my_key": {"a": [1, 2]}})
    assert r.status_code == 200 and r.json()["mission"]["my_key"] == {"a": [1, 2]}
    assert client.get(f"/api/missions/{mid}").json()["name"] == "bare"
    assert client.put("/api/missions/nope", json=corridor).status_code == 404
    r = client.post("/api/missions", content=b'{"polygon": [[0, 0], [1, 0], [0, 1]], "x": NaN}',
                    headers={"Content-Type": "application/json"})
    assert r.status_code == 422 and "NaN" in r.json()["detail"][0]["reason"]
    r = client.post("/api/missions", content=b"polygon,0,0", headers={"Content-Type": "text/csv"})
    assert r.status_code == 415
    assert client.post("/api/missions", json=corridor, headers={"Authorization": "Bearer no"}).status_code == 401
    assert len(client.get("/api/missions").json()) == 1


def test_geographic_polygons_by_content_type_and_by_file(client: Any) -> None:
    gj = {"type": "Feature", "properties": {"name": "bay east"}, "geometry": {"type": "Polygon", "coordinates": [RING]}}
    origin = {"origin_lat": LAT0, "origin_lon": LON0}
    r = client.post("/api/missions", content=json.dumps(gj), params=origin, headers={"Content-Type": GEO})
    assert r.status_code == 201, r.text
    poly = r.json()["mission"]["polygon"]
    assert r.json()["name"] == "bay east" and len(poly) == 4 and 400 < poly[0][0] < 600
    coords = " ".join(f"{lo},{la},0" for lo, la in RING)
    kml = (f"<kml xmlns='http://www.opengis.net/kml/2.2'><Placemark><name>k</name><Polygon><outerBoundaryIs>"
           f"<LinearRing><coordinates>{coords}</coordinates></LinearRing></outerBoundaryIs></Polygon></Placemark></kml>")
    r = client.post("/api/missions", content=kml, params=origin, headers={"Content-Type": KML})
    assert r.status_code == 201 and r.json()["mission"]["polygon"] == poly and r.json()["name"] == "k"
    r = client.post("/api/plan", content=kml, params=origin, headers={"Content-Type": KML})
    assert r.status_code == 200 and r.json()["rings"]
    r = client.post("/api/missions", content=json.dumps(gj), headers={"Content-Type": GEO})
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "origin"
    r = client.post("/api/missions", content=json.dumps({"type": "Feature", "geometry": [1]}), params=origin,
                    headers={"Content-Type": GEO})
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "geojson.geometry.type"
    # through /import: the part's type, else its extension, else its content (GeoJSON in a .json)
    for name, content, ctype in (("a.geojson", json.dumps(gj), "application/octet-stream"),
                                 ("a.json", json.dumps(gj), "application/json"), ("a.kml", kml, "")):
        r = client.post("/api/missions/import", params=origin, files={"file": (name, content, ctype)},
                        data={"other": "ignored"})
        assert r.status_code == 201 and r.json()["mission"]["polygon"] == poly, (name, r.text)
    r = client.post("/api/missions/import", json={"polygon": []})
    assert r.status_code == 415
    r = client.post("/api/missions/import", files={"file": ("m.json", "{oops", "application/json")})
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "file"
    r = client.post("/api/missions/import", content=b"--xx\r\nFalse--xx--\r\n",
                    headers={"Content-Type": "multipart/form-data; boundary=xx"})
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "body"
    assert len(client.get("/api/missions").json()) == 5


def test_a_valid_mission_the_planner_cannot_plan(client: Any) -> None:
    behind = {"polygon": [[-300, -100], [-200, -100], [-200, 100]]}  # behind the UAV: outside the 180 deg sector
    r = client.post("/api/plan", json=behind)
    assert r.status_code == 422
    d = r.json()["detail"][0]
    assert d["type"] == "planning_error" and d["field"] == "polygon" and "sector" in d["reason"]
    mid = client.post("/api/missions", json=behind).json()["id"]  # valid: stored
    r = client.post("/api/runs", json={"mission_id": mid})
    assert r.status_code == 409 and "cannot be flown: polygon" in r.json()["detail"]
    corridor = json.loads((ROOT / "auslun_core" / "cases" / "corridor.json").read_text())
    ok = client.post("/api/missions", json=corridor).json()["id"]
    r = client.post("/api/runs", json={"mission_id": ok, "scenario": {"mission": "yas"}})
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "scenario.mission"
    r = client.post("/api/runs", json={"mission_id": ok, "scenario": {"traffic": {"count": 10**400}}})
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "scenario.traffic.count"
    assert client.get("/api/runs").json() == []


def test_the_openapi_document_is_the_contract(client: Any) -> None:
    doc = client.get("/openapi.json").json()
    schemas = doc["components"]["schemas"]
    mission = schemas["MissionDocument"]
    assert mission["required"] == ["polygon"] and mission["properties"]["polygon"]["minItems"] == 3
    body = doc["paths"]["/api/missions"]["post"]["requestBody"]
    assert body == doc["paths"]["/api/plan"]["post"]["requestBody"] == \
        doc["paths"]["/api/missions/{mission_id}"]["put"]["requestBody"]
    assert set(body["content"]) == {"application/json", GEO, KML}
    for path, item in doc["paths"].items():
        for method, op in item.items():
            codes = set(op["responses"])
            if op.get("security"):
                assert "401" in codes, (method, path)
            if "{" in path:
                assert "404" in codes, (method, path)
            for code, resp in op["responses"].items():
                if code.startswith(("4", "5")):
                    ref = resp["content"]["application/json"]["schema"]["$ref"]
                    assert ref.endswith("/ValidationErrors" if code == "422" else "/ErrorMessage"), (method, path)
    assert "HTTPValidationError" not in schemas
    # undeclared methods: 405 with the documented ones; OPTIONS says them too
    r = client.request("TRACE", "/api/missions/abc")
    assert r.status_code == 405 and r.headers["allow"] == "DELETE, GET, PUT"
    r = client.request("OPTIONS", "/api/missions/import")
    assert r.status_code == 204 and r.headers["allow"] == "POST"
    assert client.request("TRACE", "/api/nothing").status_code == 404
    assert client.get("/").status_code == 200  # the console is still served

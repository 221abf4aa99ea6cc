"""The GCS HTTP API and state stream with FastAPI's test client over a temporary data dir,
and a crash test of a real `auslun serve` process."""

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest
from fastapi.testclient import TestClient
from support import wait_for as _wait_for

from gcs_server.app import create_app
from gcs_server.settings import Settings

CASES = Path(__file__).resolve().parents[2] / "auslun_core" / "cases"


def corridor():
    return json.loads((CASES / "corridor.json").read_text())


@pytest.fixture
def make_client(tmp_path):
    def make(speed=50.0):
        app = create_app(Settings(data_dir=tmp_path / "var", speed=speed, port=8000, viser_port=0))
        return TestClient(app)
    return make


def auth(client):
    return {"Authorization": f"Bearer {client.app.state.token}"}


def wait_for(pred, timeout=20.0):
    return _wait_for(pred, timeout, 0.05)


def test_health_plan_and_validation(make_client):
    with make_client() as c:
        assert c.get("/api/health").json()["status"] == "ok"
        doc = c.post("/api/plan", json=corridor()).json()
        assert doc["total_time_s"] < doc["baseline"]["total_time_s"] and doc["coverage_fraction"] >= 0.999
        r = c.post("/api/plan", json={"polygon": [[0, 0], [1, 1]]})
        assert r.status_code == 422
        d = r.json()["detail"][0]
        assert d["field"] == "polygon" and "3 vertices" in d["reason"]
        r = c.post("/api/plan", json={"polygon": [[100, 0], [200, 0], [200, 100]], "uav": {"x": 0, "y": 0, "z": -1}})
        assert r.status_code == 422 and r.json()["detail"][0]["field"] == "uav.z"
        assert c.get("/openapi.json").status_code == 200


def test_mission_crud_auth_and_nothing_stored_on_rejection(make_client):
    with make_client() as c:
        body = {"mission": corridor()}
        assert c.post("/api/missions", json=body).status_code == 401
        assert c.post("/api/missions", json=body, headers={"Authorization": "Bearer nope"}).status_code == 401
        r = c.post("/api/missions", json=body, headers=auth(c))
        assert r.status_code == 201
        mid = r.json()["id"]
        assert [m["id"] for m in c.get("/api/missions").json()] == [mid]
        bad = {"mission": {**corridor(), "polygon": [[100, 0], [200, 100], [200, 0], [100, 100]]}}
        r = c.post("/api/missions", json=bad, headers=auth(c))
        assert r.status_code == 422 and r.json()["detail"][0]["field"] == "polygon"
        assert r.json()["detail"][0]["reason"].startswith("not a simple polygon")
        assert c.put(f"/api/missions/{mid}", json=bad, headers=auth(c)).status_code == 422
        assert len(c.get("/api/missions").json()) == 1
        assert c.get(f"/api/missions/{mid}").json()["mission"]["polygon"] == corridor()["polygon"]
        renamed = {"mission": {**corridor(), "name": "renamed"}}
        assert c.put(f"/api/missions/{mid}", json=renamed, headers=auth(c)).json()["name"] == "renamed"
        assert c.get("/api/missions/nope").status_code == 404
        assert c.delete(f"/api/missions/{mid}").status_code == 401
        assert c.delete(f"/api/missions/{mid}", headers=auth(c)).status_code == 204
        assert c.get("/api/missions").json() == []


def test_geojson_and_kml_import(make_client):
    lat0, lon0 = 24.45, 54.60
    ring = [[lon0 + 0.005, lat0 - 0.003], [lon0 + 0.012, lat0 - 0.003], [lon0 + 0.012, lat0 + 0.003],
            [lon0 + 0.005, lat0 + 0.003], [lon0 + 0.005, lat0 - 0.003]]
    gj = {"type": "Feature", "properties": {"name": "bay east"}, "geometry": {"type": "Polygon", "coordinates": [ring]}}
    with make_client() as c:
        geo = {**auth(c), "Content-Type": "application/geo+json"}
        r = c.post(f"/api/missions?origin_lat={lat0}&origin_lon={lon0}", content=json.dumps(gj), headers=geo)
        assert r.status_code == 201, r.text
        poly = r.json()["mission"]["polygon"]
        assert r.json()["name"] == "bay east" and len(poly) == 4
        assert 400 < poly[0][0] < 600 and -400 < poly[0][1] < -250  # ~0.005 deg lon east, 0.003 deg lat south
        r = c.post("/api/missions", content=json.dumps(gj), headers=geo)
        assert r.status_code == 422 and r.json()["detail"][0]["field"] == "origin"
        # the JSON envelopes of earlier releases for geographic polygons are gone: the error says what to send
        r = c.post("/api/missions", json={"geojson": gj, "origin": {"lat": lat0, "lon": lon0}}, headers=auth(c))
        assert r.status_code == 422 and "application/geo+json" in r.json()["detail"][0]["reason"]
        coords = " ".join(f"{lo},{la},0" for lo, la in ring)
        kml = (f"<kml xmlns='http://www.opengis.net/kml/2.2'><Placemark><name>k</name><Polygon><outerBoundaryIs>"
               f"<LinearRing><coordinates>{coords}</coordinates></LinearRing></outerBoundaryIs></Polygon>"
               f"</Placemark></kml>")
        r = c.post(f"/api/missions/import?origin_lat={lat0}&origin_lon={lon0}", headers=auth(c),
                   files={"file": ("area.kml", kml, "application/vnd.google-earth.kml+xml")})
        assert r.status_code == 201 and r.json()["mission"]["polygon"] == poly
        r = c.post("/api/missions/import", headers=auth(c),
                   files={"file": ("m.json", json.dumps(corridor()), "application/json")})
        assert r.status_code == 201 and r.json()["name"] == "Coastal corridor"
        r = c.post("/api/missions/import", headers=auth(c), files={"file": ("m.json", "{oops", "application/json")})
        assert r.status_code == 422 and r.json()["detail"][0]["field"] == "file"
        assert len(c.get("/api/missions").json()) == 3


def test_run_lifecycle_conflicts_and_records(make_client):
    with make_client(speed=60.0) as c:
        mid = c.post("/api/missions", json={"mission": corridor()}, headers=auth(c)).json()["id"]
        assert c.post("/api/runs", json={"mission_id": "nope"}, headers=auth(c)).status_code == 404
        r = c.post("/api/runs", json={"mission_id": mid, "seed": 3}, headers=auth(c))
        assert r.status_code == 201
        rid = r.json()["id"]
        r = c.post("/api/runs", json={"mission_id": mid}, headers=auth(c))
        assert r.status_code == 409 and rid in r.json()["detail"]
        r = c.post(f"/api/runs/{rid}/recovery-test", json={"duration_s": 5}, headers=auth(c))
        assert r.status_code == 409 and "GUIDE" in r.json()["detail"]
        assert c.post(f"/api/runs/{rid}/recovery-test", json={"duration_s": -1}, headers=auth(c)).status_code == 422
        wait_for(lambda: c.get(f"/api/runs/{rid}").json()["mode"] == "GUIDE")
        r = c.post(f"/api/runs/{rid}/recovery-test", json={"duration_s": 6}, headers=auth(c))
        assert r.status_code == 200
        wait_for(lambda: any(m["mode"] == "RECOVER_USV" for m in c.get(f"/api/runs/{rid}").json()["modes"]))
        assert c.post(f"/api/runs/{rid}/abort").status_code == 401
        assert c.post(f"/api/runs/{rid}/abort", headers=auth(c)).status_code == 200
        run = wait_for(lambda: (lambda j: j if j["status"] != "running" else None)(c.get(f"/api/runs/{rid}").json()))
        assert run["status"] == "aborted" and run["outcome"] == "aborted"
        assert run["modes"][-1]["mode"] == "ABORTED"
        tel = c.get(f"/api/runs/{rid}/telemetry.csv").text.splitlines()
        assert tel[0].startswith("t_s,mode,pod_pitch_deg") and len(tel) > 10
        ts = [float(line.split(",")[0]) for line in tel[1:]]
        assert all(b - a <= 1.0 + 1e-6 for a, b in zip(ts, ts[1:], strict=False))  # >= 1 Hz
        ev = [json.loads(x) for x in c.get(f"/api/runs/{rid}/events.jsonl").text.splitlines()]
        assert any(e["kind"] == "recovery_test" for e in ev)
        # a new run may start now
        assert c.post("/api/runs", json={"mission_id": mid}, headers=auth(c)).status_code == 201


def test_state_stream_rate_and_mode_change(make_client):
    with make_client(speed=30.0) as c:
        mid = c.post("/api/missions", json={"mission": corridor()}, headers=auth(c)).json()["id"]
        with c.websocket_connect("/ws/state") as ws:
            first = json.loads(ws.receive_text())
            assert first["type"] == "state" and first["status"] == "idle"
            c.post("/api/runs", json={"mission_id": mid}, headers=auth(c))
            t0 = time.monotonic()
            msgs = [json.loads(ws.receive_text()) for _ in range(25)]
            dt = time.monotonic() - t0
            assert 1.5 < dt < 5.0  # about 10 Hz
            modes = {m["mode"] for m in msgs if m["mode"]}
            assert len(modes) >= 2, modes  # the mission moves on (speed x30)
            last = msgs[-1]
            assert last["status"] == "running" and {"pitch_deg", "yaw_deg", "hfov_deg"} <= set(last["pod"])


def test_restart_keeps_missions_and_marks_the_active_run_interrupted(tmp_path):
    data = tmp_path / "var"
    with TestClient(create_app(Settings(data_dir=data, speed=5.0, viser_port=0))) as c:
        mid = c.post("/api/missions", json={"mission": corridor()}, headers=auth(c)).json()["id"]
        rid = c.post("/api/runs", json={"mission_id": mid}, headers=auth(c)).json()["id"]
        time.sleep(0.5)
    assert oct((data / "token").stat().st_mode & 0o777) == "0o600"
    assert oct((data / "viewer-token").stat().st_mode & 0o777) == "0o600"
    with TestClient(create_app(Settings(data_dir=data, viser_port=0))) as c:
        assert [m["id"] for m in c.get("/api/missions").json()] == [mid]
        assert c.get(f"/api/runs/{rid}").json()["status"] == "interrupted"


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_sigkill_mid_run_loses_nothing(tmp_path):
    data = tmp_path / "var"
    port = _free_port()
    cmd = [sys.executable, "-m", "auslun_core.cli", "serve", "--port", str(port), "--data-dir", str(data),
           "--speed", "10", "--viser-port", "0"]
    log = open(tmp_path / "serve.log", "w")  # noqa: SIM115
    proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env={**os.environ})
    try:
        base = f"http://127.0.0.1:{port}"
        wait_for(lambda: _ok(base), timeout=30)
        tok = {"Authorization": f"Bearer {(data / 'token').read_text().strip()}"}
        mid = httpx.post(f"{base}/api/missions", json={"mission": corridor()}, headers=tok).json()["id"]
        rid = httpx.post(f"{base}/api/runs", json={"mission_id": mid}, headers=tok).json()["id"]
        time.sleep(2.5)  # ~25 s of mission time
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
        log.close()
    with TestClient(create_app(Settings(data_dir=data, viser_port=0))) as c:
        assert c.get(f"/api/missions/{mid}").json()["mission"]["polygon"] == corridor()["polygon"]
        run = c.get(f"/api/runs/{rid}").json()
        assert run["status"] == "interrupted"
        tel = c.get(f"/api/runs/{rid}/telemetry.csv").text.splitlines()[1:]
        assert len(tel) >= 15  # one row per mission second, up to the kill
        assert float(tel[-1].split(",")[0]) >= 15.0


def _ok(base):
    try:
        return httpx.get(f"{base}/api/health", timeout=1).status_code == 200
    except httpx.HTTPError:
        return False


def test_console_is_served_but_not_the_build_files(make_client):
    with make_client() as c:
        r = c.get("/")
        assert r.status_code == 200 and "<html" in r.text.lower()
        assert c.get("/app.js").status_code == 200
        for path in ("/package.json", "/web.mk", "/node_modules/leaflet/package.json", "/README.md"):
            assert c.get(path).status_code == 404, path


def _png(img):
    import cv2
    ok, buf = cv2.imencode(".png", img)
    assert ok
    return buf.tobytes()


def test_templates_upload_read_replace_delete_and_refusals(make_client):
    import cv2
    import numpy as np

    rng = np.random.default_rng(5)
    img = rng.integers(0, 255, (40, 90, 3), dtype=np.uint8)
    with make_client() as c:
        mid = c.post("/api/missions", json={"mission": corridor()}, headers=auth(c)).json()["id"]
        url = f"/api/missions/{mid}/templates/target"
        files = {"file": ("target.png", _png(img), "image/png")}
        assert c.put(url, files=files).status_code == 401
        r = c.put(url, files=files, headers=auth(c))
        assert r.status_code == 200, r.text
        info = r.json()
        assert (info["identity"], info["width_px"], info["height_px"], info["filename"]) == ("target", 90, 40,
                                                                                              "target.png")
        back = cv2.imdecode(np.frombuffer(c.get(url).content, np.uint8), cv2.IMREAD_COLOR)
        assert np.array_equal(back, img)  # lossless round trip
        # refusals name the field and the reason, and leave the stored template alone
        for payload, reason in ((b"not an image", "decode"), (_png(np.full((40, 40, 3), 128, np.uint8)), "flat"),
                                (_png(img[:8, :8]), "16-2048 px")):
            r = c.put(url, files={"file": ("x.png", payload, "image/png")}, headers=auth(c))
            assert r.status_code == 422 and r.json()["detail"][0]["field"] == "file"
            assert reason in r.json()["detail"][0]["reason"]
        assert c.get(f"/api/missions/{mid}/templates").json()[0]["sha256"] == info["sha256"]
        r = c.put(f"/api/missions/{mid}/templates/somebody", files=files, headers=auth(c))
        assert r.status_code == 422
        assert c.put("/api/missions/nope/templates/target", files=files, headers=auth(c)).status_code == 404
        jpg = cv2.imencode(".jpg", img)[1].tobytes()
        r = c.put(f"/api/missions/{mid}/templates/usv", files={"file": ("usv.jpg", jpg, "image/jpeg")},
                  headers=auth(c))
        assert r.status_code == 200 and c.get(f"/api/missions/{mid}/templates/usv").headers["content-type"] == \
            "image/png"
        assert [t["identity"] for t in c.get(f"/api/missions/{mid}/templates").json()] == ["target", "usv"]
        assert c.delete(f"/api/missions/{mid}/templates/usv", headers=auth(c)).status_code == 204
        assert c.get(f"/api/missions/{mid}/templates/usv").status_code == 404
        assert c.delete(f"/api/missions/{mid}", headers=auth(c)).status_code == 204
        assert c.get(url).status_code == 404
        assert c.app.state.store.list_templates(mid) == []  # deleted with the mission


def test_console_config_is_served_from_the_core(make_client):
    """GET /api/config: the modes in the order of the Mode enum with their colours, the mission
    defaults of the paper's table, the link; open (no token) and in the OpenAPI schema."""
    import math

    from auslun_core import params
    from auslun_core.mission import PodParams, SearchParams
    from auslun_core.supervision import MODE_COLOURS, TERMINAL_MODES, Mode

    with make_client() as c:
        r = c.get("/api/config")
        assert r.status_code == 200
        cfg = r.json()
        assert [m["name"] for m in cfg["modes"]] == [m.value for m in Mode]
        assert {m["name"]: m["colour"] for m in cfg["modes"]} == {m.value: MODE_COLOURS[m] for m in Mode}
        assert {m["name"] for m in cfg["modes"] if m["terminal"]} == {m.value for m in TERMINAL_MODES}
        assert cfg["link"] == "sim" and cfg["link"] == c.get("/api/health").json()["link"]
        assert cfg["confidence_min"] == params.CONFIDENCE_MIN
        d = cfg["defaults"]
        assert [d["uav"][k] for k in "xyz"] == list(params.UAV_POSITION_M)
        assert d["search"] == {
            "yaw_center_deg": 0.0, "yaw_span_deg": params.YAW_SPAN_DEG, "target_length_m": params.TARGET_LENGTH_M,
            "min_width_fraction": params.MIN_WIDTH_FRACTION, "ring_overlap": params.RING_OVERLAP,
            "in_view_time_s": params.IN_VIEW_TIME_S, "pointing_margin_deg": 0.25, "pitch_max_deg": 90.0}
        assert d["pod"] == {"hfov_min_deg": params.HFOV_MIN_DEG, "hfov_max_deg": params.HFOV_MAX_DEG,
                            "aspect_ratio": params.ASPECT_RATIO, "max_rate_deg_s": 20.0, "zoom_full_range_s": 4.0}
        # the defaults are the ones the server applies to a mission that leaves the fields out
        search, pod = SearchParams(), PodParams()
        for key, rad in (("yaw_center_deg", search.yaw_center_rad), ("yaw_span_deg", search.yaw_span_rad),
                         ("pointing_margin_deg", search.pointing_margin_rad), ("pitch_max_deg", search.pitch_max_rad)):
            assert d["search"][key] == pytest.approx(math.degrees(rad), abs=1e-9), key
        assert d["pod"]["hfov_max_deg"] == pytest.approx(math.degrees(pod.zoom.hfov_max_rad), abs=1e-9)
        assert d["pod"]["max_rate_deg_s"] == pytest.approx(math.degrees(pod.max_rate_rad_s), abs=1e-9)
        assert d["pod"]["aspect_ratio"] == pod.aspect_ratio
        assert (search.target_length_m, search.ring_overlap, pod.zoom_full_range_s) == (
            d["search"]["target_length_m"], d["search"]["ring_overlap"], d["pod"]["zoom_full_range_s"])
        schema = c.get("/openapi.json").json()
        assert "/api/config" in schema["paths"] and "ConsoleConfig" in schema["components"]["schemas"]
        assert "security" not in schema["paths"]["/api/config"]["get"]


def test_console_modules_are_served_as_javascript(make_client):
    """The console's ES modules under /js/ go out with a JavaScript type (browsers refuse a
    module of another type); other files of web/ stay hidden."""
    with make_client() as c:
        index = c.get("/").text
        assert '<script type="module" src="app.js">' in index
        for path in ("/app.js", "/js/api.js", "/js/config.js", "/js/runs.js"):
            r = c.get(path)
            assert r.status_code == 200 and r.headers["content-type"].startswith("text/javascript"), path
        assert c.get("/js/no-such-module.js").status_code == 404
        assert c.get("/js/README.md").status_code == 404


def test_the_run_list_carries_seed_mission_and_figures_and_the_token_can_be_checked(make_client):
    with make_client(speed=400.0) as c:
        assert c.get("/api/auth").status_code == 401
        assert c.get("/api/auth", headers={"Authorization": "Bearer wrong"}).status_code == 401
        assert c.get("/api/auth", headers=auth(c)).json() == {"status": "ok", "role": "operator", "via": "bearer",
                                                              "commands": True, "reads_need_token": False}
        mid = c.post("/api/missions", json={"mission": corridor()}, headers=auth(c)).json()["id"]
        rid = c.post("/api/runs", json={"mission_id": mid, "seed": 4}, headers=auth(c)).json()["id"]
        listed = c.get("/api/runs").json()
        assert listed[-1]["seed"] == 4 and listed[-1]["status"] == "running"
        assert listed[-1]["mission_name"] == corridor()["name"] and listed[-1]["time_to_handoff_s"] is None
        run = wait_for(lambda: (lambda j: j if j["status"] != "running" else None)(c.get(f"/api/runs/{rid}").json()),
                       timeout=60.0)
        assert run["status"] == "completed", run["status"]
        row = c.get("/api/runs").json()[-1]
        s = run["summary"]
        assert row["id"] == rid and row["seed"] == 4
        assert row["time_to_handoff_s"] == pytest.approx(s["time_to_handoff_s"])
        assert row["target_error_m"] == pytest.approx(s["target_error_m"])
        assert row["recoveries"] == len(s["recoveries"])
        assert row["recoveries_succeeded"] == sum(1 for r in s["recoveries"] if r["success"])
        assert row["mission_time_s"] == pytest.approx(s["sim_time_s"])


def test_the_state_says_how_old_each_estimate_is_and_the_uav_attitude(make_client):
    with make_client(speed=60.0) as c:
        mid = c.post("/api/missions", json={"mission": corridor()}, headers=auth(c)).json()["id"]
        c.post("/api/runs", json={"mission_id": mid, "seed": 3}, headers=auth(c))
        st = wait_for(lambda: (lambda j: j if j.get("usv") and j.get("target") else None)(c.get("/api/state").json()))
        att = st["uav_attitude"]
        assert set(att) == {"roll_deg", "pitch_deg", "yaw_deg"} and abs(att["roll_deg"]) < 5.0
        for track in ("target", "usv"):
            e = st[track]
            assert e["measured_t_s"] is not None and e["measured_t_s"] <= st["t_s"] + 1e-9
            assert e["age_s"] == pytest.approx(st["t_s"] - e["measured_t_s"])
        # the target is predicted while the pod is on the USV: its age grows between its fixes
        ages = []
        for _ in range(40):
            j = c.get("/api/state").json()
            if j.get("target") and j["status"] == "running":
                ages.append(j["target"]["age_s"])
            time.sleep(0.05)
        assert max(ages) > 0.5, ages


def test_modes_come_with_plain_words(make_client):
    with make_client() as c:
        modes = {m["name"]: m for m in c.get("/api/config").json()["modes"]}
        assert modes["ACQUIRE_USV"]["label"] == "Finding the USV"
        assert all(m["label"] and m["description"] and "_" not in m["label"] for m in modes.values())

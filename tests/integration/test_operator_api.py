"""The operator's camera-view actions over HTTP (token, conflicts, validation): designation on a
/ws/video frame, manual pod control and resume, with FastAPI's test client on the simulator."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from support import wait_for as _wait_for

from gcs_server.app import create_app
from gcs_server.camera_feed import unpack
from gcs_server.settings import Settings

CASES = Path(__file__).resolve().parents[2] / "auslun_core" / "cases"


def wait_for(pred, timeout=20.0):
    return _wait_for(pred, timeout, 0.05)


@pytest.fixture
def client(tmp_path):
    app = create_app(Settings(data_dir=tmp_path / "var", speed=4.0, port=8000, viser_port=0, scene=False))
    with TestClient(app) as c:
        yield c


def auth(c):
    return {"Authorization": f"Bearer {c.app.state.token}"}


def start(c) -> str:
    mission = json.loads((CASES / "corridor.json").read_text())
    mid = c.post("/api/missions", json={"mission": mission}, headers=auth(c)).json()["id"]
    r = c.post("/api/runs", json={"mission_id": mid, "seed": 3}, headers=auth(c))
    assert r.status_code == 201
    return r.json()["id"]


def state(c, rid):
    return c.get(f"/api/runs/{rid}").json()["snapshot"]


def test_token_conflicts_and_validation(client):
    c = client
    for path, body in (("designate", {"frame_id": 1, "identity": "target",
                                      "box": {"u": 0, "v": 0, "width": 0.1, "height": 0.1}}),
                       ("pod", {"yaw_rate_deg_s": 5}), ("resume", {})):
        assert c.post(f"/api/runs/x/{path}", json=body).status_code == 401, path
        assert c.post(f"/api/runs/x/{path}", json=body, headers={"Authorization": "Bearer wrong"}).status_code == 401
        assert c.post(f"/api/runs/nope/{path}", json=body, headers=auth(c)).status_code in (404, 409), path
    rid = start(c)
    wait_for(lambda: state(c, rid)["mode"] == "SEARCH")
    r = c.post(f"/api/runs/{rid}/resume", json={}, headers=auth(c))
    assert r.status_code == 409 and "MANUAL" in r.json()["detail"]
    box = {"u": 0.0, "v": 0.0, "width": 0.1, "height": 0.1}
    r = c.post(f"/api/runs/{rid}/designate", json={"frame_id": 99999, "identity": "target", "box": box},
               headers=auth(c))
    assert r.status_code == 409 and "unknown or too old" in r.json()["detail"]
    r = c.post(f"/api/runs/{rid}/designate", headers=auth(c),
               json={"frame_id": 1, "identity": "target", "box": {**box, "width": 0}})
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "box.width"
    r = c.post(f"/api/runs/{rid}/designate", headers=auth(c),
               json={"frame_id": 1, "identity": "whale", "box": box})
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "identity"
    with c.websocket_connect("/ws/video") as ws:
        ws.receive()  # status
        header, _ = unpack(ws.receive()["bytes"])
        ws.send_text("ack")
    r = c.post(f"/api/runs/{rid}/designate", headers=auth(c),
               json={"frame_id": header["frame_id"], "identity": "target", "box": box, "reason": "look there"})
    assert r.status_code == 200, r.text
    assert r.json()["t_s"] == header["t_s"]
    assert "template_px" not in r.json()  # the simulator's detector takes no template from the frame
    # manual pod control, then resume
    yaw0 = state(c, rid)["pod"]["yaw_deg"]
    r = c.post(f"/api/runs/{rid}/pod", json={"yaw_rate_deg_s": 50, "reason": "pan"}, headers=auth(c))
    assert r.status_code == 200
    wait_for(lambda: state(c, rid)["mode"] == "MANUAL")
    assert c.post(f"/api/runs/{rid}/pod", json={"yaw_deg": yaw0 + 30}, headers=auth(c)).status_code == 200
    wait_for(lambda: abs(state(c, rid)["pod"]["yaw_deg"] - (yaw0 + 30)) < 1.0)
    assert c.post(f"/api/runs/{rid}/pod", json={"hfov_deg": 0}, headers=auth(c)).status_code == 422
    assert c.post(f"/api/runs/{rid}/resume", json={"reason": "back"}, headers=auth(c)).status_code == 200
    wait_for(lambda: state(c, rid)["mode"] != "MANUAL")
    events = [json.loads(line) for line in c.get(f"/api/runs/{rid}/events.jsonl").text.splitlines()]
    assert any(e["kind"] == "designation" and "look there" in e["reason"] for e in events)
    assert any(e["kind"] == "mode" and "takes the pod" in e["reason"] for e in events)
    assert any(e["kind"] == "mode" and "gives the pod back" in e["reason"] for e in events)
    assert c.post(f"/api/runs/{rid}/abort", headers=auth(c)).status_code == 200
    wait_for(lambda: c.get(f"/api/runs/{rid}").json()["status"] == "aborted")
    assert c.post(f"/api/runs/{rid}/pod", json={"yaw_rate_deg_s": 5}, headers=auth(c)).status_code == 409
    assert c.post(f"/api/runs/{rid}/resume", json={}, headers=auth(c)).status_code == 409

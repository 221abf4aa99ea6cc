"""The replay record of a run: ``GET /api/runs/{id}/record`` (states at RECORD_RATE_HZ of
mission time, events, modes; 404), and its bound (thinned to half, rate halved)."""

import json
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from support import wait_for

from gcs_server import runtime as runtime_mod
from gcs_server.app import create_app
from gcs_server.settings import Settings
from gcs_server.store import Store

CASES = Path(__file__).resolve().parents[2] / "auslun_core" / "cases"


@pytest.fixture
def client(tmp_path):
    app = create_app(Settings(data_dir=tmp_path / "var", speed=80.0, port=8000, viser_port=0, scene=False))
    with TestClient(app) as c:
        yield c


def _auth(c):
    return {"Authorization": f"Bearer {c.app.state.token}"}


def test_record_of_a_run_has_its_states_at_the_record_rate_its_events_and_modes(client):
    c = client
    mission = json.loads((CASES / "corridor.json").read_text())
    mid = c.post("/api/missions", json={"mission": mission}, headers=_auth(c)).json()["id"]
    rid = c.post("/api/runs", json={"mission_id": mid, "seed": 4}, headers=_auth(c)).json()["id"]
    wait_for(lambda: (c.get("/api/state").json().get("t_s") or 0) > 40, 30, 0.05)
    assert c.post(f"/api/runs/{rid}/abort", headers=_auth(c)).status_code == 200
    wait_for(lambda: c.get(f"/api/runs/{rid}").json()["status"] != "running", 30, 0.05)
    c.app.state.runtime.writer.submit(lambda: None)
    rec = wait_for(lambda: (lambda j: j if j["states"] and j["states"][-1].get("mode") == "ABORTED" else None)(
        c.get(f"/api/runs/{rid}/record").json()), 10, 0.05)
    assert rec["run_id"] == rid and rec["status"] == "aborted" and rec["mission_id"] == mid
    ts = [s["t_s"] for s in rec["states"]]
    assert ts == sorted(ts) and ts[0] < 0.5 and rec["duration_s"] == ts[-1] > 40
    period = 1.0 / runtime_mod.RECORD_RATE_HZ
    gaps = [b - a for a, b in zip(ts[:-2], ts[1:-1], strict=True)]  # the last one is the final state
    assert min(gaps) >= period - 0.15 and max(gaps) <= period + 0.15, (min(gaps), max(gaps))
    assert abs(rec["rate_hz"] - runtime_mod.RECORD_RATE_HZ) < 0.5
    mid_state = rec["states"][len(ts) // 2]
    assert {"t_s", "mode", "pod", "uav", "scan", "truth"} <= set(mid_state)
    assert "events" not in mid_state and "wall_time" not in mid_state
    for key in ("target", "usv"):
        if key in mid_state:
            assert len(mid_state[key]["ellipse_m"]) == 2 and "cov_xy_m2" not in mid_state[key]
    events = [json.loads(line) for line in c.get(f"/api/runs/{rid}/events.jsonl").text.splitlines()]
    assert rec["events"] == events and rec["modes"][-1]["mode"] == "ABORTED"
    # a state is a few hundred bytes: a 600 s run is well under a megabyte
    assert len(json.dumps(rec["states"])) / len(ts) < 1200
    # the telemetry CSV is unchanged (one row per mission second)
    assert c.get(f"/api/runs/{rid}/telemetry.csv").text.splitlines()[0].startswith("t_s,mode,")
    assert c.get("/api/runs/nope/record").status_code == 404


class _Now:
    """A writer that writes at once (the recorder's bound on a store, without a thread)."""

    def submit(self, fn, *args):
        fn(*args)


def test_the_record_is_bounded_thinned_to_half_and_its_rate_halved(tmp_path, monkeypatch):
    monkeypatch.setattr(runtime_mod, "RECORD_MAX_STATES", 100)
    store = Store(tmp_path)
    try:
        rid = store.create_run("m", 1, None)
        rec = runtime_mod._Recorder(_Now(), store, rid)
        dt = 0.05
        for i in range(int(600 / dt) + 1):
            rec.offer({"t_s": i * dt, "mode": "SCAN", "uav": {"x_m": 1.23456, "y_m": 0.0, "z_m": 40.0}})
        n = store.state_count(rid)
        assert 50 <= n <= 100
        ts = [s["t_s"] for s in store.states(rid)]
        assert ts[0] == 0.0 and ts[-1] > 590
        gaps = [b - a for a, b in zip(ts[:-1], ts[1:], strict=True)]
        assert max(gaps) <= 2.01 * min(gaps)  # thinned evenly: one rate over the whole run
        assert store.states(rid)[1]["uav"]["x_m"] == 1.235
    finally:
        store.close()

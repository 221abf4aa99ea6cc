"""The one live-state message: the core's RunState (SI units, radians) becomes the API's
StateMessage (degrees) in one place, the same message the stream, GET /api/state and a run's
snapshot carry, and it is in the OpenAPI schema."""

import json
import math
import time
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from auslun_core.sim.runner import Simulator
from auslun_core.sim.scenario import load_scenario
from auslun_core.supervision.modes import Mode
from gcs_server.app import create_app
from gcs_server.schemas import StateMessage
from gcs_server.settings import Settings

CASES = Path(__file__).resolve().parents[2] / "auslun_core" / "cases"


def _guided_sim() -> Simulator:
    sim = Simulator(load_scenario("corridor"), 1)
    while sim.run.supervisor.mode is not Mode.GUIDE and not sim.done:
        sim.tick()
    for _ in range(50):  # 5 s of guidance: the USV track is up and a navigation command sent
        sim.tick()
    return sim


def test_run_state_to_message_converts_radians_to_degrees_only_at_the_edge() -> None:
    sim = _guided_sim()
    st = sim.run.state()
    for _ in range(20):  # a frame between the fusions of the target's bearings seen in passing
        if st.target is not None and st.target.predicted:
            break
        sim.tick()
        st = sim.run.state()
    assert st.pod is not None and st.target is not None and st.usv is not None and st.navigation is not None
    msg = StateMessage.of_run(st, status="running", run_id="r1", wall_time=1.0,
                              events=[{"t_s": 1.0, "kind": "mode", "reason": "x"}])
    assert msg.pod is not None and msg.target is not None and msg.navigation is not None and msg.truth is not None
    assert msg.pod.yaw_deg == pytest.approx(math.degrees(st.pod.yaw_rad))
    assert msg.pod.hfov_deg == pytest.approx(math.degrees(st.pod.hfov_rad))
    assert msg.navigation.heading_deg == pytest.approx(math.degrees(st.navigation.heading_rad))
    assert msg.target.ellipse_angle_deg == pytest.approx(math.degrees(st.target.ellipse_angle_rad))
    assert (msg.target.x_m, msg.target.y_m) == st.target.position_m[:2]
    assert msg.mode is Mode.GUIDE and msg.link is None  # the simulator is no real link
    # the distance between the estimates and the truth are the core's
    tx, ty = st.target.position_m[:2]
    ux, uy = st.usv.position_m[:2]
    assert msg.usv_target_distance_m == pytest.approx(math.hypot(tx - ux, ty - uy))
    assert msg.truth.target_xy_m == list(st.truth.target_xy_m)  # type: ignore[union-attr]
    # in GUIDE the target is out of view: predicted, and the USV aims at the intercept point
    assert msg.target.predicted and not msg.usv.predicted  # type: ignore[union-attr]
    # its last measurement is older than the frame; the USV's is this frame's
    assert msg.target.age_s is not None and msg.target.age_s > 0
    assert msg.usv.age_s == pytest.approx(0.0)  # type: ignore[union-attr]
    assert st.navigation.intercept_xy_m is not None and msg.navigation.intercept_xy_m == list(
        st.navigation.intercept_xy_m)
    assert msg.navigation.time_to_go_s is not None and msg.navigation.time_to_go_s > 0
    assert msg.navigation.intercept_sigma_m is not None and msg.navigation.intercept_sigma_m >= msg.target.sigma_xy_m
    # JSON-ready: the dict the runtime keeps round-trips through json and back into the model
    again = StateMessage.model_validate(json.loads(json.dumps(msg.model_dump())))
    assert again == msg


def test_message_rejects_what_the_console_could_not_show() -> None:
    with pytest.raises(ValueError, match="plan_progress"):
        StateMessage(status="running", wall_time=0.0, plan_progress=1.5)
    with pytest.raises(ValueError, match="status"):
        StateMessage(status="flying", wall_time=0.0)  # type: ignore[arg-type]


def test_get_state_idle_then_running_and_in_openapi(tmp_path) -> None:
    app = create_app(Settings(data_dir=tmp_path / "var", speed=50.0, port=8000, viser_port=0))
    with TestClient(app) as c:
        idle = c.get("/api/state").json()
        assert idle["status"] == "idle" and idle["run_id"] is None and idle["mode"] is None
        schema = c.get("/openapi.json").json()
        assert "StateMessage" in schema["components"]["schemas"]
        props = schema["components"]["schemas"]["StateMessage"]["properties"]
        assert {"pod", "target", "usv", "navigation", "truth", "link", "events"} <= set(props)
        hdr = {"Authorization": f"Bearer {app.state.token}"}
        mid = c.post("/api/missions", json={"mission": json.loads((CASES / "corridor.json").read_text())},
                     headers=hdr).json()["id"]
        rid = c.post("/api/runs", json={"mission_id": mid, "seed": 3}, headers=hdr).json()["id"]
        t0 = time.monotonic()
        st = c.get("/api/state").json()
        while st["mode"] in (None, "IDLE") and time.monotonic() - t0 < 20:
            time.sleep(0.05)
            st = c.get("/api/state").json()
        assert st["run_id"] == rid and st["status"] == "running" and st["mode"] in {m.value for m in Mode}
        assert 0.0 < st["pod"]["hfov_deg"] <= 63.49 + 1e-9 and st["truth"] is not None
        StateMessage.model_validate(st)
        run = c.get(f"/api/runs/{rid}").json()
        assert run["snapshot"] is None or run["snapshot"]["run_id"] == rid
        c.post(f"/api/runs/{rid}/abort", headers=hdr)


def test_broadcaster_stops_when_cancelled_as_a_state_arrives() -> None:
    """The server's shutdown once hung: Python 3.11's ``asyncio.wait_for`` swallows a
    cancellation that comes just as the awaited event is set, and the broadcaster ran on."""
    import asyncio

    from gcs_server.api.ws import Broadcaster

    async def main() -> bool:
        b = Broadcaster(lambda: {"t": 0}, rate_hz=10.0)
        b.start()
        await asyncio.sleep(0.05)
        b.notify()  # the event set, and the cancellation in the same loop iteration
        stop = asyncio.get_running_loop().create_task(b.stop())
        done, _ = await asyncio.wait({stop}, timeout=0.5)
        if not done:  # pragma: no cover - the bug: leave nothing running
            assert b._task is not None
            b._task.cancel()
            await asyncio.wait({stop}, timeout=2.0)
        return bool(done) and b._task is not None and b._task.done()

    assert asyncio.run(main())

"""A second GCS (QGroundControl's 255/190) on the same vehicle: every attempt on our pod is a
notice within a second, the ones that change it are a pod fault until our command holds again,
and the operator takes the gimbal back.  The vehicle is the simulated one on loopback; its
answers to the other GCS reach our link as they do behind a router."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np
from fastapi.testclient import TestClient
from support import until
from support_mavlink import STILL, connected, sim_world
from support_mavproxy import mavproxy_router

from auslun_core.drivers.mavlink import mavlink
from auslun_core.drivers.vehicle_sim.stack import VehicleStack
from auslun_core.observation import PodCommand
from auslun_core.sim.scenario import load_scenario
from auslun_core.sim.world import WorldParams
from gcs_server.app import create_app
from gcs_server.settings import Settings

DEG = math.pi / 180
CASES = Path(__file__).resolve().parents[2] / "auslun_core" / "cases"


class _Notices:
    """The pod's notices as they come; :meth:`wait` takes the first contest about ``what``."""

    def __init__(self, pod: Any) -> None:
        self.pod = pod
        self.seen: list[dict[str, Any]] = []

    def wait(self, what: str, since: float, timeout_s: float = 1.0) -> tuple[dict[str, Any] | None, float]:
        """(the notice, wall seconds from ``since``) within ``timeout_s`` of ``since``."""
        while True:
            self.seen += self.pod.take_notices()
            hit = next((n for n in self.seen if n["what"] == what and n["contest"]), None)
            if hit is not None:
                self.seen.remove(hit)
                return hit, time.monotonic() - since
            if time.monotonic() - since > timeout_s:
                return None, timeout_s
            time.sleep(0.01)


def test_every_attempt_of_a_second_gcs_is_noticed_within_a_second_and_the_gimbal_is_taken_back() -> None:
    from pymavlink import mavutil  # after our link module chose MAVLink 2 and the dialect

    world = sim_world(params=WorldParams(**STILL))
    with connected(world, speed=5.0) as (link, vehicle, d):
        pod: Any = d.pod
        cmd = PodCommand(-5 * DEG, 30 * DEG, 48 * DEG, 60 * DEG)
        pod.command(cmd)
        assert until(lambda: pod.zoom.settled and pod.feedback()[1].settled, 10.0), pod.feedback()
        time.sleep(0.3)
        pod.take_notices()
        notices = _Notices(pod)
        assert pod.fault is None and pod.status()["control"] == "ours"
        other = mavutil.mavlink_connection(f"udpout:127.0.0.1:{vehicle.local_port}", source_system=255,
                                           source_component=190, dialect="ardupilotmega")
        try:
            # 1. a zoom: accepted by the camera (no arbitration for zoom), noticed, re-commanded by us
            t0 = time.monotonic()
            other.mav.command_long_send(1, 100, mavlink.MAV_CMD_SET_CAMERA_ZOOM, 0,
                                        mavlink.ZOOM_TYPE_HORIZONTAL_FOV, 58.5, 0, 0, 0, 0, 0)
            ack, dt_ack = notices.wait("command", t0)
            assert ack is not None and ack["by"] == "255/190" and ack["result"] == "ACCEPTED", ack
            zoomed, dt_zoom = notices.wait("zoom", t0)  # caught on its way there
            assert zoomed is not None and "from our 48.0 deg" in zoomed["reason"], pod.status()
            assert until(lambda: pod.fault is None and pod.zoom.settled, 10.0), pod.status()
            assert abs(pod.feedback()[1].hfov_rad - cmd.hfov_rad) < 0.5 * DEG  # ours again
            # 2. pitch/yaw by command: the gimbal manager denies it (we hold primary control); noticed
            t0 = time.monotonic()
            other.mav.command_long_send(1, 1, mavlink.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, 0,
                                        -1.2, 30.0, math.nan, math.nan, 0, 0, 0)
            denied, dt_denied = notices.wait("command", t0)
            assert denied is not None and denied["result"] == "DENIED"
            assert denied["command"] == "MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW" and pod.fault is None
            # 3. pitch/yaw by message: ignored by the manager, invisible to us, and nothing moves
            for _ in range(5):
                other.mav.gimbal_manager_set_pitchyaw_send(1, 1, 0, 0, -1.2 * DEG, 0.0, math.nan, math.nan)
            time.sleep(0.5)
            assert abs(pod.feedback()[1].pitch_rad - cmd.pitch_rad) < 0.5 * DEG and pod.fault is None
            # 4. it takes the gimbal: a fault naming it, until the operator takes it back
            t0 = time.monotonic()
            other.mav.command_long_send(1, 1, mavlink.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE, 0, -2, -2, -1, -1, 0, 0, 0)
            taken, dt_taken = notices.wait("control", t0)
            assert taken is not None and pod.fault == "gimbal control taken by 255/190"
            assert pod.status()["control"] == "taken" and pod.status()["taken_by"] == "255/190"
            assert pod.take_control()
            assert until(lambda: pod.fault is None and vehicle.primary_control == (link.sysid, link.compid), 5.0)
            assert not pod.take_control()  # ours already: nothing to send
            assert max(dt_ack, dt_zoom, dt_denied, dt_taken) < 1.0
            assert pod.status()["contests"] >= 4
        finally:
            other.close()


# --------------------------------------------------------------------------- through the server
def _events(c: Any, rid: str) -> list[dict[str, Any]]:
    return [json.loads(line) for line in c.get(f"/api/runs/{rid}/events.jsonl").text.splitlines()]


def _event_within(c: Any, rid: str, pred: Any, since: float, timeout_s: float = 1.0) -> tuple[dict[str, Any], float]:
    """The first run event matching ``pred`` that appears within ``timeout_s`` (wall) of ``since``."""
    known = len(_events(c, rid))
    while True:
        new = _events(c, rid)
        hit = next((e for e in new[known - 1 if known else 0:] if pred(e)), None)
        if hit is not None:
            return hit, time.monotonic() - since
        if time.monotonic() - since > timeout_s:
            raise AssertionError(f"no such event within {timeout_s} s: the last ones {new[-5:]}")
        time.sleep(0.02)


def test_a_second_gcs_behind_mavproxy_is_an_event_within_a_second_and_the_run_still_hands_off(
        tmp_path: Path) -> None:
    """The field set-up: the vehicle, MAVProxy routing it to two GCSs, the server on one and a
    second GCS (QGroundControl's 255/190, a pymavlink peer) on the other.  Its zoom, its denied
    pitch/yaw and its take-over of the gimbal are each a ``pod_contest`` event within 1 s; the
    take-over holds the mission (``pod_fault``) until the operator takes the gimbal back from the
    console's endpoint; the run then reaches HANDOFF."""
    from pymavlink import mavutil  # after our link module chose MAVLink 2 and the dialect

    scenario = load_scenario("corridor", rng=np.random.default_rng([3, 1]))
    with mavproxy_router(tmp_path, n_outputs=2) as router, VehicleStack(scenario, 3) as stack:
        settings = Settings(data_dir=tmp_path / "var", link="mavlink", mavlink=router.gcs_device(0), viser_port=0,
                            scene=False)
        with TestClient(create_app(settings)) as c:
            _second_gcs_run(c, stack, router, mavutil)


def _second_gcs_run(c: Any, stack: VehicleStack, router: Any, mavutil: Any) -> None:
    hdr = {"Authorization": f"Bearer {c.app.state.token}"}
    assert c.post("/api/vehicle/pod/take-control").status_code == 401  # a control endpoint
    vehicle = stack.connect(router.vehicle_device, speed=5.0)
    stack.start()
    mission = json.loads((CASES / "corridor.json").read_text())
    mid = c.post("/api/missions", json={"mission": mission}, headers=hdr).json()["id"]
    assert until(lambda: c.get("/api/health").json()["vehicle"]["ready"], 30.0)
    assert c.get("/api/vehicle/pod").json()["control"] == "ours"
    rid = c.post("/api/runs", json={"mission_id": mid}, headers=hdr).json()["id"]
    other = mavutil.mavlink_connection(router.gcs_device(1), source_system=255, source_component=190,
                                       dialect="ardupilotmega")
    try:
        assert other.wait_heartbeat(timeout=10) is not None  # through the router: it knows where to send
        assert until(lambda: len(_events(c, rid)) >= 1, 10.0)
        time.sleep(1.0)
        lat = []
        t0 = time.monotonic()
        other.mav.command_long_send(1, 100, mavlink.MAV_CMD_SET_CAMERA_ZOOM, 0,
                                    mavlink.ZOOM_TYPE_HORIZONTAL_FOV, 60.0, 0, 0, 0, 0, 0)
        ev, dt = _event_within(c, rid, lambda e: e["kind"] == "pod_contest" and e.get("command")
                               == "MAV_CMD_SET_CAMERA_ZOOM", t0)
        assert ev["by"] == "255/190" and ev["result"] == "ACCEPTED"
        lat.append(dt)
        t0 = time.monotonic()
        other.mav.command_long_send(1, 1, mavlink.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, 0,
                                    -1.2, 30.0, math.nan, math.nan, 0, 0, 0)
        ev, dt = _event_within(c, rid, lambda e: e["kind"] == "pod_contest" and e.get("result") == "DENIED", t0)
        lat.append(dt)
        t0 = time.monotonic()
        other.mav.command_long_send(1, 1, mavlink.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE, 0, -2, -2, -1, -1, 0, 0, 0)
        _, dt = _event_within(c, rid, lambda e: e["kind"] == "pod_contest" and e["what"] == "control", t0)
        lat.append(dt)
        held, dt = _event_within(c, rid, lambda e: e["kind"] == "pod_fault" and "255/190" in e["reason"], t0)
        lat.append(dt)
        assert "held" in held["reason"]
        assert until(lambda: (c.get("/api/state").json().get("link") or {}).get("pod_fault") is not None, 2.0)
        time.sleep(1.0)  # the mission holds: the run goes on, nothing moves the USV
        assert c.get(f"/api/runs/{rid}").json()["status"] == "running"
        r = c.post("/api/vehicle/pod/take-control", headers=hdr)
        assert r.status_code == 200 and r.json()["sent"] is True
        _event_within(c, rid, lambda e: e["kind"] == "pod_fault" and "ours again" in e["reason"],
                      time.monotonic(), 5.0)
        assert vehicle.commands.primary_control == (250, 190)
        assert max(lat) < 1.0, lat
        run = None
        deadline = time.monotonic() + 240.0
        while time.monotonic() < deadline:
            run = c.get(f"/api/runs/{rid}").json()
            if run["status"] != "running":
                break
            time.sleep(0.5)
        assert run is not None and run["outcome"] == "handoff", run
    finally:
        other.close()


def test_the_pod_endpoints_say_why_on_the_embedded_simulator(tmp_path: Path) -> None:
    with TestClient(create_app(Settings(data_dir=tmp_path / "var", viser_port=0, scene=False))) as c:
        hdr = {"Authorization": f"Bearer {c.app.state.token}"}
        r = c.get("/api/vehicle/pod")
        assert r.status_code == 409 and "embedded simulator" in r.json()["detail"]
        assert c.post("/api/vehicle/pod/take-control", headers=hdr).status_code == 409
        assert c.post("/api/vehicle/pod/take-control").status_code == 401
        assert c.get("/api/health").json()["vehicle"] is None

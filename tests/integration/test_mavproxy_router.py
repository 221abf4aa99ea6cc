"""Interop with MAVProxy as a router (issue 14): ``auslun sim-vehicle`` -> MAVProxy (a subprocess,
``--non-interactive --daemon``, no console or map module) -> the server (``auslun serve``'s app,
``link="mavlink"``), everything on 127.0.0.1.

* the router helper of ``tests/support_mavproxy.py``: it routes to every output, says why when
  MAVProxy fails, and always stops it;
* a whole served mission through the router reaches HANDOFF at x5, and so does the same mission
  (scenario, seed, started as soon as the vehicle is ready) flown direct; the routed mission time
  to handoff is within 10 % of the direct one (from the first target detection on, and for the
  whole mission when both searches found the target at the same time: see SCENARIO), and the
  router loses almost no MAVLink message;
* MAVProxy's telemetry log decodes with pymavlink and holds our GCS's heartbeats with our own
  address (250/190) next to the vehicle's.

Without MAVProxy (``make mavproxy-deps``, which ``make test`` runs) every test here is skipped
with a loud reason.  The x1 routed mission is not flown here (two missions of 85-105 s of wall
time): it is ``auslun bench link --router mavproxy --speed 1``.
"""

from __future__ import annotations

import json
import logging
import os
import socket
import time
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient
from support import wait_for as _wait
from support_mavproxy import RouterError, mavproxy_router, read_tlog, requires_mavproxy, sim_vehicle

from auslun_core.drivers.mavlink import GCS_COMPID, GCS_SYSID, MessageCounter, mavlink, mavutil
from auslun_core.drivers.vehicle_sim import UAV_SYSID, USV_SYSID
from auslun_core.drivers.vehicle_sim.mavproxy import PROBE_SYSID
from gcs_server.app import create_app
from gcs_server.settings import Settings

pytestmark = requires_mavproxy

CASES = Path(__file__).resolve().parents[2] / "auslun_core" / "cases"
SPEED = 5.0
#: the corridor with the target 450 m out, no other vessel, a quick USV: 83-103 s to handoff.
#: On a real link the search is a coin toss that the router does not decide: the pod's first slew
#: sees the target in passing (found at 0.7 s, 83 s to handoff) or the scan finds it (23 s, 103
#: s), direct alike (1 run in 4 went the first way); from the first detection on, the mission
#: takes 80-82 s either way.  So the 10 % goal is checked on the whole mission when both
#: missions found the target at the same time, and on the time from the first detection to
#: handoff always.
SCENARIO = Path(__file__).resolve().parent / "data" / "router_corridor.json"
#: the same search, within this (mission s)
SAME_SEARCH_S = 2.0
SEED = 3
#: both missions start as soon as the vehicle is ready, before its clock passes this (s): the
#: same world at the start.
START_BEFORE_S = 3.0


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


# ------------------------------------------------------------------ the helper
def test_router_routes_to_every_output_and_is_stopped(tmp_path: Path) -> None:
    os.environ["MAVLINK20"] = "1"
    with mavproxy_router(tmp_path, n_outputs=2) as r:
        assert len(set(r.gcs_ports)) == 2 and r.vehicle_port not in r.gcs_ports
        gcs = [mavutil.mavlink_connection(r.gcs_device(i), source_system=200 + i, source_component=190)
               for i in range(2)]
        veh = mavutil.mavlink_connection(r.vehicle_device, source_system=UAV_SYSID, source_component=1)
        try:
            heard = [False, False]
            acked = False
            deadline = time.monotonic() + 10.0
            while not (all(heard) and acked) and time.monotonic() < deadline:
                veh.mav.heartbeat_send(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_GENERIC, 0, 0, 4)
                for i, g in enumerate(gcs):
                    m = g.recv_match(type="HEARTBEAT", blocking=True, timeout=0.1)
                    heard[i] = heard[i] or (m is not None and m.get_srcSystem() == UAV_SYSID)
                if heard[1]:  # the second GCS has a peer now: its message goes to the vehicle
                    gcs[1].mav.command_long_send(UAV_SYSID, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0, 0, 0, 0, 0, 0, 0,
                                                 0)
                    m = veh.recv_match(type="COMMAND_LONG", blocking=True, timeout=0.1)
                    acked = acked or (m is not None and m.get_srcSystem() == 201)
            assert heard == [True, True], "the vehicle's heartbeat did not reach every output"
            assert acked, "the second GCS's command did not reach the vehicle"
        finally:
            for c in (*gcs, veh):
                c.close()
        cpu = r.cpu_s()
        assert cpu is not None and cpu > 0
        pid = r.pid
    with pytest.raises(ProcessLookupError):  # stopped and reaped
        os.kill(pid, 0)
    assert "Unloading module" in r.output()  # SIGTERM: MAVProxy's clean shutdown


def test_router_failure_carries_mavproxy_output(tmp_path: Path) -> None:
    with pytest.raises(RouterError, match=r"(?s)exited with code .*no such option"):
        with mavproxy_router(tmp_path / "bad", extra_args=("--no-such-option",), ready_timeout_s=20.0):
            pass  # pragma: no cover - MAVProxy refuses the option
    with pytest.raises(AssertionError) as info:
        with mavproxy_router(tmp_path / "ok"):
            raise AssertionError("a failure inside the block")
    assert any("MAVProxy's output" in n and "Log Directory" in n for n in info.value.__notes__)


# ------------------------------------------------------------------ whole missions
def _served_mission(tmp: Path, gcs_device: str, vehicle_port: int) -> dict[str, Any]:
    """One served mission (SCENARIO, SEED, vehicle at x5) on ``gcs_device`` with a sim-vehicle
    sending to ``vehicle_port``, started as soon as the vehicle is ready: the run's record, its
    mission time to handoff, the MAVLink count from the vehicle, wall times."""
    settings = Settings(data_dir=tmp / "var", link="mavlink", mavlink=gcs_device, viser_port=0, scene=False)
    with TestClient(create_app(settings)) as c:
        hdr = {"Authorization": f"Bearer {c.app.state.token}"}
        link = c.app.state.vehicle.link
        counter = MessageCounter({UAV_SYSID, USV_SYSID})
        link.add_handler(counter)
        mission = json.loads((CASES / "corridor.json").read_text())
        mid = c.post("/api/missions", json={"mission": mission}, headers=hdr).json()["id"]
        wall0 = time.monotonic()
        with sim_vehicle(vehicle_port, scenario=str(SCENARIO), seed=SEED, speed=SPEED, duration_s=120.0) as proc:
            _wait(lambda: c.get("/api/health").json()["vehicle"]["ready"], 30.0, 0.02, what="vehicle ready")
            r = c.post("/api/runs", json={"mission_id": mid}, headers=hdr)
            assert r.status_code == 201, r.text
            rid = r.json()["id"]
            run_wall0 = time.monotonic()
            run = _wait(lambda: (lambda j: j if j["status"] != "running" else None)(c.get(f"/api/runs/{rid}").json()),
                        100.0, 0.5, what="end of the run")
            run_wall = time.monotonic() - run_wall0
        assert run["outcome"] == "handoff", (run["modes"], proc.stderr_text[-2000:])  # type: ignore[attr-defined]
    modes = run["modes"]
    start_t = modes[0]["t"]  # the run's first step: IDLE -> SEARCH on the operator's start
    found_t = next(m["t"] for m in modes if m["mode"] == "TRACK_TARGET")
    handoff_t = next(m["t"] for m in modes if m["mode"] == "HANDOFF")
    assert run["summary"]["time_to_handoff_s"] == pytest.approx(handoff_t)  # the record's, on the vehicle clock
    return {"run": run, "start_t": start_t, "mission_s": handoff_t - start_t, "found_s": found_t - start_t,
            "after_found_s": handoff_t - found_t, "messages": counter.as_dict(), "run_wall_s": run_wall,
            "wall_s": time.monotonic() - wall0}


@pytest.mark.slow
def test_served_mission_through_mavproxy_reaches_handoff_as_fast_as_direct(
        tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    port = _free_udp_port()
    direct = _served_mission(tmp_path / "direct", f"udpin:127.0.0.1:{port}", port)
    with mavproxy_router(tmp_path, n_outputs=1) as r:
        routed = _served_mission(tmp_path / "routed", r.gcs_device(0), r.vehicle_port)
        router_cpu_s = r.cpu_s()
    report: dict[str, Any] = {k: {"mission_s": v["mission_s"], "found_s": v["found_s"],
                                  "after_found_s": v["after_found_s"], "start_t": v["start_t"],
                                  "run_wall_s": v["run_wall_s"], "messages": v["messages"],
                                  "modes": [(m["mode"], round(m["t"] - v["start_t"], 1)) for m in v["run"]["modes"]]}
                              for k, v in (("direct", direct), ("routed", routed))}
    report["router_cpu_s"] = router_cpu_s
    logging.getLogger(__name__).info("direct vs routed: %s", report)
    for v in (direct, routed):
        assert v["start_t"] <= START_BEFORE_S, report  # the same world at the start
        for mode in ("SEARCH", "TRACK_TARGET", "CONFIRM", "ACQUIRE_USV", "GUIDE", "HANDOFF", "DONE"):
            assert mode in [m["mode"] for m in v["run"]["modes"]], report
    assert abs(routed["after_found_s"] - direct["after_found_s"]) <= 0.10 * direct["after_found_s"], report
    if abs(routed["found_s"] - direct["found_s"]) <= SAME_SEARCH_S:
        assert abs(routed["mission_s"] - direct["mission_s"]) <= 0.10 * direct["mission_s"], report
    else:
        logging.getLogger(__name__).warning(
            "the two searches went different ways (target found at %.1f s direct, %.1f s routed): the whole "
            "missions (%.1f / %.1f s) are not compared", direct["found_s"], routed["found_s"], direct["mission_s"],
            routed["mission_s"])
    msgs = routed["messages"]
    assert msgs["received"] > 5000 and msgs["loss"] <= 0.01, report  # about 200 messages per mission s
    errors = [rec.getMessage() for rec in caplog.records if rec.levelno >= logging.ERROR]
    assert not errors, errors

    tlog = read_tlog(r.tlog)
    from_vehicle = sum(m.get_srcSystem() in (UAV_SYSID, USV_SYSID) for m in tlog)
    assert from_vehicle >= 0.99 * msgs["received"], (from_vehicle, msgs)  # all it forwarded to us, logged
    assert sum(m.get_type() == "BAD_DATA" for m in tlog) == 0
    heartbeats = {(m.get_srcSystem(), m.get_srcComponent()): m for m in tlog if m.get_type() == "HEARTBEAT"}
    ours = heartbeats.get((GCS_SYSID, GCS_COMPID))
    assert ours is not None, sorted(heartbeats)
    assert (GCS_SYSID, GCS_COMPID) == (250, 190) and ours.type == mavlink.MAV_TYPE_GCS
    assert heartbeats[(UAV_SYSID, 1)].type == mavlink.MAV_TYPE_QUADROTOR
    assert (PROBE_SYSID, 1) in heartbeats  # the helper's readiness probe went through the router too

"""MAVLink 2 signing on loopback UDP: stock pymavlink peers with the right key, a wrong key and
no key command the simulated vehicle's gimbal, camera zoom and USV (only the right key's
commands act; a captured and resent one does not), spoof telemetry to the GCS's port (dropped,
counted, the GCS's view of the vehicle unchanged), and a signed server flies a signed
``auslun sim-vehicle`` process into the search, one end's key a passphrase and the other's the
same key in hex."""

from __future__ import annotations

import hashlib
import json
import math
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from fastapi.testclient import TestClient
from support import until, wait_for
from support_mavlink import STILL, sim_world

from auslun_core.drivers.mavlink import (
    DIALECT,
    USV_NAV_TYPE_MASK,
    USV_RANGE_NAME,
    MavlinkLink,
    mavlink,
    mavlink_driver_set,
    mavutil,
)
from auslun_core.drivers.mavlink.signing import MavlinkSigning, SigningKey
from auslun_core.drivers.vehicle_sim import SimulatedVehicle
from auslun_core.sim.world import WorldParams
from gcs_server.app import create_app
from gcs_server.settings import Settings

DEG = math.pi / 180
PASSPHRASE = "field-ready-signing-test"
KEY = hashlib.sha256(PASSPHRASE.encode("ascii")).digest()  # what MAVProxy's `signing setup` derives
WRONG = hashlib.sha256(b"not-the-key").digest()
CASES = Path(__file__).resolve().parents[2] / "auslun_core" / "cases"


def _signing(secret: bytes = KEY) -> MavlinkSigning:
    return MavlinkSigning(SigningKey(secret, "raw", "test"))


@contextmanager
def _peer(port: int, sysid: int, key: bytes | None) -> Iterator[Any]:
    """A stock pymavlink connection to ``port``, signing with ``key`` (pymavlink's own API) or not."""
    conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=sysid, source_component=190,
                                      dialect=DIALECT)
    if key is not None:
        conn.setup_signing(key, sign_outgoing=True, link_id=3)
    try:
        yield conn
    finally:
        conn.close()


def _commands(peer: Any, pitch_deg: float, yaw_deg: float, nav_x_m: float, hfov_deg: float) -> None:
    """A gimbal pitch/yaw, a camera zoom and a USV navigation target, as a GCS sends them."""
    peer.mav.gimbal_manager_set_pitchyaw_send(1, 1, 0, 0, pitch_deg * DEG, yaw_deg * DEG, math.nan, math.nan)
    peer.mav.command_long_send(1, 100, mavlink.MAV_CMD_SET_CAMERA_ZOOM, 0, mavlink.ZOOM_TYPE_HORIZONTAL_FOV,
                               hfov_deg, 0, 0, 0, 0, 0)
    peer.mav.set_position_target_local_ned_send(0, 2, 1, mavlink.MAV_FRAME_LOCAL_OFFSET_NED, USV_NAV_TYPE_MASK,
                                                nav_x_m, 0.0, 0, 0, 0, 0, 0, 0, 0, 0.0, 0)


def test_only_the_right_key_commands_the_gimbal_zoom_and_usv() -> None:
    world = sim_world(params=WorldParams(**STILL))
    gcs = MavlinkLink("udpin:127.0.0.1:0", signing=_signing())  # heartbeats only: nobody holds the gimbal
    vehicle = SimulatedVehicle(world, f"udpout:127.0.0.1:{gcs.local_port}", speed=5.0, signing=_signing()).start()
    attacker = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        assert gcs.wait(lambda: gcs.uav is not None and gcs.usv is not None, 5.0), "signed telemetry not heard"
        start = world.pod_true
        with _peer(vehicle.local_port, 240, None) as unsigned, _peer(vehicle.local_port, 241, WRONG) as wrong:
            for _ in range(10):
                _commands(unsigned, -40.0, 30.0, 111.0, 10.0)
                _commands(wrong, -50.0, -30.0, 222.0, 12.0)
                time.sleep(0.05)
            time.sleep(0.5)
        counters = vehicle.signing.counters  # type: ignore[union-attr]
        for name in ("GIMBAL_MANAGER_SET_PITCHYAW", "COMMAND_LONG", "SET_POSITION_TARGET_LOCAL_NED"):
            assert counters.count("unsigned", name) == 10, counters.as_dict()
            assert counters.count("bad_signature", name) == 10, counters.as_dict()
            assert name not in vehicle.received  # none reached a component
        assert len(vehicle.navigation) == 0 and world.pod_true == start

        with _peer(vehicle.local_port, 242, KEY) as right:
            _commands(right, -20.0, 15.0, 33.0, 20.0)
            assert until(lambda: len(vehicle.navigation) == 1, 2.0)
            # a captured pitch/yaw and navigation target, resent later by someone without the key
            captured = [right.mav.gimbal_manager_set_pitchyaw_encode(1, 1, 0, 0, -60 * DEG, 0.0, math.nan,
                                                                     math.nan).pack(right.mav),
                        right.mav.set_position_target_local_ned_encode(
                            0, 2, 1, mavlink.MAV_FRAME_LOCAL_OFFSET_NED, USV_NAV_TYPE_MASK, 44.0, 0.0, 0, 0, 0, 0, 0,
                            0, 0, 0.0, 0).pack(right.mav)]
            for buf in captured:
                right.write(buf)
            assert until(lambda: len(vehicle.navigation) == 2, 2.0)
            _commands(right, -20.0, 15.0, 33.0, 20.0)  # the right GCS goes on
            assert until(lambda: len(vehicle.navigation) == 3, 2.0)
            for buf in captured:
                attacker.sendto(buf, ("127.0.0.1", vehicle.local_port))
            assert until(lambda: counters.count("replayed") >= 2, 2.0), counters.as_dict()
        # the right key's commands acted: the pod turns to 20 deg down, 15 deg right, zooms to 20 deg
        assert until(lambda: abs(world.pod_true[0] - 20 * DEG) < 1 * DEG and abs(world.pod_true[2] - 20 * DEG) < DEG,
                     10.0), world.pod_true
        assert abs(abs(world.pod_true[1]) - 15 * DEG) < 1 * DEG
        assert [n.x_ned for n in vehicle.navigation] == [33.0, 44.0, 33.0]  # no 111, 222, nor the replayed 44
        assert counters.count("replayed", "GIMBAL_MANAGER_SET_PITCHYAW") == 1
        assert counters.count("replayed", "SET_POSITION_TARGET_LOCAL_NED") == 1
        assert gcs.signing is not None and gcs.signing.counters.count("bad_signature") == 0
    finally:
        attacker.close()
        vehicle.close()
        gcs.close()


def test_spoofed_telemetry_is_dropped_counted_and_changes_nothing() -> None:
    gcs_signing = _signing()
    gcs = MavlinkLink("udpin:127.0.0.1:0", signing=gcs_signing)
    drivers = mavlink_driver_set(gcs)
    attacker = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        port = gcs.local_port
        # a whole vehicle with the wrong key, and two peers posing as the UAV autopilot and the USV
        spoofed = SimulatedVehicle(sim_world(), f"udpout:127.0.0.1:{port}", speed=5.0, signing=_signing(WRONG))
        with spoofed, _peer(port, 1, None) as unsigned, _peer(port, 2, WRONG) as wrong:
            unsigned.mav.srcComponent = wrong.mav.srcComponent = 1
            for _ in range(5):
                unsigned.mav.heartbeat_send(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_GENERIC, 0, 0, 4)
                unsigned.mav.local_position_ned_send(1000, 500.0, 0.0, -50.0, 0, 0, 0)
                wrong.mav.heartbeat_send(mavlink.MAV_TYPE_SURFACE_BOAT, mavlink.MAV_AUTOPILOT_GENERIC, 0, 0, 4)
                wrong.mav.named_value_float_send(1000, USV_RANGE_NAME.encode(), 999.0)
                time.sleep(0.05)
            time.sleep(1.0)
        c = gcs_signing.counters.as_dict()
        assert gcs.components == {} and gcs.uav is None and gcs.usv is None, gcs.components
        assert gcs.last_message("HEARTBEAT") is None and gcs.last_message("NAMED_VALUE_FLOAT") is None
        assert gcs.last_message("LOCAL_POSITION_NED") is None and not drivers.pose.has_pose  # type: ignore[attr-defined]
        assert c["accepted"] == 0
        assert c["dropped_by_message"]["unsigned"] == {"HEARTBEAT": 5, "LOCAL_POSITION_NED": 5}
        assert c["dropped_by_message"]["bad_signature"]["NAMED_VALUE_FLOAT"] >= 5
        assert c["dropped_by_message"]["bad_signature"]["ODOMETRY"] > 10  # the wrong-key vehicle's stream
        # the right key is heard at once (the check can pass), and its captured heartbeat resent is not
        with _peer(port, 9, KEY) as right:
            right.mav.srcComponent = 1
            buf = right.mav.heartbeat_encode(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_GENERIC, 0, 0,
                                             4).pack(right.mav)
            right.write(buf)
            assert gcs.wait(lambda: gcs.uav is not None, 2.0) and gcs.uav is not None and gcs.uav.sysid == 9
            heard = gcs.uav.last_heartbeat_wall_s
            time.sleep(0.1)
            attacker.sendto(buf, ("127.0.0.1", port))
            assert until(lambda: gcs_signing.counters.count("replayed", "HEARTBEAT") == 1, 2.0)
            assert gcs.uav.last_heartbeat_wall_s == heard  # the replay did not refresh the link
    finally:
        attacker.close()
        gcs.close()


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_a_signed_server_flies_a_signed_sim_vehicle(tmp_path: Path) -> None:
    gcs_key, vehicle_key = tmp_path / "gcs.key", tmp_path / "vehicle.key"
    gcs_key.write_text(PASSPHRASE + "\n")  # as typed for MAVProxy's `signing setup`
    vehicle_key.write_text(KEY.hex() + "\n")  # the same key in hex
    gcs_key.chmod(0o600)
    vehicle_key.chmod(0o600)
    port = _free_udp_port()
    settings = Settings(data_dir=tmp_path / "var", link="mavlink", mavlink=f"udpin:127.0.0.1:{port}", viser_port=0,
                        scene=False, mavlink_key=gcs_key)
    t0 = time.monotonic()
    with TestClient(create_app(settings)) as c:
        hdr = {"Authorization": f"Bearer {c.app.state.token}"}
        mission = json.loads((CASES / "corridor.json").read_text())
        mid = c.post("/api/missions", json={"mission": mission}, headers=hdr).json()["id"]
        proc = subprocess.Popen([sys.executable, "-m", "auslun_core.cli", "sim-vehicle", "--scenario", "corridor",
                                 "--seed", "3", "--udp", f"127.0.0.1:{port}", "--speed", "10", "--duration", "60",
                                 "--mavlink-key", str(vehicle_key)],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            wait_for(lambda: c.get("/api/health").json()["vehicle"]["ready"], 30.0, 0.2, "vehicle ready")
            r = c.post("/api/runs", json={"mission_id": mid}, headers=hdr)
            assert r.status_code == 201, r.text
            rid = r.json()["id"]
            run = wait_for(lambda: (lambda j: j if "TRACK_TARGET" in [m["mode"] for m in j["modes"]] or
                                    j["status"] != "running" else None)(c.get(f"/api/runs/{rid}").json()),
                           60.0, 0.2, "TRACK_TARGET")
            assert c.post(f"/api/runs/{rid}/abort", headers=hdr).status_code == 200
            signing = c.get("/api/health").json()["vehicle"]["signing"]
        finally:
            proc.send_signal(signal.SIGINT)  # as Ctrl-C: the vehicle says what it dropped
            out, err = proc.communicate(timeout=15)
    wall_s = time.monotonic() - t0
    seen = [m["mode"] for m in run["modes"]]
    assert "SEARCH" in seen and "TRACK_TARGET" in seen, (seen, err[-2000:])
    assert signing["on"] is True and signing["key_form"] == "passphrase"
    assert signing["accepted"] > 100 and signing["dropped"] == {"unsigned": 0, "bad_signature": 0, "replayed": 0}
    assert "MAVLink signing on: 64 hex digits" in out
    assert "MAVLink signing: 0 unsigned, 0 badly signed, 0 replayed dropped" in out  # nothing of ours refused
    bound = int((tmp_path / "var" / "mavlink_signing_timestamp").read_text())
    assert bound > (time.time() - 1420070400) * 100_000  # the server's timestamps stay below it
    print(f"signed server + signed sim-vehicle: TRACK_TARGET, {signing['accepted']} signed messages accepted, "
          f"{wall_s:.1f} s wall")

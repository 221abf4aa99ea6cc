"""The README's MAVLink table is the link's truth: every message that crosses the wire (either
way, both vehicle styles, with what a QGroundControl or MAVProxy start-up asks) has its row with
the right direction, and the streamed rates it states are the simulated vehicle's defaults."""

from __future__ import annotations

import re
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from support import until
from support_mavlink import STILL, connected, sim_world

from auslun_core.drivers.mavlink import mavlink
from auslun_core.drivers.vehicle_sim.vehicle_commands import ARDUPILOT_RATES_HZ, DEFAULT_RATES_HZ, STREAMED
from auslun_core.observation import PodCommand, UsvCommand
from auslun_core.sim.world import WorldParams

README = Path(__file__).resolve().parents[2] / "README.md"
TO_VEHICLE, TO_GCS = "GCS → vehicle", "vehicle → GCS"


def _rows() -> list[tuple[str, str, str]]:
    """(message cell, direction, rate cell) of each row of the README's table."""
    text = README.read_text()
    block = text[text.index("<!-- mavlink-messages -->"):text.index("<!-- /mavlink-messages -->")]
    rows = []
    for line in block.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 5 and cells[1] in (TO_VEHICLE, TO_GCS):
            rows.append((cells[0], cells[1], cells[3]))
    return rows


def _listed(rows: list[tuple[str, str, str]], direction: str, *names: str) -> bool:
    return any(d == direction and all(re.search(rf"\b{re.escape(n)}\b", cell) for n in names)
               for cell, d, _ in rows)


@pytest.fixture(scope="module")
def traffic() -> Iterator[dict[str, set[tuple[str, ...]]]]:
    """What crossed the wire in a few seconds of both styles: the pod driven and zoomed, the laser
    on, the USV commanded, and a GCS start-up's requests."""
    from pymavlink import mavutil  # after our link module chose MAVLink 2 and the dialect

    seen: dict[str, set[tuple[str, ...]]] = {TO_VEHICLE: set(), TO_GCS: set()}
    for autopilot in ("auslun", "ardupilot"):
        world = sim_world(params=WorldParams(**STILL))
        with connected(world, speed=5.0, autopilot=autopilot) as (link, vehicle, d):
            def rx(msg: Any) -> None:
                seen[TO_GCS].add(_key(msg))

            link.add_handler(rx)
            handle = vehicle.commands.handle

            def tx(msg: Any, handle: Any = handle, ours: int = link.sysid) -> None:
                if msg.get_srcSystem() == ours:
                    seen[TO_VEHICLE].add(_key(msg))
                handle(msg)

            vehicle.commands.handle = tx  # type: ignore[method-assign]
            peer = mavutil.mavlink_connection(f"udpout:127.0.0.1:{vehicle.local_port}", source_system=255,
                                              source_component=190, dialect="ardupilotmega")
            try:
                d.pod.command(PodCommand(0.05, 0.3, 0.6, 0.5, True))
                d.datalink.send_navigation(UsvCommand(world.t_s, np.array([10.0, 5.0, 0.0]), 0.4, 0.05, 11.2))
                # a QGroundControl start-up's requests (its answers reach our link too, as behind a router)
                peer.mav.param_request_list_send(1, 1)
                peer.mav.mission_request_list_send(1, 1, 0)
                for mid in (mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION, mavlink.MAVLINK_MSG_ID_HOME_POSITION):
                    peer.mav.command_long_send(1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0, mid, 0, 0, 0, 0, 0, 0)
                peer.mav.command_long_send(1, 100, mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                                           mavlink.MAVLINK_MSG_ID_CAMERA_INFORMATION, 0, 0, 0, 0, 0, 0)
                peer.mav.command_long_send(1, 154, mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                                           mavlink.MAVLINK_MSG_ID_GIMBAL_DEVICE_INFORMATION, 0, 0, 0, 0, 0, 0)
                peer.mav.file_transfer_protocol_send(0, 1, 1, bytes(251))
                assert until(lambda: ("PARAM_VALUE",) in seen[TO_GCS] and ("MISSION_COUNT",) in seen[TO_GCS], 10.0)
                time.sleep(2.0)
            finally:
                peer.close()
    yield seen


def _key(msg: Any) -> tuple[str, ...]:
    mtype = msg.get_type()
    if mtype == "COMMAND_LONG":
        return mtype, mavlink.enums["MAV_CMD"][int(msg.command)].name
    if mtype in ("NAMED_VALUE_INT", "NAMED_VALUE_FLOAT", "DEBUG_FLOAT_ARRAY"):
        return mtype, msg.name if isinstance(msg.name, str) else msg.name.decode()
    return (mtype,)


def test_every_message_on_the_wire_has_its_row_with_its_direction(traffic: dict[str, set[tuple[str, ...]]]) -> None:
    rows = _rows()
    assert len(rows) >= 25
    for direction in (TO_VEHICLE, TO_GCS):
        assert len(traffic[direction]) >= (5 if direction == TO_VEHICLE else 15), traffic[direction]
        missing = sorted(k for k in traffic[direction] if k != ("BAD_DATA",) and not _listed(rows, direction, *k))
        assert not missing, f"on the wire {direction} but not in the README's table: {missing}"


def test_the_stated_streamed_rates_are_the_vehicles_defaults() -> None:
    rows = {cell: rate for cell, d, rate in _rows() if d == TO_GCS}
    for name in STREAMED:
        rate = rows[name]
        m = re.match(r"(\d+(?:\.\d+)?) Hz(?: \+ on change)?(?: \((\d+|when asked)\))?", rate)
        assert m is not None, (name, rate)
        assert float(m.group(1)) == DEFAULT_RATES_HZ[name], (name, rate)
        ap = ARDUPILOT_RATES_HZ[name]
        expected_ap = None if ap == DEFAULT_RATES_HZ[name] else ("when asked" if ap == 0 else f"{ap:g}")
        assert m.group(2) == expected_ap, (name, rate)

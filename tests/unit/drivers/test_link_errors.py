"""What the MAVLink link cannot use is counted and logged, and none of it stops the receive
thread or pushes the link's state out of reach of the real messages: bad datagrams, a parser
that raises, UAV time stamps far ahead, more components than kept, a second gimbal-manager
answer (``bench fuzz``'s findings, one at a time, on a real UDP socket)."""

from __future__ import annotations

import random
import socket
from collections.abc import Iterator
from typing import Any

import pytest
from support import until

from auslun_core.cli.bench.fuzz import MavlinkFuzzer
from auslun_core.drivers.mavlink import MavlinkLink, mavlink, mavlink_driver_set
from auslun_core.drivers.mavlink import link as link_module


class _Peer:
    """A vehicle's socket: sends MAVLink 2 as (sysid, compid) to the link."""

    def __init__(self, port: int) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.addr = ("127.0.0.1", port)
        self._mav: dict[tuple[int, int], Any] = {}

    def mav(self, sysid: int, compid: int) -> Any:
        if (sysid, compid) not in self._mav:
            self._mav[(sysid, compid)] = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        return self._mav[(sysid, compid)]

    def send(self, sysid: int, compid: int, msg: Any) -> None:
        self.sock.sendto(msg.pack(self.mav(sysid, compid)), self.addr)

    def heartbeat(self, sysid: int, compid: int, mav_type: int = int(mavlink.MAV_TYPE_QUADROTOR)) -> None:
        self.send(sysid, compid, mavlink.MAVLink_heartbeat_message(mav_type, mavlink.MAV_AUTOPILOT_PX4, 0, 0,
                                                                   mavlink.MAV_STATE_ACTIVE, 3))

    def attitude(self, t_ms: int) -> None:
        self.send(1, 1, mavlink.MAVLink_attitude_message(t_ms, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))


@pytest.fixture
def link() -> Iterator[MavlinkLink]:
    ln = MavlinkLink("udpin:127.0.0.1:0")
    try:
        yield ln
    finally:
        ln.close()


@pytest.fixture
def peer(link: MavlinkLink) -> Iterator[_Peer]:
    p = _Peer(link.local_port)
    try:
        yield p
    finally:
        p.sock.close()


def _uav(link: MavlinkLink, peer: _Peer) -> None:
    peer.heartbeat(1, 1)
    assert until(lambda: link.uav is not None, 5.0)


def test_bad_datagrams_are_counted_and_the_link_goes_on(link: MavlinkLink, peer: _Peer,
                                                        caplog: pytest.LogCaptureFixture) -> None:
    fz = MavlinkFuzzer(random.Random(3), [(1, 1)])
    for _ in range(300):
        peer.sock.sendto(fz.packet("random")[1], peer.addr)
        peer.sock.sendto(fz.packet("mutated")[1], peer.addr)
    _uav(link, peer)  # a good message after them all is taken
    assert link.errors.counts["bad_data"] > 100
    assert any("first bad data" in r.getMessage() for r in caplog.records)


def test_a_parser_that_raises_is_counted_and_the_thread_goes_on(link: MavlinkLink, peer: _Peer,
                                                                monkeypatch: pytest.MonkeyPatch) -> None:
    real = link._conn.recv_match
    calls = {"n": 0}

    def broken(*a: Any, **kw: Any) -> Any:
        calls["n"] += 1
        if calls["n"] <= 3:
            raise struct_error("unpack requires a buffer of 4 bytes")
        return real(*a, **kw)

    monkeypatch.setattr(link._conn, "recv_match", broken)
    assert until(lambda: calls["n"] > 3, 5.0)
    _uav(link, peer)
    assert link.errors.counts["receive_errors"] == 3 and link._thread.is_alive()


def struct_error(text: str) -> Exception:
    import struct

    return struct.error(text)


def test_a_far_ahead_stamp_is_not_taken_unless_the_next_ones_agree(link: MavlinkLink, peer: _Peer) -> None:
    _uav(link, peer)
    peer.attitude(10_000)
    assert until(lambda: link.clock_s == 10.0, 5.0)
    peer.attitude(4_000_000_000)  # a forged or corrupted stamp, 46 days ahead
    peer.attitude(10_100)  # the real clock goes on
    assert until(lambda: link.clock_s == pytest.approx(10.1), 5.0)
    assert link.errors.counts["clock_rejected"] == 1
    for t_ms in (900_000, 900_100, 900_200):  # a real jump (the link back after a long loss): three agree
        peer.attitude(t_ms)
    assert until(lambda: link.clock_s == pytest.approx(900.2), 5.0)
    assert link.errors.counts["clock_rejected"] == 3  # the first two of them


def test_components_are_bounded_and_the_vehicle_is_kept(link: MavlinkLink, peer: _Peer) -> None:
    _uav(link, peer)
    for i in range(link_module.MAX_COMPONENTS + 20):
        peer.heartbeat(100 + i // 200, i % 200, int(mavlink.MAV_TYPE_GENERIC))
    assert until(lambda: link.errors.counts["components_refused"] >= 20, 5.0)
    assert len(link.components) == link_module.MAX_COMPONENTS and (1, 1) in link.components
    assert link.uav is not None and (link.uav.sysid, link.uav.compid) == (1, 1)


def test_the_pod_keeps_the_gimbal_manager_it_was_set_up_with(link: MavlinkLink, peer: _Peer) -> None:
    drivers = mavlink_driver_set(link)
    pod = drivers.pod
    _uav(link, peer)

    def info(device: int) -> Any:
        return mavlink.MAVLink_gimbal_manager_information_message(1000, 0, device, -1.5, 0.5, -0.1, 1.5, -3.1, 3.1)

    peer.send(1, 1, info(154))
    assert until(lambda: pod._device_id == 154, 5.0)  # type: ignore[attr-defined]
    peer.send(1, 1, info(7))  # a forged answer: every pitch/yaw command would go to device 7
    assert until(lambda: link.errors.counts["setup_changes_refused"] == 1, 5.0)
    assert pod._device_id == 154  # type: ignore[attr-defined]

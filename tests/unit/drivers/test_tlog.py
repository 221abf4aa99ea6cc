"""The .tlog writer (MAVProxy's record format, read back with pymavlink as mavlogdump.py does), the
replay's clock (the record's time stamps, not this machine's) and the run manifest."""

from __future__ import annotations

import math
import re
import struct
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from auslun_core.drivers.mavlink import mavlink, mavutil
from auslun_core.drivers.mavlink.replay import (
    ReplayLink,
    RunManifest,
    command_from_dict,
    command_to_dict,
    timeline_differences,
)
from auslun_core.drivers.mavlink.tlog import (
    LINK_LOCAL,
    LINK_RECEIVED,
    LINK_SENT,
    LOCAL_COMPID,
    TlogRecorder,
    is_step_message,
    read_tlog,
    step_of,
    tlog_record,
)
from auslun_core.observation import Detection, Identity
from auslun_core.supervision.modes import OperatorCommand, OperatorKind

UAV = (1, 1)
T0 = 1_700_000_000.0  # a wall time (s since 1970)


def _packet(sysid: int, compid: int, make: Callable[[Any], Any], seq: int = 0) -> Any:
    """A message packed as it would arrive (its raw buffer set), from (sysid, compid)."""
    mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    mav.seq = seq
    msg = make(mav)
    msg.pack(mav)
    return msg


def _heartbeat(t_boot_ms: int = 0, seq: int = 0) -> Any:
    return _packet(*UAV, lambda m: m.heartbeat_encode(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_GENERIC,
                                                      0, 0, mavlink.MAV_STATE_ACTIVE), seq)


def _attitude(t_boot_ms: int, seq: int = 0) -> Any:
    return _packet(*UAV, lambda m: m.attitude_encode(t_boot_ms, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0), seq)


class _FakeLink:
    """What the recorder takes of a link: its address, a handler and a send hook."""

    sysid, compid = 250, 190

    def __init__(self) -> None:
        self.handlers: list[Callable[[Any], None]] = []
        self.hooks: list[Callable[[Any], None]] = []

    def add_handler(self, fn: Callable[[Any], None]) -> None:
        self.handlers.append(fn)

    def add_send_hook(self, fn: Callable[[Any], None]) -> None:
        self.hooks.append(fn)


def test_a_record_is_the_big_endian_microsecond_stamp_with_the_direction_then_the_packet() -> None:
    rec = tlog_record(T0 + 0.123456, b"\xfd\x01", LINK_SENT)
    (usec,) = struct.unpack(">Q", rec[:8])
    assert rec[8:] == b"\xfd\x01" and usec & 3 == 3 and abs(usec * 1e-6 - (T0 + 0.123456)) < 4e-6
    assert struct.unpack(">Q", tlog_record(T0, b"", LINK_RECEIVED)[:8])[0] & 3 == 0


def test_the_writer_keeps_a_prelude_records_both_ways_and_pymavlink_reads_it(tmp_path: Path) -> None:
    clock = [T0]
    link = _FakeLink()
    rec = TlogRecorder(link, prelude_s=2.0, clock=lambda: clock[0])  # type: ignore[arg-type]
    (received,), (sent,) = link.handlers, link.hooks
    for k in range(6):  # one heartbeat a second, before any recording: the last 2 s are kept
        clock[0] = T0 + k
        received(_heartbeat(seq=k))
    rec.step(1.0, ())  # not recording: nothing
    path = tmp_path / "runs" / "r.tlog"
    assert rec.start(path) == T0 + 5 and rec.recording
    clock[0] = T0 + 5.5
    received(_attitude(5500, seq=6))
    gcs = _packet(250, 190, lambda m: m.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                                                         mavlink.MAV_STATE_ACTIVE))
    sent(gcs)
    dets = (Detection(Identity.TARGET, 0.75, 0.1, -0.2, 0.05), Detection(Identity.USV, 0.5, -0.3, 0.4, 0.1))
    clock[0] = T0 + 5.6
    rec.step(42.25, dets)
    assert rec.stop() == path and not rec.recording
    clock[0] = T0 + 7
    received(_heartbeat(seq=7))  # after the stop: not in the file

    got = list(read_tlog(path))
    assert [(m.get_type(), link_id) for _, link_id, m in got] == [
        ("HEARTBEAT", LINK_RECEIVED), ("HEARTBEAT", LINK_RECEIVED), ("HEARTBEAT", LINK_RECEIVED),
        ("ATTITUDE", LINK_RECEIVED), ("HEARTBEAT", LINK_SENT), ("DEBUG_FLOAT_ARRAY", LINK_LOCAL)]
    assert [round(t - T0, 3) for t, _, _ in got] == [3.0, 4.0, 5.0, 5.5, 5.5, 5.6]
    assert got[4][2].get_srcSystem() == 250
    step = got[5][2]
    assert is_step_message(step, 250) and step.get_srcComponent() == LOCAL_COMPID and not is_step_message(step, 251)
    t_s, back = step_of(step)
    assert t_s == 42.25 and [d.identity for d in back] == [Identity.TARGET, Identity.USV]
    assert back[0].confidence == pytest.approx(0.75) and back[1].u == pytest.approx(-0.3)
    # pymavlink's own reader, as mavlogdump.py opens a file
    conn = mavutil.mavlink_connection(str(path))
    types = []
    while (m := conn.recv_match()) is not None:
        types.append(m.get_type())
    conn.close()
    assert types.count("HEARTBEAT") == 4 and "BAD_DATA" not in types
    assert rec.records == 6 and rec.bytes == path.stat().st_size


def _tlog(path: Path, records: list[tuple[float, Any]]) -> Path:
    path.write_bytes(b"".join(tlog_record(t, m.get_msgbuf()) for t, m in records))
    return path


def test_the_replay_link_runs_on_the_records_time_not_this_machines(tmp_path: Path) -> None:
    # heartbeats every second for 4 s, then 5 s of attitude only (the UAV's heartbeats lost), then one more
    recs: list[tuple[float, Any]] = [(T0 + k, _heartbeat(seq=k)) for k in range(5)]
    recs += [(T0 + 4 + 0.5 * k, _attitude(4000 + 500 * k, seq=5 + k)) for k in range(1, 11)]
    recs.insert(8, (T0 + 1.5, _attitude(1500, seq=30)))  # a stamp that goes back: the clock holds
    recs.append((T0 + 9.2, _heartbeat(seq=20)))
    path = _tlog(tmp_path / "clock.tlog", recs)
    size = path.stat().st_size
    link = ReplayLink(path)
    rounds: list[float] = []
    link.add_service(rounds.append)
    alive: list[tuple[float, bool, float]] = []
    try:
        for t, link_id, msg in link.records():
            assert link_id == LINK_RECEIVED
            link.feed(t, msg)
            alive.append((round(link.now() - T0, 3), link.alive(link.uav), link.clock_s))
        link.send(lambda m: m.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0))
    finally:
        link.close()
    assert link.uav is not None and (link.uav.sysid, link.uav.compid) == UAV
    nows = [a[0] for a in alive]
    assert nows == sorted(nows) and 1.5 not in nows[5:]  # never back
    # alive until 3 s of record time after the heartbeat at 4 s, lost at 7.5 s, back at 9.2 s
    by_t = {t: ok for t, ok, _ in alive}
    assert by_t[6.5] and by_t[7.0] and not by_t[7.5] and not by_t[9.0] and by_t[9.2]
    assert alive[-2][2] == 9.0  # the vehicle clock from time_boot_ms
    # the service rounds: on the record's time, at least every 50 ms through the silences
    assert rounds == sorted(rounds) and rounds[0] == pytest.approx(T0, abs=1e-6)
    gaps = [b - a for a, b in zip(rounds, rounds[1:], strict=False)]
    assert max(gaps) <= ReplayLink.SERVICE_PERIOD_S + 1e-6 and rounds[-1] == pytest.approx(T0 + 9.2)
    assert link.dropped_sends == 1 and path.stat().st_size == size  # what the GCS sends goes nowhere


def _manifest(**kw: Any) -> RunManifest:
    base: dict[str, Any] = {"run_id": "0123456789ab", "scenario": {"mission": "corridor", "target": "random"},
                            "seed": 3, "started_unix_s": T0, "gcs_id": (250, 190)}
    base.update(kw)
    return RunManifest(**base)


def test_the_run_manifest_round_trips_and_names_a_bad_field() -> None:
    los = (0.6, 0.0, -0.8)
    cmds = ((12.5, OperatorCommand(OperatorKind.ABORT, reason="test")),
            (3.0, OperatorCommand(OperatorKind.DESIGNATE, identity="usv", line_of_sight=los, radius_rad=0.01)))
    m = _manifest(commands=cmds, zoom={"accepted": [2], "refused": [4]},
                  recorded={"modes": [{"t": 1.0, "mode": "SEARCH", "reason": "x"}], "outcome": "handoff"})
    back = RunManifest.from_dict(m.to_dict())
    assert [t for t, _ in back.commands] == [3.0, 12.5]  # in step order
    assert back.commands[0][1] == cmds[1][1] and back.commands[1][1] == cmds[0][1]
    assert back.zoom == {"accepted": [2], "refused": [4]} and back.recorded == m.recorded
    assert command_from_dict(command_to_dict(cmds[1][1])) == cmds[1][1]
    good = m.to_dict()
    for key, value, field in (("format", "x", "format"), ("seed", "3", "seed"), ("gcs_id", [250], "gcs_id"),
                              ("detections", "radar", "detections"), ("started_unix_s", math.inf, "started_unix_s"),
                              ("commands", [{"t_s": 1.0, "command": {"kind": "fly"}}], "commands[0]")):
        with pytest.raises(ValueError, match=re.escape(field)):
            RunManifest.from_dict({**good, key: value})


def test_timeline_differences_need_the_same_modes_in_the_same_order() -> None:
    rec = [{"t": 0.0, "mode": "IDLE", "reason": "initial"}, {"t": 1.0, "mode": "SEARCH", "reason": "a"},
           {"t": 5.0, "mode": "TRACK_TARGET", "reason": "b"}]
    same = timeline_differences([rec[0], {**rec[1], "t": 1.2}, {**rec[2], "t": 4.9}], rec[1:])
    assert same["same_modes"] and same["dt_s"] == pytest.approx([0.2, -0.1])
    assert same["max_abs_dt_s"] == pytest.approx(0.2)
    other = timeline_differences([rec[0], rec[2], rec[1]], rec)
    assert not other["same_modes"] and other["max_abs_dt_s"] is None

"""Message rates without sockets: the simulated vehicle's stream schedule
(``VehicleCommands.stream_due``: the default table, MAV_CMD_SET_MESSAGE_INTERVAL, on-change
sends, MAV_CMD_REQUEST_MESSAGE) stepped by hand in vehicle time, and the pose driver's interval
requests (``MavlinkPose``: retries, the ODOMETRY fallback, refusals, late answers, link loss)
against a fake link driven by hand in wall time."""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from auslun_core.drivers.mavlink import Component, LinkParams, MavlinkLink, MavlinkPose, mavlink
from auslun_core.drivers.mavlink.link import IntervalRequests
from auslun_core.drivers.mavlink.sensors import FALLBACK_MESSAGES, INTERVAL_TRIES
from auslun_core.drivers.vehicle_sim.vehicle_commands import (
    ARDUPILOT_RATES_HZ,
    CAMERA_COMPID,
    DEFAULT_RATES_HZ,
    GIMBAL_COMPID,
    STREAMED,
    VehicleCommands,
)
from auslun_core.sim.scenario import load_scenario
from auslun_core.sim.world import World, WorldParams

m = mavlink
STEP_S = 0.1  # the simulated vehicle's default world step
GCS = (250, 190)


def _from(sysid: int, compid: int, msg: Any) -> Any:
    """``msg`` as received from ``sysid``/``compid`` (packed and decoded, so it has a header)."""
    mav = m.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    return mav.decode(bytearray(msg.pack(mav)))


def _command(target_compid: int, command: int, *params: float) -> Any:
    p = [*params, *[0.0] * (7 - len(params))]
    return _from(*GCS, m.MAVLink_command_long_message(1, target_compid, command, 0, *p))


def _commands(autopilot: str = "auslun") -> tuple[VehicleCommands, list[tuple[Any, ...]]]:
    rng = np.random.default_rng(7)
    world = World(load_scenario("yas", rng), WorldParams(random_faults=()), rng)
    sent: list[tuple[Any, ...]] = []
    return VehicleCommands(world, lambda *a: sent.append(a), autopilot=autopilot), sent


def _acks(sent: list[tuple[Any, ...]]) -> list[int]:
    return [int(a[3]) for a in sent if a[1] == "command_ack_send"]


def _count(cmds: VehicleCommands, name: str, t0_s: float, t1_s: float,
           changed: Callable[[float], bool] = lambda t: False) -> list[float]:
    """The vehicle times of the steps in [t0_s, t1_s) at which ``name`` goes out."""
    out = []
    for k in range(round((t1_s - t0_s) / STEP_S)):
        t = t0_s + k * STEP_S
        if cmds.stream_due(name, t, changed(t)):
            out.append(round(t, 6))
    return out


def _interval(cmds: VehicleCommands, name: str, us: float, compid: int = 1) -> None:
    cmds.handle(_command(compid, m.MAV_CMD_SET_MESSAGE_INTERVAL, getattr(m, f"MAVLINK_MSG_ID_{name}"), us))


# --------------------------------------------------------------------------- the vehicle's schedule
def test_every_streamed_message_goes_out_at_its_default_rate() -> None:
    assert set(DEFAULT_RATES_HZ) == set(ARDUPILOT_RATES_HZ) == STREAMED
    cmds, _ = _commands()
    for name in sorted(STREAMED):
        hz = DEFAULT_RATES_HZ[name]
        assert 0 < hz <= 1 / STEP_S, name
        assert len(_count(cmds, name, 0.0, 10.0)) == round(10.0 * hz), name  # 10 s of vehicle time
    ap, _ = _commands("ardupilot")
    assert ap.default_rates_hz["ATTITUDE"] == 20.0 == ap.default_rates_hz["GIMBAL_DEVICE_ATTITUDE_STATUS"]
    assert _count(ap, "ATTITUDE_QUATERNION", 0.0, 5.0) == []  # only when asked, as ArduPilot
    # 20 Hz needs the ArduPilot style's sends between the steps
    between = [ap.stream_due("ATTITUDE", k * STEP_S / 2, False) for k in range(40)]
    assert all(between)


def test_a_set_interval_is_the_rate_minus_one_stops_zero_restores_and_the_rest_is_refused() -> None:
    cmds, sent = _commands()
    _interval(cmds, "ATTITUDE", 150_000)  # 6.67 Hz: not a whole number of steps, the average is kept
    assert _acks(sent)[-1] == m.MAV_RESULT_ACCEPTED
    assert len(_count(cmds, "ATTITUDE", 0.0, 6.0)) == 40
    _interval(cmds, "ATTITUDE", 500_000)  # slower: the new rate starts at the next step
    assert _count(cmds, "ATTITUDE", 6.0, 8.0) == [6.0, 6.5, 7.0, 7.5]
    _interval(cmds, "ATTITUDE", 20_000)  # 50 Hz asked: at most one per step
    assert len(_count(cmds, "ATTITUDE", 8.0, 9.0)) == 10
    _interval(cmds, "ATTITUDE", -1)
    assert _count(cmds, "ATTITUDE", 9.0, 11.0) == []
    _interval(cmds, "ATTITUDE", 0)
    assert len(_count(cmds, "ATTITUDE", 11.0, 13.0)) == 20
    _interval(cmds, "RAW_IMU", 100_000)
    assert _acks(sent)[-1] == m.MAV_RESULT_UNSUPPORTED
    cmds.handle(_command(1, m.MAV_CMD_SET_MESSAGE_INTERVAL, m.MAVLINK_MSG_ID_ATTITUDE, math.nan))
    assert _acks(sent)[-1] == m.MAV_RESULT_DENIED
    cmds.refused_intervals["ODOMETRY"] = int(m.MAV_RESULT_DENIED)  # a vehicle that cannot change it
    _interval(cmds, "ODOMETRY", 500_000)
    assert _acks(sent)[-1] == m.MAV_RESULT_DENIED
    assert len(_count(cmds, "ODOMETRY", 0.0, 2.0)) == 20  # its default rate still


def test_camera_messages_go_out_on_change_at_their_default_rate_only() -> None:
    cmds, _ = _commands()
    name = "CAMERA_FOV_STATUS"
    moving = {1.0, 1.1, 1.2, 1.3, 1.4}  # the pod turns at these steps

    def changed(t: float) -> bool:
        return round(t, 6) in moving

    sent = _count(cmds, name, 0.0, 3.0, changed)
    # 2 Hz while still, every step while it turns, then 2 Hz again from the last change
    assert sent == [0.0, 0.5, 1.0, 1.1, 1.2, 1.3, 1.4, 1.9, 2.4, 2.9]
    _interval(cmds, name, 1_000_000, compid=CAMERA_COMPID)  # an interval a GCS set is that rate exactly
    assert _count(cmds, name, 3.0, 5.0, lambda t: True) == [3.0, 4.0]
    _interval(cmds, name, 0, compid=CAMERA_COMPID)  # the default again: on change too
    assert len(_count(cmds, name, 5.0, 6.0, lambda t: True)) == 10


def test_a_requested_streamed_message_goes_out_at_the_next_step_even_when_off() -> None:
    cmds, sent = _commands()
    _interval(cmds, "CAMERA_FOV_STATUS", -1, compid=CAMERA_COMPID)
    assert _count(cmds, "CAMERA_FOV_STATUS", 0.0, 1.0) == []
    cmds.handle(_command(CAMERA_COMPID, m.MAV_CMD_REQUEST_MESSAGE, m.MAVLINK_MSG_ID_CAMERA_FOV_STATUS))
    assert _acks(sent)[-1] == m.MAV_RESULT_ACCEPTED
    assert _count(cmds, "CAMERA_FOV_STATUS", 1.0, 2.0) == [1.0]  # one, then off again
    # from the component that streams it only
    cmds.handle(_command(CAMERA_COMPID, m.MAV_CMD_REQUEST_MESSAGE, m.MAVLINK_MSG_ID_GIMBAL_DEVICE_ATTITUDE_STATUS))
    assert _acks(sent)[-1] == m.MAV_RESULT_UNSUPPORTED
    cmds.handle(_command(GIMBAL_COMPID, m.MAV_CMD_REQUEST_MESSAGE, m.MAVLINK_MSG_ID_GIMBAL_DEVICE_ATTITUDE_STATUS))
    assert _acks(sent)[-1] == m.MAV_RESULT_ACCEPTED
    cmds.handle(_command(1, m.MAV_CMD_REQUEST_MESSAGE, m.MAVLINK_MSG_ID_ODOMETRY))
    assert _acks(sent)[-1] == m.MAV_RESULT_ACCEPTED


# --------------------------------------------------------------------------- the link's answers
def test_interval_answers_are_matched_in_order_per_component() -> None:
    """COMMAND_ACK does not name the message: the answers of each component are matched to the
    requests sent to it in order, whoever sent them (the pod and the pose share the link)."""
    req = IntervalRequests(answer_timeout_s=5.0)
    ap, cam = (1, 1), (1, 100)
    gms, gdas, odo, fov = (int(getattr(m, f"MAVLINK_MSG_ID_{n}")) for n in (
        "GIMBAL_MANAGER_STATUS", "GIMBAL_DEVICE_ATTITUDE_STATUS", "ODOMETRY", "CAMERA_FOV_STATUS"))
    req.sent(ap, gms, 0.0)  # the pod's two
    req.sent(ap, gdas, 0.0)
    req.sent(cam, fov, 0.0)
    req.sent(ap, odo, 0.01)  # the pose's
    assert req.acked(cam, m.MAV_RESULT_ACCEPTED, 0.02) == fov
    assert req.acked(ap, m.MAV_RESULT_IN_PROGRESS, 0.02) is None  # not an answer: the final one follows
    assert req.acked(ap, m.MAV_RESULT_ACCEPTED, 0.02) == gms
    assert req.acked(ap, m.MAV_RESULT_ACCEPTED, 0.03) == gdas
    assert req.answer(ap, odo) is None
    assert req.acked(ap, m.MAV_RESULT_DENIED, 0.04) == odo
    assert req.answer(ap, odo) == (m.MAV_RESULT_DENIED, 0.04)
    assert req.answer(ap, gms) == (m.MAV_RESULT_ACCEPTED, 0.02)
    assert req.acked(ap, m.MAV_RESULT_ACCEPTED, 0.05) is None  # nothing pending: nobody's
    assert req.acked((1, 154), m.MAV_RESULT_ACCEPTED, 0.05) is None
    # a request whose answer never came is dropped after the timeout and shifts nothing after it
    req.sent(ap, gms, 1.0)
    req.sent(ap, odo, 7.0)
    assert req.acked(ap, m.MAV_RESULT_ACCEPTED, 7.1) == odo


def test_the_link_notes_its_interval_requests_and_matches_their_answers() -> None:
    with MavlinkLink("udpin:127.0.0.1:0") as link:  # no peer: the sends go nowhere
        uav = Component(1, 1, int(m.MAV_TYPE_QUADROTOR), int(m.MAV_AUTOPILOT_GENERIC), 0.0)
        link.uav = uav
        link.command_long(uav, m.MAV_CMD_SET_MESSAGE_INTERVAL, m.MAVLINK_MSG_ID_GIMBAL_MANAGER_STATUS, 200_000)
        link.command_long(uav, m.MAV_CMD_SET_MESSAGE_INTERVAL, m.MAVLINK_MSG_ID_ODOMETRY, 100_000)
        link.command_long(uav, m.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE, 250, 190)  # not an interval request
        for result, target in ((m.MAV_RESULT_ACCEPTED, (255, 190)),  # another GCS's: not ours
                               (m.MAV_RESULT_ACCEPTED, GCS), (m.MAV_RESULT_UNSUPPORTED, GCS)):
            link._dispatch(_from(1, 1, m.MAVLink_command_ack_message(m.MAV_CMD_SET_MESSAGE_INTERVAL, result, 0, 0,
                                                                    *target)))
        gms = link.interval_answer(uav, m.MAVLINK_MSG_ID_GIMBAL_MANAGER_STATUS)
        odo = link.interval_answer(uav, m.MAVLINK_MSG_ID_ODOMETRY)
        assert gms is not None and gms[0] == m.MAV_RESULT_ACCEPTED
        assert odo is not None and odo[0] == m.MAV_RESULT_UNSUPPORTED
        assert link.foreign_acks == 1


# --------------------------------------------------------------------------- the pose's requests
class FakeLink:
    """What :class:`MavlinkPose` uses of a :class:`MavlinkLink`, driven by hand: ``service(now)``
    runs its services at wall time ``now``, ``ack(result)`` answers the oldest interval request
    (the link's own :class:`IntervalRequests` matches them)."""

    def __init__(self, retry_s: float = 1.0) -> None:
        self.params = LinkParams(setup_retry_s=retry_s)
        self.sysid, self.compid = GCS
        self.uav = Component(1, 1, int(m.MAV_TYPE_QUADROTOR), int(m.MAV_AUTOPILOT_GENERIC), 0.0)
        self.up = True
        self.clock_s = 0.0
        self.odometry_reset_counter: int | None = None
        self.odometry_estimator_type: int | None = None
        self.requests: list[tuple[str, float]] = []  # (message name, interval us) sent
        self.now = 0.0
        self._intervals = IntervalRequests()
        self._handlers: list[Callable[[Any], None]] = []
        self._services: list[Callable[[float], None]] = []

    def add_handler(self, fn: Callable[[Any], None]) -> None:
        self._handlers.append(fn)

    def add_service(self, fn: Callable[[float], None]) -> None:
        self._services.append(fn)

    def alive(self, comp: Component | None) -> bool:
        return self.up and comp is not None

    def command_long(self, target: Component, command: int, *params: float) -> None:
        assert (target.sysid, target.compid) == (1, 1) and command == m.MAV_CMD_SET_MESSAGE_INTERVAL
        self.requests.append((m.mavlink_map[int(params[0])].msgname, float(params[1])))
        self._intervals.sent((1, 1), int(params[0]), self.now)

    def interval_answer(self, target: Component, message_id: int) -> tuple[int, float] | None:
        return self._intervals.answer((target.sysid, target.compid), message_id)

    def service(self, now: float) -> None:
        self.now = now
        for fn in self._services:
            fn(now)

    def ack(self, result: int) -> None:
        self._intervals.acked((1, 1), result, self.now)


def _pose(retry_s: float = 1.0) -> tuple[MavlinkPose, FakeLink]:
    link = FakeLink(retry_s)
    return MavlinkPose(link, rate_hz=10.0), link  # type: ignore[arg-type]


def test_the_pose_asks_for_odometry_at_its_rate_until_answered() -> None:
    pose, link = _pose()
    for now in (0.0, 0.5, 1.0, 1.9, 2.0):
        link.service(now)
    assert link.requests == [("ODOMETRY", 100_000.0)] * 3  # at 0, 1 and 2 s: every setup_retry_s
    link.ack(m.MAV_RESULT_ACCEPTED)
    for now in (3.0, 4.0, 10.0):
        link.service(now)
    assert len(link.requests) == 3
    assert pose.interval_results == {"ODOMETRY": m.MAV_RESULT_ACCEPTED}


def test_a_refused_odometry_interval_makes_the_pose_ask_for_the_other_path(caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.WARNING, logger="auslun_core.drivers.mavlink.sensors")
    pose, link = _pose()
    link.service(0.0)
    link.ack(m.MAV_RESULT_UNSUPPORTED)
    link.service(0.1)  # the next one goes at once
    link.ack(m.MAV_RESULT_ACCEPTED)
    link.service(0.2)
    link.ack(m.MAV_RESULT_DENIED)
    for now in (1.0, 2.0, 5.0):
        link.service(now)
    assert [n for n, _ in link.requests] == ["ODOMETRY", *FALLBACK_MESSAGES]
    assert pose.interval_results == {"ODOMETRY": m.MAV_RESULT_UNSUPPORTED, "LOCAL_POSITION_NED": m.MAV_RESULT_ACCEPTED,
                                     "ATTITUDE": m.MAV_RESULT_DENIED}
    warned = [r.getMessage() for r in caplog.records]
    assert len(warned) == 2 and "ODOMETRY" in warned[0] and "UNSUPPORTED" in warned[0] and "DENIED" in warned[1]


def test_a_temporary_rejection_is_asked_again_and_late_answers_are_not_taken_for_the_next() -> None:
    pose, link = _pose()
    for now in (0.0, 1.0, 2.0):
        link.service(now)  # ODOMETRY asked three times: three answers will come
    link.ack(m.MAV_RESULT_TEMPORARILY_REJECTED)  # the first
    link.service(2.5)
    assert pose.interval_results == {} and len(link.requests) == 3  # asked again at the next retry
    link.ack(m.MAV_RESULT_FAILED)  # the second
    link.service(2.6)
    assert pose.interval_results == {"ODOMETRY": m.MAV_RESULT_FAILED}
    assert link.requests[-1] == ("LOCAL_POSITION_NED", 100_000.0)  # the other path, at once
    link.ack(m.MAV_RESULT_ACCEPTED)  # ... but this answers ODOMETRY's third request (in order)
    link.service(2.7)
    assert "LOCAL_POSITION_NED" not in pose.interval_results
    assert pose.interval_results["ODOMETRY"] == m.MAV_RESULT_FAILED  # nor taken for a new answer
    link.ack(m.MAV_RESULT_ACCEPTED)
    link.service(2.8)
    assert pose.interval_results["LOCAL_POSITION_NED"] == m.MAV_RESULT_ACCEPTED


def test_an_autopilot_that_never_answers_is_asked_a_bounded_number_of_times(
        caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.WARNING, logger="auslun_core.drivers.mavlink.sensors")
    pose, link = _pose(retry_s=0.5)
    for k in range(4 * INTERVAL_TRIES):
        link.service(0.5 * k)
    assert link.requests == [("ODOMETRY", 100_000.0)] * INTERVAL_TRIES
    assert pose.interval_results == {"ODOMETRY": None}
    assert len(caplog.records) == 1 and "no answer" in caplog.records[0].getMessage()


def test_the_pose_asks_again_after_a_link_loss_and_logs_a_refusal_once(caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.WARNING, logger="auslun_core.drivers.mavlink.sensors")
    pose, link = _pose()
    link.service(0.0)
    link.ack(m.MAV_RESULT_UNSUPPORTED)
    link.service(0.1)
    link.ack(m.MAV_RESULT_ACCEPTED)
    link.service(0.2)
    link.ack(m.MAV_RESULT_ACCEPTED)
    assert len(link.requests) == 3
    link.up = False
    link.service(5.0)
    assert len(link.requests) == 3  # nothing while the autopilot is not heard
    link.up = True
    link.service(9.0)  # back (a rebooted autopilot forgot its intervals): from the start
    link.ack(m.MAV_RESULT_UNSUPPORTED)
    link.service(9.1)
    assert [n for n, _ in link.requests] == ["ODOMETRY", *FALLBACK_MESSAGES, "ODOMETRY", "LOCAL_POSITION_NED"]
    assert len(caplog.records) == 1  # the same refusal is logged once


def test_the_pose_rate_must_be_positive() -> None:
    for bad in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="rate_hz"):
            MavlinkPose(FakeLink(), rate_hz=bad)  # type: ignore[arg-type]

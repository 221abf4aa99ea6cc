"""ControlWatch: another controller on our pod is noticed (taken, commanded, moved, zoomed), and
our own commands, however they step, never are."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from auslun_core.drivers.mavlink import mavlink
from auslun_core.drivers.mavlink.contest import ControlWatch

DEG = math.pi / 180
OURS = (250, 190)


def _held(w: ControlWatch, pitch: float = -5 * DEG, yaw: float = 30 * DEG, hfov: float = 48 * DEG) -> None:
    w.on_command(pitch, yaw, hfov)
    w.on_angles(pitch, yaw, 0.0)
    w.on_hfov(hfov, True, 0.0)


def test_foreign_pod_commands_are_noticed_once_per_second_with_their_count() -> None:
    w = ControlWatch(OURS)
    zoom, pitchyaw = mavlink.MAV_CMD_SET_CAMERA_ZOOM, mavlink.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW
    w.on_foreign_ack((255, 190), zoom, mavlink.MAV_RESULT_ACCEPTED, 10.0)
    w.on_foreign_ack((255, 190), mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAV_RESULT_ACCEPTED, 10.0)  # not the pod
    w.on_foreign_ack((255, 190), pitchyaw, mavlink.MAV_RESULT_DENIED, 10.1)
    n = w.take_notices()
    assert [(x["what"], x["by"], x["command"], x["result"]) for x in n] == [
        ("command", "255/190", "MAV_CMD_SET_CAMERA_ZOOM", "ACCEPTED"),
        ("command", "255/190", "MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW", "DENIED")]
    assert "255/190" in n[0]["reason"] and "MAV_CMD_SET_CAMERA_ZOOM" in n[0]["reason"]
    for k in range(9):  # the other GCS repeats its denied command at 10 Hz
        w.on_foreign_ack((255, 190), pitchyaw, mavlink.MAV_RESULT_DENIED, 10.2 + 0.1 * k)
        w.service(10.2 + 0.1 * k)
    assert w.take_notices() == []  # within the second: counted, not yet reported
    w.service(11.15)
    rep = w.take_notices()
    assert len(rep) == 1 and rep[0]["count"] == 9 and "9 times" in rep[0]["reason"]
    w.service(12.5)
    w.service(13.0)
    assert w.take_notices() == []  # it stopped: nothing more
    assert w.contests == 3 and w.fault is None  # attempts that changed nothing are not a fault


def test_the_gimbal_taken_after_we_had_it_is_a_fault_until_it_is_ours_again() -> None:
    w = ControlWatch(OURS)
    w.on_primary((255, 190), 0.0)  # someone else had it before we configured: not a contest
    assert w.fault is None and w.take_notices() == []
    w.on_primary(OURS, 1.0)
    w.on_primary((255, 190), 2.0)
    assert w.fault == "gimbal control taken by 255/190" and w.taken_by == (255, 190)
    w.on_primary((255, 190), 2.2)  # the same status again: one notice
    assert [x["what"] for x in w.take_notices()] == ["control"]
    w.on_primary(OURS, 3.0)
    n = w.take_notices()
    assert w.fault is None and len(n) == 1 and not n[0]["contest"] and "ours again" in n[0]["reason"]


def test_a_zoom_off_where_it_settled_is_a_fault_until_our_loop_settles_it_again() -> None:
    w = ControlWatch(OURS)
    _held(w)
    w.on_hfov(47.5 * DEG, False, 1.0)  # within 1 deg of where it settled: not off
    assert w.fault is None
    w.on_hfov(58.5 * DEG, False, 1.1)  # another GCS's `camera zoom 0`
    assert w.fault == "the zoom was changed by another controller"
    n = w.take_notices()
    assert len(n) == 1 and "58.5" in n[0]["reason"] and "48.0" in n[0]["reason"]
    w.on_hfov(50 * DEG, False, 1.5)  # ours re-commands it
    w.on_hfov(48 * DEG, True, 2.0)
    assert w.fault is None and "again" in w.take_notices()[0]["reason"]
    # our own new zoom: the HFOV moving away from the old one is no contest
    w.on_command(-5 * DEG, 30 * DEG, 20 * DEG)
    w.on_hfov(40 * DEG, False, 2.5)
    assert w.fault is None and w.take_notices() == []


def test_angles_moved_off_a_held_command_for_three_samples_are_a_fault() -> None:
    w = ControlWatch(OURS)
    _held(w)
    for k in range(20):  # the hover's wander (up to 8 deg): no contest
        w.on_angles((-5 + (8 if k % 3 == 0 else -3)) * DEG, (30 - 7.5) * DEG, 0.1 * k)
    assert w.fault is None
    w.on_angles(-5 * DEG, 30 * DEG, 2.0)
    w.on_angles(-5 * DEG, 45 * DEG, 2.1)  # another GCS turns it 15 deg
    w.on_angles(-5 * DEG, 45 * DEG, 2.2)
    w.on_angles(-5 * DEG, 30 * DEG, 2.3)
    assert w.fault is None  # not three in a row
    for k in range(3):
        w.on_angles(-5 * DEG, 45 * DEG, 2.4 + 0.1 * k)
    assert w.fault == "the gimbal was moved by another controller"
    assert "15.0 deg" in w.take_notices()[0]["reason"]
    w.on_angles(-5.5 * DEG, 30 * DEG, 3.0)
    assert w.fault is None


def test_our_own_slews_and_small_steps_adding_up_are_no_contest() -> None:
    w = ControlWatch(OURS)
    _held(w)
    for k in range(1, 60):  # a sweep by 1-degree steps faster than the pod follows
        w.on_command(-5 * DEG, (30 + k) * DEG, 48 * DEG)
        w.on_angles(-5 * DEG, (30 + 0.3 * k) * DEG, 0.1 * k)
    for k in range(1, 60):  # and a pod stuck while the command creeps away in small steps
        w.on_command(-5 * DEG, (89 + 0.3 * k) * DEG, 48 * DEG)
        w.on_angles(-5 * DEG, 47.7 * DEG, 6 + 0.1 * k)
    assert w.fault is None and w.contests == 0


@settings(max_examples=150, deadline=None)
@given(st.lists(st.tuples(st.floats(-90, 0), st.floats(-180, 180), st.floats(2, 60), st.integers(0, 3)),
                min_size=1, max_size=30), st.floats(0, 8), st.integers(0, 2**32 - 1))
def test_a_pod_that_follows_only_our_commands_is_never_a_contest(
        steps: list[tuple[float, float, float, int]], wander_deg: float, seed: int) -> None:
    """Whatever we command, in whatever steps, a pod that goes there (after a lag of a few
    samples on its way, in a straight line, wandering up to 8 deg as a hovering UAV's does)
    raises nothing."""
    rng = np.random.default_rng(seed)
    w = ControlWatch(OURS)
    w.on_primary(OURS, 0.0)
    pitch, yaw, hfov, t = 0.0, 0.0, 60.0, 0.0
    for p_deg, y_deg, h_deg, lag in steps:
        w.on_command(p_deg * DEG, y_deg * DEG, h_deg * DEG)
        dy = math.remainder(y_deg - yaw, 360.0)
        for k in range(1, lag + 2):  # on its way, then there
            f = k / (lag + 1)
            t += 0.1
            n_p, n_y = rng.uniform(-wander_deg, wander_deg, 2)
            w.on_angles((pitch + f * (p_deg - pitch) + n_p) * DEG, (yaw + f * dy + n_y) * DEG, t)
            w.on_hfov((hfov + f * (h_deg - hfov)) * DEG, k == lag + 1, t)
        pitch, yaw, hfov = p_deg, y_deg, h_deg
    assert w.contests == 0 and w.fault is None, w.take_notices()

"""Driver contract suite: what every DriverSet must do, whatever the link behind it.

A plain module (not collected by pytest): written against :class:`auslun_core.interfaces.DriverSet`
and its Protocols only.  A :class:`Harness` is a driver set plus a ``step`` that lets its clock
move on by one tick (the simulated world advances; a MAVLink harness waits for its peer's next
messages) and a ``close``; ``world`` is the simulated truth behind the drivers, read only to aim
the pod at the USV.  Each ``check_*`` function takes a harness and asserts; :data:`CHECKS` lists
them.  ``tests/unit/sim/test_sim_drivers.py`` runs them on the simulated drivers and
``tests/integration/test_mavlink.py`` on the MAVLink drivers against the simulated vehicle over
UDP.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest

from auslun_core.interfaces import DriverSet
from auslun_core.observation import Detection, Identity, Observation, PodCommand, PodFeedback, UsvCommand

DEG = math.pi / 180


@dataclass
class Harness:
    drivers: DriverSet
    step: Callable[[], None]
    close: Callable[[], None]
    #: ticks within which a 10 deg pod move must be visible in the feedback
    settle_ticks: int = 100
    #: the simulated world behind the drivers (truth, to aim at the USV)
    world: Any = None


def contract_world_params() -> Any:
    """World parameters of every harness: some false alarms, a laser that ranges a hull it hits."""
    from auslun_core.sim.world import WorldParams

    return WorldParams(false_alarm_prob=0.05, laser_hits_hull=True)


def _is_time(t: object) -> bool:
    return isinstance(t, float) and math.isfinite(t)


def _check_feedback(fb: object) -> None:
    assert isinstance(fb, PodFeedback)
    assert all(math.isfinite(v) for v in (fb.pitch_rad, fb.yaw_rad, fb.hfov_rad))
    assert 0 < fb.hfov_rad < math.pi
    assert all(isinstance(f, bool) for f in (fb.at_pitch, fb.at_yaw, fb.at_zoom))


def _check_detection(d: object) -> None:
    assert isinstance(d, Detection)
    assert isinstance(d.identity, Identity)
    assert 0.0 <= d.confidence <= 1.0
    assert -1.0 <= d.u <= 1.0 and -1.0 <= d.v <= 1.0
    assert 0.0 < d.width <= 1.0


def _command(pitch: float, yaw: float, laser: bool = False) -> PodCommand:
    return PodCommand(pitch, yaw, 20 * DEG, 20 * DEG, laser_on=laser)


def check_drivers_have_the_protocol_methods(harness: Harness):
    d = harness.drivers
    for obj, names in ((d.pod, ("command", "feedback")), (d.laser, ("latest",)),
                       (d.datalink, ("range_to_usv", "send_navigation", "lidar_acquired")),
                       (d.detector, ("detections",)), (d.pose, ("pose", "link_ok"))):
        for name in names:
            assert callable(getattr(obj, name, None)), name


def check_every_call_is_time_stamped_and_times_never_decrease(harness: Harness):
    d = harness.drivers
    last: dict[str, float] = {}

    def stamp(kind: str, t: object) -> None:
        assert _is_time(t), (kind, t)
        assert isinstance(t, float)
        assert t >= last.get(kind, -math.inf), kind
        last[kind] = t

    d.pod.command(_command(2 * DEG, 0.0, laser=True))
    for k in range(150):
        harness.step()
        t, fb = d.pod.feedback()
        stamp("pod", t)
        _check_feedback(fb)
        t, dets = d.detector.detections()
        stamp("detector", t)
        assert isinstance(dets, tuple)
        for det in dets:
            _check_detection(det)
        t, pos, att = d.pose.pose()
        stamp("pose", t)
        assert np.asarray(pos).shape == (3,) and np.all(np.isfinite(pos))
        assert len(att) == 3 and all(math.isfinite(a) for a in att)
        for kind, reading in (("laser", d.laser.latest()), ("datalink", d.datalink.range_to_usv())):
            if reading is not None:
                t, r = reading
                stamp(kind, t)
                assert math.isfinite(r) and r >= 0
        assert isinstance(d.datalink.lidar_acquired(), bool)
        assert isinstance(d.pose.link_ok(), bool)
        if k % 10 == 0:
            d.pod.command(_command(2 * DEG, (k / 10) * DEG, laser=True))
    assert "datalink" in last  # the USV starts within range of the datalink


def check_ranges_are_returned_once_per_arrival(harness: Harness):
    d = harness.drivers
    seen = 0
    for _ in range(50):
        harness.step()
        r = d.datalink.range_to_usv()
        if r is not None:
            seen += 1
            assert d.datalink.range_to_usv() is None
        if d.laser.latest() is not None:
            assert d.laser.latest() is None
    assert seen >= 1


def check_observe_is_stamped_with_the_frame_time(harness: Harness):
    d = harness.drivers
    prev = -math.inf
    for _ in range(30):
        harness.step()
        t_frame, _ = d.detector.detections()
        obs = d.observe()
        assert isinstance(obs, Observation)
        assert obs.t_s == t_frame and obs.t_s >= prev
        prev = obs.t_s


def check_pod_follows_its_command_and_settles(harness: Harness):
    d = harness.drivers
    _, fb0 = d.pod.feedback()
    target_yaw = float(fb0.yaw_rad) + 10 * DEG
    d.pod.command(PodCommand(3 * DEG, target_yaw, 20 * DEG, 20 * DEG))
    settled_fb = None
    for _ in range(harness.settle_ticks):
        harness.step()
        _, fb = d.pod.feedback()
        if fb.settled:
            settled_fb = fb
            break
    assert settled_fb is not None
    # feedback carries measurement noise (0.71 deg in the simulator): within a few sigma
    assert abs(math.remainder(settled_fb.yaw_rad - target_yaw, 2 * math.pi)) < 4 * DEG
    assert abs(settled_fb.pitch_rad - 3 * DEG) < 4 * DEG
    assert settled_fb.hfov_rad == pytest.approx(20 * DEG, rel=0.01)


def check_apply_sends_both_commands(harness: Harness):
    d = harness.drivers
    cmd = UsvCommand(0.0, np.array([100.0, 0.0, 0.0]), 0.0, 0.01, 100.0)
    for _ in range(5):
        d.apply(_command(2 * DEG, 0.0), cmd)
        harness.step()
        d.apply(_command(2 * DEG, 0.0), None)
    _, fb = d.pod.feedback()
    _check_feedback(fb)


def _aim_at_usv(world: Any, offset_yaw_rad: float = 0.0) -> PodCommand:
    """Pod angles (body frame, pitch down / yaw left) toward the USV's true position."""
    from auslun_core.frames import R_L_B

    d_B = R_L_B(*world.uav_attitude_rad).T @ (np.asarray(world.usv_position_m) - np.asarray(world.uav_position_m))
    yaw = math.atan2(d_B[1], d_B[0]) + offset_yaw_rad
    pitch = math.atan2(-d_B[2], math.hypot(d_B[0], d_B[1]))
    return PodCommand(pitch, yaw, 3 * DEG, 30 * DEG, laser_on=True)


def check_laser_ranges_only_when_aligned_and_settled(harness: Harness):
    d, world = harness.drivers, harness.world
    assert world is not None
    # pointed 25 deg away from the USV, with the laser on: nothing to range on open water
    d.pod.command(_aim_at_usv(world, 25 * DEG))
    for _ in range(harness.settle_ticks):
        harness.step()
        if d.pod.feedback()[1].settled:
            break
    for _ in range(15):
        harness.step()
        assert d.laser.latest() is None
    # a 25 deg slew onto the USV at 30 deg/s: no return while moving, returns once settled on it
    d.pod.command(_aim_at_usv(world))
    returns: list[float] = []
    for _ in range(harness.settle_ticks + 40):
        harness.step()
        fb = d.pod.feedback()[1]
        r = d.laser.latest()
        if r is not None:
            assert fb.settled, "a laser return while the pod reports itself off its command"
            returns.append(r[1])
        if len(returns) >= 2:
            break
    assert len(returns) >= 2, "no laser return with the pod settled on the USV"
    true_range = float(np.linalg.norm(np.asarray(world.usv_position_m) - np.asarray(world.uav_position_m)))
    assert all(abs(r - true_range) < 15.0 for r in returns), (returns, true_range)


def check_datalink_ranges_are_quantized(harness: Harness):
    d, world = harness.drivers, harness.world
    q = world.params.noise.datalink_quantum_m
    got: list[float] = []
    for _ in range(60):
        harness.step()
        r = d.datalink.range_to_usv()
        if r is not None:
            got.append(r[1])
    assert len(got) >= 3
    assert all(abs(r / q - round(r / q)) < 1e-6 for r in got), (got, q)
    assert len({round(r / q) for r in got}) <= 3  # a docked USV: the same few bins


#: every check of the contract, in order
CHECKS: list[Callable[[Harness], None]] = [
    check_drivers_have_the_protocol_methods,
    check_every_call_is_time_stamped_and_times_never_decrease,
    check_ranges_are_returned_once_per_arrival,
    check_observe_is_stamped_with_the_frame_time,
    check_pod_follows_its_command_and_settles,
    check_apply_sends_both_commands,
    check_laser_ranges_only_when_aligned_and_settled,
    check_datalink_ranges_are_quantized,
]

"""The operator's actions through the camera view: designation (-> TRACK_TARGET on the designated
vessel) and manual pod control (MANUAL, resume where the mode stood), on a scripted noise-free
world and on the simulator."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auslun_core.camera import vfov_from_hfov
from auslun_core.frames import R_L_C
from auslun_core.mission import Mission
from auslun_core.observation import Detection, Identity, Observation, PodCommand, PodFeedback
from auslun_core.planning.rings import RingPlanner
from auslun_core.sim.runner import Simulator
from auslun_core.sim.scenario import load_scenario
from auslun_core.supervision.modes import RESUMABLE_MODES, TRANSITIONS, Mode, OperatorCommand, Trigger
from auslun_core.supervision.pointing import line_of_sight_L
from auslun_core.supervision.run import FrameUnknown
from auslun_core.supervision.supervisor import Supervisor, SupervisorParams

DEG = math.pi / 180


class World:
    """Noise-free: pod feedback = last command, vessels seen exactly where they are; ``decoy``
    is a second vessel the detector takes for the target."""

    def __init__(self, target_xy=(700.0, 60.0), decoy_xy=None) -> None:
        self.t = 0.0
        self.uav = np.array([0.0, 0.0, 7.5])
        self.cmd = PodCommand(0.02, 0.0, 10 * DEG, 20 * DEG)
        self.vessels = [(np.array([*target_xy, 0.0]), Identity.TARGET, True)]
        if decoy_xy is not None:
            self.vessels.append((np.array([*decoy_xy, 0.0]), Identity.TARGET, False))
        self.laser_dead = False
        self.slewing = 0  # frames whose feedback says the pod is not at its command (moved by the test)

    def _detect(self, p, identity):
        hfov = self.cmd.hfov_rad
        vfov = vfov_from_hfov(hfov, 16 / 9)
        pc = R_L_C(self.cmd.pitch_rad, self.cmd.yaw_rad).T @ (p - self.uav)
        if pc[0] <= 0:
            return None
        u = -(pc[1] / pc[0]) / math.tan(hfov / 2)
        v = (-pc[2] / pc[0]) / math.tan(vfov / 2)
        if abs(u) > 1 or abs(v) > 1:
            return None
        return Detection(identity, 0.97, u, v, 10.0 / (2 * pc[0] * math.tan(hfov / 2)))

    def observe(self) -> Observation:
        self.t = round(self.t + 0.1, 6)
        dets, laser = [], None
        for p, ident, real in self.vessels:
            d = self._detect(p, ident)
            if d is None:
                continue
            dets.append(d)
            if (real and self.cmd.laser_on and not self.laser_dead and abs(self.t - round(self.t)) < 1e-6
                    and math.hypot(d.u, d.v) < 0.05):
                laser = float(np.linalg.norm(p - self.uav))
        at = self.slewing <= 0
        self.slewing -= 1
        fb = PodFeedback(self.cmd.pitch_rad, self.cmd.yaw_rad, self.cmd.hfov_rad, at, at, True)
        return Observation(self.t, self.uav.copy(), (0.0, 0.0, 0.0), fb, tuple(dets), laser)

    def apply(self, a) -> None:
        c = a.pod
        self.cmd = PodCommand(c.pitch_rad, c.yaw_rad, min(max(c.hfov_rad, 2.36 * DEG), 63.49 * DEG),
                              c.max_rate_rad_s, c.laser_on)

    def look_at(self, p, hfov=5 * DEG) -> None:
        d = p - self.uav
        self.cmd = PodCommand(math.atan2(-d[2], math.hypot(d[0], d[1])), math.atan2(d[1], d[0]), hfov, 20 * DEG)


def make(**kw):
    m = Mission(name="t", polygon_xy_m=((300.0, -300.0), (900.0, -300.0), (900.0, 300.0), (300.0, 300.0)))
    sup = Supervisor(RingPlanner("fixed").plan(m), SupervisorParams(dock_xy_m=(60.0, -30.0)))
    return sup, World(**kw)


def step(sup, w, *commands):
    a = sup.step(w.observe(), tuple(commands))
    w.apply(a)
    return a


def run_until(sup, w, pred, limit_s):
    events = []
    t_end = w.t + limit_s
    while w.t < t_end:
        a = step(sup, w)
        events.extend(a.events)
        if pred(sup):
            return events
    raise AssertionError(f"not reached in {limit_s} s; mode {sup.mode}; {[e.reason for e in events][-4:]}")


def designation(obs: Observation, det: Detection, identity="target", radius=1 * DEG, reason="the red hull"):
    los = line_of_sight_L(obs, det, 16 / 9)
    return OperatorCommand("designate", identity=identity, line_of_sight=tuple(float(x) for x in los),
                           radius_rad=radius, reason=reason)


# ----------------------------------------------------------------------------- the table
def test_manual_is_entered_from_every_mode_in_flight_and_left_by_abort_or_designation():
    assert Mode.MANUAL in RESUMABLE_MODES.union({Mode.MANUAL})
    for m in RESUMABLE_MODES:
        assert TRANSITIONS[m][Trigger.MANUAL] is Mode.MANUAL
    assert TRANSITIONS[Mode.MANUAL] == {Trigger.TARGET_DESIGNATED: Mode.TRACK_TARGET, Trigger.ABORT: Mode.ABORTED}
    assert Mode.IDLE not in RESUMABLE_MODES and Mode.MANUAL not in RESUMABLE_MODES


def test_command_validation():
    with pytest.raises(ValueError, match="identity"):
        OperatorCommand("designate", identity="whale", line_of_sight=(1.0, 0.0, 0.0), radius_rad=0.01)
    with pytest.raises(ValueError, match="line_of_sight"):
        OperatorCommand("designate", identity="target", line_of_sight=(1.0, 1.0, 0.0), radius_rad=0.01)
    with pytest.raises(ValueError, match="radius_rad"):
        OperatorCommand("designate", identity="usv", line_of_sight=(1.0, 0.0, 0.0), radius_rad=0.0)
    with pytest.raises(ValueError, match="yaw_rate_rad_s"):
        OperatorCommand("pod", yaw_rate_rad_s=math.nan)


# ----------------------------------------------------------------------------- manual pod control
def test_manual_rates_are_integrated_limited_and_stop_without_commands():
    sup, w = make(target_xy=(5000.0, 5000.0))  # never in view: the search goes on
    step(sup, w, OperatorCommand("start"))
    run_until(sup, w, lambda s: s.scan.cursor.phase == "sweep" and s.scan.cursor.issued, 60)
    yaw0 = w.cmd.yaw_rad
    a = step(sup, w, OperatorCommand("pod", yaw_rate_rad_s=10 * DEG, reason="look left"))
    assert sup.mode is Mode.MANUAL
    ev = [e for e in a.events if e.kind == "mode"]
    assert ev and ev[0].data == {"from": "SEARCH", "to": "MANUAL", "trigger": "manual"} and "look left" in ev[0].reason
    for _ in range(10):  # 1 s of commands at 10 Hz
        step(sup, w, OperatorCommand("pod", yaw_rate_rad_s=10 * DEG))
    assert w.cmd.yaw_rad - yaw0 == pytest.approx(10 * DEG, abs=0.2 * DEG)
    for _ in range(20):  # no command: the rate holds 0.5 s, then the pod stops
        step(sup, w)
    assert w.cmd.yaw_rad - yaw0 == pytest.approx(15 * DEG, abs=0.2 * DEG)
    step(sup, w, OperatorCommand("pod", yaw_rate_rad_s=500 * DEG, hfov_rate_rad_s=-100 * DEG))
    step(sup, w)
    assert w.cmd.yaw_rad - yaw0 == pytest.approx(17 * DEG, abs=0.2 * DEG)  # limited to the pod's 20 deg/s
    a = step(sup, w, OperatorCommand("pod", pitch_rad=2.0, hfov_rad=1 * DEG))
    assert w.cmd.pitch_rad == pytest.approx(90 * DEG) and w.cmd.hfov_rad == pytest.approx(sup.params.hfov_min_rad)
    assert any(e.kind == "manual" for e in a.events)


def test_resume_returns_to_search_and_the_plan_resumes_where_it_stood():
    sup, w = make(target_xy=(5000.0, 5000.0))
    step(sup, w, OperatorCommand("start"))
    run_until(sup, w, lambda s: s.scan.cursor.phase == "sweep" and s.scan.cursor.issued, 300)
    step(sup, w)
    index, done = sup.scan.cursor.index, sup.scan.progress
    step(sup, w, OperatorCommand("pod", yaw_rate_rad_s=-15 * DEG))
    resume_yaw = sup.scan.cursor.resume_yaw_rad
    assert sup.mode is Mode.MANUAL and resume_yaw is not None
    for _ in range(30):
        step(sup, w, OperatorCommand("pod", yaw_rate_rad_s=-15 * DEG))
    assert sup.scan.cursor.index == index and sup.scan.progress == done  # the plan did not move meanwhile
    a = step(sup, w, OperatorCommand("resume", reason="done looking"))
    ev = [e for e in a.events if e.kind == "mode"]
    assert sup.mode is Mode.SEARCH and ev[0].data == {"from": "MANUAL", "to": "SEARCH", "trigger": "resume"}
    assert sup.scan.cursor.index == index and a.pod.yaw_rad == pytest.approx(resume_yaw)  # body yaw 0
    seg = sup.plan.segments[index]
    lo, hi = sorted((seg.yaw_start_rad, seg.yaw_end_rad))
    assert lo <= resume_yaw <= hi
    a = step(sup, w, OperatorCommand("resume"))
    assert any("resume ignored" in e.reason for e in a.events)


def test_manual_from_track_target_keeps_the_estimator_running_then_resumes_tracking():
    sup, w = make()
    step(sup, w, OperatorCommand("start"))
    run_until(sup, w, lambda s: s.mode is Mode.CONFIRM, 300)
    frames = sup.target.counters["frames"]
    step(sup, w, OperatorCommand("pod", pitch_rate_rad_s=1 * DEG))
    assert sup.mode is Mode.MANUAL
    for _ in range(10):
        step(sup, w, OperatorCommand("pod", pitch_rate_rad_s=0.1 * DEG))
    assert sup.target.counters["frames"] == frames + 11
    step(sup, w, OperatorCommand("resume"))
    assert sup.mode is Mode.CONFIRM
    run_until(sup, w, lambda s: s.mode is Mode.ACQUIRE_USV, 60)


def test_abort_from_manual():
    sup, w = make()
    step(sup, w, OperatorCommand("start"))
    step(sup, w, OperatorCommand("pod", yaw_rate_rad_s=DEG))
    step(sup, w, OperatorCommand("abort"))
    assert sup.mode is Mode.ABORTED
    a = step(sup, w, OperatorCommand("pod", yaw_rate_rad_s=DEG))
    assert sup.mode is Mode.ABORTED and any("ignored" in e.reason for e in a.events)


# ----------------------------------------------------------------------------- designation
def test_designation_from_manual_tracks_the_designated_vessel_not_the_nearest():
    sup, w = make(target_xy=(700.0, 60.0), decoy_xy=(700.0, 30.0))
    step(sup, w, OperatorCommand("start"))
    step(sup, w, OperatorCommand("pod", yaw_rate_rad_s=0.0))
    mid = np.array([700.0, 40.0, 0.0])  # the decoy nearer the centre: the automatic choice
    w.look_at(mid)
    step(sup, w, OperatorCommand("pod", pitch_rad=w.cmd.pitch_rad, yaw_rad=w.cmd.yaw_rad, hfov_rad=5 * DEG))
    obs = w.observe()
    dets = sorted(obs.detections, key=lambda d: d.u)  # u right: the target (y 60, to the left) first
    assert len(dets) == 2
    target_det = dets[0]
    w.apply(sup.step(obs))
    t0 = w.t
    a = step(sup, w, designation(obs, target_det))
    assert sup.mode is Mode.TRACK_TARGET and w.t - t0 < 2.0
    mode_ev = [e for e in a.events if e.kind == "mode"][0]
    assert mode_ev.data["trigger"] == "target_designated" and "the red hull" in mode_ev.reason
    run_until(sup, w, lambda s: s.mode is Mode.CONFIRM, 40)
    run_until(sup, w, lambda s: s.mode is Mode.ACQUIRE_USV, 60)
    err = np.hypot(*(sup.target_estimate.x[:2] - w.vessels[0][0][:2]))
    assert err < 5.0  # the designated vessel was localised, not the decoy 30 m away


def test_designation_in_search_overrides_a_false_target_exclusion():
    sup, w = make()
    w.laser_dead = True
    step(sup, w, OperatorCommand("start"))
    run_until(sup, w, lambda s: s.mode is Mode.TRACK_TARGET, 300)
    run_until(sup, w, lambda s: s.mode is Mode.SEARCH, 40)
    assert sup.false_targets
    w.laser_dead = False
    w.look_at(w.vessels[0][0])
    obs = w.observe()
    det = next(d for d in obs.detections if d.identity is Identity.TARGET)
    a = sup.step(obs)
    assert sup.mode is Mode.SEARCH  # excluded: not taken by itself
    w.apply(a)
    w.look_at(w.vessels[0][0])
    w.slewing = 1  # the pod, moved by the test, is not where the search commanded it
    a = step(sup, w, designation(obs, det, reason="that one is real"))
    assert sup.mode is Mode.TRACK_TARGET
    run_until(sup, w, lambda s: s.mode is Mode.CONFIRM, 20)


def test_designation_waits_then_drops_and_is_ignored_where_it_does_not_apply():
    sup, w = make()
    step(sup, w, OperatorCommand("start"))
    obs = w.observe()
    away = Detection(Identity.TARGET, 1.0, -0.95, 0.95, 0.01)  # a corner near the UAV: water only
    w.apply(sup.step(obs, (OperatorCommand("pod"),)))  # MANUAL: the pod looks nowhere near the target
    events = []
    events += step(sup, w, designation(obs, away)).events
    for _ in range(35):
        events += step(sup, w).events
    assert sup.mode is Mode.MANUAL
    assert any(e.kind == "designation" and "dropped" in e.reason for e in events)
    a = step(sup, w, designation(obs, away, identity="usv"))
    assert any(e.kind == "designation" and e.data["accepted"] is False for e in a.events)


# ----------------------------------------------------------------------------- the simulator
def test_on_the_simulator_a_box_drawn_on_a_frame_tracks_that_vessel_within_2_s():
    rng = np.random.default_rng(3)
    sim = Simulator(load_scenario("corridor", rng), 3)
    run = sim.run
    sim.tick()
    sim.tick()
    world = sim.world
    sim.command(OperatorCommand("pod"))
    sim.tick()
    assert run.supervisor.mode is Mode.MANUAL
    d = np.asarray(world.target_position_m) - np.asarray(run._obs.uav_position_m)
    yaw = math.atan2(d[1], d[0]) - run._obs.uav_attitude_rad[2]
    pitch = math.atan2(-d[2], math.hypot(d[0], d[1]))
    sim.command(OperatorCommand("pod", pitch_rad=pitch, yaw_rad=yaw, hfov_rad=4 * DEG))
    frame = None
    for _ in range(100):
        sim.tick()
        obs = run._obs
        dets = [x for x in obs.detections if x.identity is Identity.TARGET and x.confidence > 0.5]
        if dets:
            frame = (obs.t_s, dets[0])
            break
    assert frame is not None, "the target never came into view"
    for _ in range(3):  # the console draws a frame a moment ago
        sim.tick()
    t_frame, det = frame
    with pytest.raises(FrameUnknown):
        run.designate(t_frame - 60.0, "target", det.u, det.v, det.width, det.width)
    with pytest.raises(FrameUnknown):  # between two frames: exact by default
        run.designate(t_frame + 0.04, "target", det.u, det.v, det.width, det.width)
    assert run.observation_at(t_frame + 0.04, 0.3) is run.observation_at(t_frame)  # the nearest within 0.3 s
    with pytest.raises(ValueError, match="box.width"):
        run.designate(t_frame, "target", det.u, det.v, 0.0, det.width)
    t0 = sim.t_s
    run.designate(t_frame, "target", det.u, det.v, 1.4 * det.width, 1.4 * det.width * 16 / 9 / 3, "drawn box")
    while run.supervisor.mode is not Mode.TRACK_TARGET and sim.t_s - t0 < 5:
        sim.tick()
    assert run.supervisor.mode is Mode.TRACK_TARGET
    assert sim.t_s - t0 < 2.0
    print(f"designation -> TRACK_TARGET in {sim.t_s - t0:.2f} s of mission time")

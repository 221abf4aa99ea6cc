"""The simulated world: pod dynamics and chi flags, USV response, datalink, laser, detector
statistics over seeded frames, fault intervals, determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auslun_core.frames import wrap_angle_rad
from auslun_core.mission import load_mission
from auslun_core.observation import Identity, Observation, PodCommand, UsvCommand
from auslun_core.params import HFOV_MAX_DEG, HFOV_MIN_DEG
from auslun_core.sim.drivers import sim_driver_set
from auslun_core.sim.scenario import DockRegion, FaultKind, FaultSpec, Scenario, VesselSpec
from auslun_core.sim.world import FaultRate, World, WorldParams

DEG = math.pi / 180
DT = 0.1
CLEAN = WorldParams(random_faults=())
STILL = WorldParams(random_faults=(), uav_position_jitter_m=0.0)  # hover position jitter moves the image point
MISSION = load_mission("yas")
DOCK = (52.0, -30.0)


def _scenario(target=(500.0, 0.0), velocity=(0.0, 0.0), dock=DOCK, dock_radius=0.0, traffic=(), faults=(),
              duration=600.0) -> Scenario:
    return Scenario(mission=MISSION, target_xy_m=target, dock=DockRegion(dock[0], dock[1], dock_radius),
                    target_velocity_m_s=velocity, traffic=tuple(traffic), faults=tuple(faults), duration_s=duration)


def _world(seed: int = 0, params: WorldParams = CLEAN, **kw) -> World:
    return World(_scenario(**kw), params, np.random.default_rng(seed))


def _aim(xy, uav=(0.0, 0.0, 7.5)) -> tuple[float, float]:
    """(pitch down, yaw left) from the nominal hover point to a point on the water."""
    dx, dy = xy[0] - uav[0], xy[1] - uav[1]
    return math.atan2(uav[2], math.hypot(dx, dy)), math.atan2(dy, dx)


def _hfov_for_width(width: float, depth_m: float, length_m: float) -> float:
    return 2 * math.atan(length_m / (2 * depth_m * width))


def _settle(world: World, pitch: float, yaw: float, hfov: float, *, laser: bool = False,
            rate: float = 20 * DEG, max_ticks: int = 600) -> None:
    world.command_pod(PodCommand(pitch, yaw, hfov, rate, laser))
    for _ in range(max_ticks):
        world.advance(DT)
        if world.pod_feedback.settled:
            return
    raise AssertionError("pod did not settle")


def _usv_cmd(t: float, heading: float) -> UsvCommand:
    return UsvCommand(t, np.zeros(3), heading, 0.01, 100.0)


# --------------------------------------------------------------------------- pod
def test_pod_moves_at_most_rate_dt_per_axis_and_reaches_the_command():
    w = _world()
    p0, y0, _ = w.pod_true
    cmd = PodCommand(20 * DEG, 60 * DEG, 30 * DEG, 15 * DEG)
    w.command_pod(cmd)
    step = 15 * DEG * DT
    prev = w.pod_true
    flags = []
    for _ in range(45):
        w.advance(DT)
        cur = w.pod_true
        assert abs(cur[0] - prev[0]) <= step + 1e-12
        assert abs(wrap_angle_rad(cur[1] - prev[1])) <= step + 1e-12
        fb = w.pod_feedback
        flags.append((fb.at_pitch, fb.at_yaw))
        prev = cur
    assert w.pod_true[0] == cmd.pitch_rad and w.pod_true[1] == pytest.approx(cmd.yaw_rad, abs=1e-15)
    # pitch (15 deg to go) arrives at tick 10, yaw (60 deg) at tick 40
    assert flags[8] == (False, False) and flags[9] == (True, False)
    assert flags[38] == (True, False) and flags[39] == (True, True)
    assert (p0, y0) == (5 * DEG, 0.0)


def test_pod_rate_is_capped_by_the_pod_limit():
    w = _world()
    w.command_pod(PodCommand(5 * DEG, 90 * DEG, 30 * DEG, 100 * DEG))
    w.advance(DT)
    assert w.pod_true[1] == pytest.approx(20 * DEG * DT, abs=1e-12)


def test_pod_yaw_goes_the_short_way_round():
    w = _world(params=WorldParams(random_faults=(), pod_initial_yaw_rad=170 * DEG))
    w.command_pod(PodCommand(5 * DEG, -170 * DEG, 30 * DEG, 20 * DEG))
    for _ in range(10):
        w.advance(DT)
    assert w.pod_true[1] == pytest.approx(-170 * DEG)
    assert w.pod_feedback.at_yaw


def test_chi_flag_holds_within_tolerance_before_arrival():
    w = _world()
    w.command_pod(PodCommand(5 * DEG, 1 * DEG, HFOV_MAX_DEG * DEG, 0.1 * DEG))  # 0.01 deg per tick
    first = None
    for k in range(1, 120):
        w.advance(DT)
        if first is None and w.pod_feedback.at_yaw:
            first = k
            assert abs(1 * DEG - w.pod_true[1]) <= 0.02 * DEG + 1e-12
    assert first is not None and 97 <= first <= 99


def test_zoom_moves_at_a_constant_rate_in_log_hfov():
    w = _world()
    lo, hi = HFOV_MIN_DEG * DEG, HFOV_MAX_DEG * DEG
    assert w.pod_true[2] == pytest.approx(hi)
    w.command_pod(PodCommand(5 * DEG, 0.0, lo, 20 * DEG))
    ratio = math.exp(-math.log(hi / lo) / 4.0 * DT)
    prev = hi
    for k in range(1, 41):
        w.advance(DT)
        h = w.pod_true[2]
        assert h == pytest.approx(prev * ratio, rel=1e-9)
        if k == 20:
            assert h == pytest.approx(math.sqrt(lo * hi), rel=1e-9)
            assert not w.pod_feedback.at_zoom
        prev = h
    assert w.pod_true[2] == pytest.approx(lo, rel=1e-12) and w.pod_feedback.at_zoom
    assert w.pod_feedback.hfov_rad == pytest.approx(lo, rel=1e-12)
    # commands beyond the limits are clamped
    w.command_pod(PodCommand(5 * DEG, 0.0, 1 * DEG, 20 * DEG))
    w.advance(DT)
    assert w.pod_true[2] == pytest.approx(lo) and w.pod_feedback.settled


def test_feedback_carries_the_bearing_noise():
    w = _world(seed=3)
    _settle(w, 3 * DEG, 40 * DEG, 10 * DEG)
    dp, dy = [], []
    for _ in range(2000):
        w.advance(DT)
        fb = w.pod_feedback
        dp.append(fb.pitch_rad - w.pod_true[0])
        dy.append(wrap_angle_rad(fb.yaw_rad - w.pod_true[1]))
    for d in (np.array(dp), np.array(dy)):
        assert abs(d.mean()) < 0.05 * DEG
        assert 0.66 * DEG < d.std() < 0.76 * DEG


def test_stabilised_line_of_sight_ignores_the_attitude_jitter():
    # at the narrowest zoom a 0.05 deg attitude jitter would move the image point by ~0.04;
    # without position jitter only the 0.003 box jitter remains
    w = _world(seed=4, params=STILL)
    pitch, yaw = _aim((500.0, 0.0))
    _settle(w, pitch, yaw, HFOV_MIN_DEG * DEG)
    us, vs = [], []
    for _ in range(300):
        w.advance(DT)
        att = w.uav_attitude_rad
        assert att != (0.0, 0.0, 0.0)
        for d in w.detections:
            if d.identity is Identity.TARGET and abs(d.u) < 0.2:
                us.append(d.u)
                vs.append(d.v)
    assert len(us) > 250
    assert np.std(us) < 0.0036 and np.std(vs) < 0.0036
    assert abs(np.mean(us)) < 0.003 and abs(np.mean(vs)) < 0.003


def test_feedback_stays_sane_at_nadir():
    w = _world(seed=5)
    _settle(w, 90 * DEG, 30 * DEG, 30 * DEG)
    for _ in range(100):
        w.advance(DT)
        fb = w.pod_feedback
        assert abs(fb.pitch_rad - 90 * DEG) < 4 * DEG
        assert abs(wrap_angle_rad(fb.yaw_rad - 30 * DEG)) < 4 * DEG


def test_pod_angles_are_relative_to_the_body_heading():
    w = _world(seed=6, target=(0.0, 500.0), params=WorldParams(random_faults=(), uav_heading_rad=90 * DEG))
    pitch, _ = _aim((0.0, 500.0))
    _settle(w, pitch, 0.0, 10 * DEG)  # body x points north: yaw 0 looks at the target
    us = []
    for _ in range(50):
        w.advance(DT)
        us += [d.u for d in w.detections if d.identity is Identity.TARGET]
        assert abs(w.uav_attitude_rad[2] - 90 * DEG) < 0.3 * DEG
    assert len(us) > 40 and abs(np.mean(us)) < 0.01


def test_command_validation():
    w = _world()
    with pytest.raises(ValueError, match="pitch_rad"):
        w.command_pod(PodCommand(math.nan, 0.0, 0.5, 0.1))
    with pytest.raises(ValueError, match="hfov_rad"):
        w.command_pod(PodCommand(0.0, 0.0, 0.0, 0.1))
    with pytest.raises(ValueError, match="dt_s"):
        w.advance(0.0)


# --------------------------------------------------------------------------- USV
def test_usv_starts_at_rest_in_its_dock_region():
    w = World(_scenario(dock_radius=15.0), CLEAN, np.random.default_rng(5))
    p0 = w.usv_position_m
    assert math.hypot(p0[0] - DOCK[0], p0[1] - DOCK[1]) <= 15.0
    for _ in range(50):
        w.advance(DT)
    assert np.array_equal(w.usv_position_m, p0) and w.usv_speed_m_s == 0.0


def test_usv_turns_rate_limited_to_the_commanded_heading_and_reaches_cruise_speed():
    w = _world(seed=6)
    goal = float(wrap_angle_rad(w.usv_heading_rad + 150 * DEG))
    prev = w.usv_heading_rad
    for k in range(400):
        w.send_navigation(_usv_cmd(w.t_s, goal))
        w.advance(DT)
        step = abs(wrap_angle_rad(w.usv_heading_rad - prev))
        assert step <= 10 * DEG * DT + 1e-12
        if k < 100:  # 150 deg at 10 deg/s: still turning at the limit for the first 10 s
            assert step == pytest.approx(10 * DEG * DT, rel=1e-9)
        prev = w.usv_heading_rad
    assert abs(wrap_angle_rad(w.usv_heading_rad - goal)) < 0.1 * DEG
    assert w.usv_speed_m_s == pytest.approx(3.0, rel=1e-3)
    # no command for more than 5 s: it slows to a stop
    for _ in range(45):
        w.advance(DT)
    assert w.usv_speed_m_s == pytest.approx(3.0, rel=1e-3)
    for _ in range(300):
        w.advance(DT)
    assert w.usv_speed_m_s < 0.05


def test_usv_lidar_flag_once_within_range():
    w = _world(seed=7, dock=(100.0, 0.0), target=(200.0, 0.0))
    ds = sim_driver_set(w)
    reported = None
    for _ in range(900):
        ds.datalink.send_navigation(_usv_cmd(w.t_s, 0.0))
        w.advance(DT)
        if ds.datalink.lidar_acquired():
            reported = w.t_s
            break
        assert w.distance_usv_target_m > 50.0 - 3.0 * DT * 10  # not reported long after crossing
    assert reported is not None
    assert w.distance_usv_target_m <= 50.0


def test_moving_target_has_constant_velocity():
    w = _world(velocity=(1.0, -0.5))
    for _ in range(100):
        w.advance(DT)
    assert w.target_position_m == pytest.approx([510.0, -5.0, 0.0])


# --------------------------------------------------------------------------- datalink
def test_datalink_ranges_quantized_at_1_hz():
    w = _world(seed=8, dock=(1234.0, 0.0))
    ds = sim_driver_set(w)
    arrivals = []
    for _ in range(200):
        w.advance(DT)
        r = ds.datalink.range_to_usv()
        if r is not None:
            t, rng_m = r
            assert t == w.t_s
            true = float(np.linalg.norm(w.usv_position_m - w.uav_position_m))
            assert abs(rng_m / 10 - round(rng_m / 10)) < 1e-9
            assert abs(rng_m - true) <= 5.0 + 4.0
            arrivals.append(t)
        assert ds.datalink.range_to_usv() is None  # once per arrival
    assert len(arrivals) == 20
    assert np.allclose(np.diff(arrivals), 1.0)


def test_no_datalink_beyond_4_km():
    w = _world(dock=(4100.0, 0.0))
    ds = sim_driver_set(w)
    for _ in range(100):
        ds.datalink.send_navigation(_usv_cmd(w.t_s, 1.0))
        w.advance(DT)
        assert ds.datalink.range_to_usv() is None
    assert w.usv_speed_m_s == 0.0  # commands do not reach it either


# --------------------------------------------------------------------------- laser
def _laser_returns(w: World, ticks: int) -> list[tuple[float, float]]:
    ds = sim_driver_set(w)
    out = []
    for _ in range(ticks):
        w.advance(DT)
        r = ds.laser.latest()
        if r is not None:
            out.append(r)
        assert ds.laser.latest() is None
    return out


def test_laser_returns_when_on_aligned_and_settled_with_sigma_1m():
    w = _world(seed=9, target=(800.0, 0.0))
    pitch, yaw = _aim((800.0, 0.0))
    _settle(w, pitch, yaw, 3 * DEG, laser=True)
    rets = _laser_returns(w, 4000)
    assert len(rets) == 400
    assert np.allclose(np.diff([t for t, _ in rets]), 1.0)
    err = np.array([r for _, r in rets]) - math.hypot(800.0, 7.5)
    assert abs(err.mean()) < 0.15
    assert 0.9 < err.std() < 1.1


def test_laser_none_when_off_or_misaligned_or_out_of_range():
    pitch, yaw = _aim((800.0, 0.0))
    w = _world(target=(800.0, 0.0))
    _settle(w, pitch, yaw, 3 * DEG, laser=False)
    assert _laser_returns(w, 50) == []
    w = _world(target=(800.0, 0.0))
    _settle(w, pitch, yaw + 0.1 * DEG, 3 * DEG, laser=True)
    assert _laser_returns(w, 50) == []
    w = _world(target=(800.0, 0.0))
    _settle(w, pitch, yaw + 0.03 * DEG, 3 * DEG, laser=True)
    assert len(_laser_returns(w, 50)) == 5
    pitch, yaw = _aim((3100.0, 0.0))
    w = _world(target=(3100.0, 0.0))
    _settle(w, pitch, yaw, 3 * DEG, laser=True)
    assert _laser_returns(w, 50) == []


def test_laser_none_until_settled():
    pitch, yaw = _aim((800.0, 0.0))
    params = WorldParams(random_faults=(), pod_initial_pitch_rad=pitch, pod_initial_yaw_rad=yaw)
    w = _world(params=params, target=(800.0, 0.0))
    w.command_pod(PodCommand(pitch, yaw, HFOV_MIN_DEG * DEG, 20 * DEG, laser_on=True))  # zooms for 4 s
    rets = _laser_returns(w, 80)
    assert rets and min(t for t, _ in rets) >= 4.0 - 1e-9


def test_laser_ranges_the_nearest_vessel_in_the_beam():
    behind = VesselSpec(1200.0, 0.0, 0.0, 0.0, 15.0)
    w = _world(seed=10, target=(800.0, 0.0), traffic=[behind])
    pitch, yaw = _aim((800.0, 0.0))
    _settle(w, pitch, yaw, 3 * DEG, laser=True)
    rets = _laser_returns(w, 100)
    assert len(rets) == 10 and all(abs(r - 800.0) < 5.0 for _, r in rets)


# --------------------------------------------------------------------------- detector
def _target_detection_rate(width: float, frames: int, seed: int) -> tuple[float, float]:
    w = _world(seed=seed)
    pitch, yaw = _aim((500.0, 0.0))
    _settle(w, pitch, yaw, _hfov_for_width(width, math.hypot(500.0, 7.5), 10.0))
    hits, widths = 0, []
    for _ in range(frames):
        w.advance(DT)
        det = [d for d in w.detections if abs(d.u) < 0.1 and abs(d.v) < 0.1]
        hits += bool(det)
        widths += [d.width for d in det]
    return hits / frames, float(np.mean(widths)) if widths else math.nan


def test_detection_probability_rises_with_apparent_width():
    rates = {}
    for k, width in enumerate((0.03, 0.06, 0.1, 0.2)):
        rates[width], mean_width = _target_detection_rate(width, 800, seed=20 + k)
        assert mean_width == pytest.approx(width, rel=0.02)
    assert rates[0.03] < rates[0.06] < rates[0.1] <= rates[0.2] + 0.02
    assert rates[0.03] < 0.12
    assert 0.42 < rates[0.06] < 0.58
    assert rates[0.1] > 0.95 and rates[0.2] > 0.95


def test_identity_confusion_false_alarms_confidence_and_box_jitter():
    w = _world(seed=11, params=STILL)
    pitch, yaw = _aim((500.0, 0.0))
    _settle(w, pitch, yaw, _hfov_for_width(0.3, math.hypot(500.0, 7.5), 10.0))
    frames = 20000
    centred, spurious = [], 0
    for _ in range(frames):
        w.advance(DT)
        for d in w.detections:
            assert -1 <= d.u <= 1 and -1 <= d.v <= 1 and 0 <= d.confidence <= 1 and 0 < d.width <= 1
            if abs(d.u) < 0.05 and abs(d.v) < 0.05 and abs(d.width - 0.3) < 0.1:
                centred.append(d)
            else:
                spurious += 1
    wrong = [d for d in centred if d.identity is not Identity.TARGET]
    rate = len(wrong) / len(centred)
    assert 0.006 < rate < 0.014
    assert {d.identity for d in wrong} == {Identity.USV, Identity.OTHER}
    assert all(0.6 <= d.confidence <= 0.9 for d in wrong)
    conf = np.array([d.confidence for d in centred if d.identity is Identity.TARGET])
    assert conf.mean() == pytest.approx(0.95, abs=0.002) and conf.std() == pytest.approx(0.03, rel=0.1)
    u = np.array([d.u for d in centred])
    assert u.std() == pytest.approx(0.003, rel=0.15)
    assert 15 <= spurious <= 70  # false alarms at 0.002 per frame (40 expected)


def test_vessels_outside_the_image_are_not_detected():
    w = _world(seed=12, params=WorldParams(random_faults=(), false_alarm_prob=0.0))
    _settle(w, -10 * DEG, 180 * DEG, 10 * DEG)  # looking at the sky behind the UAV
    for _ in range(200):
        w.advance(DT)
        assert w.detections == ()


# --------------------------------------------------------------------------- faults
T0, T1 = 5.0, 10.0


def _in_fault(t: float) -> bool:
    return T0 <= t < T1


def _run_fault(kind: FaultKind, setup, probe, params: WorldParams = CLEAN, **kw):
    w = _world(seed=13, params=params, faults=[FaultSpec(kind, T0, T1 - T0)], **kw)
    ds = sim_driver_set(w)
    setup(w)
    inside: list = []
    outside: list = []
    while w.t_s < 15.0 - 1e-9:
        w.advance(DT)
        obs = ds.observe()
        assert w.fault_active(kind) == _in_fault(w.t_s)
        (inside if _in_fault(w.t_s) else outside).append(probe(w, obs))
    return inside, outside


def _aim_usv(hfov=28 * DEG):
    def setup(w: World) -> None:
        pitch, yaw = _aim(DOCK)
        w.command_pod(PodCommand(pitch, yaw, hfov, 20 * DEG))
    return setup


def _aim_target_laser(w: World) -> None:
    pitch, yaw = _aim((500.0, 0.0))
    w.command_pod(PodCommand(pitch, yaw, 5 * DEG, 20 * DEG, laser_on=True))


def _has_usv(w: World, obs: Observation) -> bool:
    return any(d.identity is Identity.USV for d in obs.detections)


def test_visual_loss_suppresses_usv_detections_only_in_its_interval():
    inside, outside = _run_fault(FaultKind.VISUAL_LOSS, _aim_usv(), _has_usv)
    assert not any(inside)
    assert np.mean(outside[20:]) > 0.9  # after the pod has arrived


def test_detector_dropout_suppresses_all_detections_including_false_alarms():
    params = WorldParams(random_faults=(), false_alarm_prob=1.0)
    inside, outside = _run_fault(FaultKind.DETECTOR_DROPOUT, _aim_usv(), lambda w, o: len(o.detections), params)
    assert max(inside) == 0
    assert min(outside) >= 1


def test_laser_no_return_interval():
    inside, outside = _run_fault(FaultKind.LASER_NO_RETURN, _aim_target_laser, lambda w, o: o.laser_range_m)
    assert all(r is None for r in inside)
    assert sum(r is not None for r in outside) >= 6  # settled at ~3.1 s: t = 4 s, then 10..14 s


def test_datalink_gap_drops_ranges_and_commands():
    heading = 1.0

    def probe(w: World, obs: Observation):
        if _in_fault(w.t_s):
            w.send_navigation(_usv_cmd(w.t_s, heading))
        return obs.datalink_range_m, w.usv_speed_m_s

    inside, outside = _run_fault(FaultKind.DATALINK_GAP, lambda w: None, probe)
    assert all(r is None for r, _ in inside) and all(s == 0.0 for _, s in inside)
    assert sum(r is not None for r, _ in outside) == 10
    assert all(s == 0.0 for _, s in outside)  # the commands sent in the gap never arrived


def test_outlier_bearing_offsets_the_feedback_by_3_to_6_deg():
    def probe(w: World, obs: Observation):
        return obs.pod.pitch_rad - w.pod_true[0], float(wrap_angle_rad(obs.pod.yaw_rad - w.pod_true[1]))

    inside, outside = _run_fault(FaultKind.OUTLIER_BEARING, lambda w: None, probe)
    mi, mo = np.mean(inside, axis=0), np.mean(outside, axis=0)
    assert 2.7 * DEG < math.hypot(*mi) < 6.3 * DEG
    assert math.hypot(*mo) < 0.35 * DEG
    dev = np.array(inside) - mi  # one offset for the whole interval: the rest is the usual noise
    assert dev.std() < 1.0 * DEG


def test_force_visual_loss_at_run_time():
    w = _world(seed=14)
    _aim_usv()(w)
    for _ in range(30):
        w.advance(DT)
    w.force_visual_loss(w.t_s + 1.0, 2.0)
    t_start = w.t_s + 1.0
    seen_in, seen_out = 0, 0
    for _ in range(60):
        w.advance(DT)
        usv = any(d.identity is Identity.USV for d in w.detections)
        if t_start <= w.t_s < t_start + 2.0:
            seen_in += usv
        else:
            seen_out += usv
    assert seen_in == 0 and seen_out > 30
    assert any(f.kind is FaultKind.VISUAL_LOSS for f in w.faults)


def test_random_faults_are_seeded_and_within_the_run():
    sc = _scenario(duration=1800.0)
    a = World(sc, WorldParams(), np.random.default_rng(15)).faults
    b = World(sc, WorldParams(), np.random.default_rng(15)).faults
    c = World(sc, WorldParams(), np.random.default_rng(16)).faults
    assert a == b and a != c
    kinds = {f.kind for f in a}
    assert kinds == {FaultKind.DETECTOR_DROPOUT, FaultKind.OUTLIER_BEARING}
    assert 10 < sum(f.kind is FaultKind.DETECTOR_DROPOUT for f in a) < 55  # 30 expected
    assert all(0 <= f.t_start_s < 1800.0 for f in a)
    rates = (FaultRate(FaultKind.LASER_NO_RETURN, 0.01, 3.0),)
    d = World(sc, WorldParams(random_faults=rates), np.random.default_rng(15)).faults
    assert {f.kind for f in d} == {FaultKind.LASER_NO_RETURN} and all(f.duration_s == 3.0 for f in d)


# --------------------------------------------------------------------------- determinism
def _key(obs: Observation) -> tuple:
    return (obs.t_s, tuple(obs.uav_position_m.tolist()), obs.uav_attitude_rad, obs.pod, obs.detections,
            obs.laser_range_m, obs.datalink_range_m, obs.usv_lidar_acquired, obs.link_ok)


def _stream(seed: int) -> list[tuple]:
    traffic = [VesselSpec(400.0, 50.0, 0.5, 0.0, 12.0), VesselSpec(600.0, -40.0, 0.0, 0.3, 18.0)]
    w = World(_scenario(traffic=traffic, dock_radius=15.0, duration=60.0), WorldParams(), np.random.default_rng(seed))
    ds = sim_driver_set(w)
    out = []
    for k in range(300):
        yaw = -30 * DEG + 0.5 * DEG * k
        ds.apply(PodCommand(2 * DEG, yaw, 8 * DEG, 10 * DEG, laser_on=True), _usv_cmd(w.t_s, 0.3))
        w.advance(DT)
        out.append(_key(ds.observe()))
    return out


def test_same_seed_gives_the_same_observation_stream():
    a, b, c = _stream(17), _stream(17), _stream(18)
    assert a == b
    assert a != c
    assert any(k[4] for k in a) and any(k[6] is not None for k in a)


# --------------------------------------------------------------------------- params
@pytest.mark.parametrize(("kwargs", "name"), [
    ({"pod_max_rate_rad_s": 0.0}, "pod_max_rate_rad_s"),
    ({"zoom_full_range_s": -1.0}, "zoom_full_range_s"),
    ({"detect_prob_max": 1.5}, "detect_prob_max"),
    ({"usv_heading_tau_s": math.nan}, "usv_heading_tau_s"),
    ({"pod_pitch_min_rad": 1.0, "pod_pitch_max_rad": 0.5}, "pod_pitch_min_rad"),
    ({"outlier_offset_min_rad": 0.2, "outlier_offset_max_rad": 0.1}, "outlier_offset_min_rad"),
    ({"box_center_sigma": -0.1}, "box_center_sigma"),
])
def test_world_params_validation_names_the_field(kwargs, name):
    with pytest.raises(ValueError, match=name):
        WorldParams(**kwargs)


def test_fault_rate_validation():
    with pytest.raises(ValueError, match="rate_hz"):
        FaultRate(FaultKind.DATALINK_GAP, -1.0, 1.0)
    with pytest.raises(ValueError, match="duration_s"):
        FaultRate(FaultKind.DATALINK_GAP, 1.0, 0.0)

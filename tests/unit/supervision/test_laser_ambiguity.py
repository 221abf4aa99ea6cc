"""The laser return on the target is dropped when the USV may be in the beam: by its detection
near the image centre (unless its track says the return comes from beyond it), or by its track
when its detection is missed on that frame (a drifting target the USV approached along the line
of sight was restarted on the USV's returns)."""

from __future__ import annotations

import math

import numpy as np

from auslun_core.estimation.track import TrackEstimate
from auslun_core.frames import R_L_C
from auslun_core.mission import Mission
from auslun_core.observation import Detection, Identity, Observation, PodFeedback
from auslun_core.planning.rings import RingPlanner
from auslun_core.supervision.pointing import bearing_observation
from auslun_core.supervision.supervisor import Supervisor, SupervisorParams

UAV = np.array([0.0, 0.0, 7.5])
TARGET = np.array([2500.0, 300.0, 0.0])


def _supervisor() -> Supervisor:
    m = Mission(name="t", polygon_xy_m=((300.0, -300.0), (2900.0, -300.0), (2900.0, 900.0), (300.0, 900.0)))
    return Supervisor(RingPlanner("fixed").plan(m), SupervisorParams(dock_xy_m=(60.0, -30.0)))


def _estimate(xy: np.ndarray, sigma_m: float, t_s: float = 10.0, v: tuple[float, float] = (0.0, 0.0)) -> TrackEstimate:
    x = np.array([xy[0], xy[1], 0.0, v[0], v[1], 0.0])
    P = np.diag([sigma_m**2, sigma_m**2, 0.01, 0.01, 0.01, 0.0001])
    return TrackEstimate(t_s, x, P, True, "accepted")


def _frame(usv_detected_at: tuple[float, float] | None, laser_m: float) -> Observation:
    """The pod on the target at 2.5 km (2.4 deg HFOV), the target detected at the centre."""
    d = TARGET - UAV
    yaw, pitch = math.atan2(d[1], d[0]), math.atan2(-d[2], math.hypot(d[0], d[1]))
    dets = [Detection(Identity.TARGET, 0.95, 0.0, 0.0, 0.1)]
    if usv_detected_at is not None:
        dets.append(Detection(Identity.USV, 0.95, *usv_detected_at, 0.05))
    fb = PodFeedback(pitch, yaw, math.radians(2.4))
    return Observation(10.0, UAV.copy(), (0.0, 0.0, 0.0), fb, tuple(dets), laser_m, None, False, True)


def _ambiguous(sup: Supervisor, obs: Observation) -> bool:
    bobs = bearing_observation(obs, obs.detections[0], sup.params.aspect_ratio)
    assert np.allclose(bobs.R_L_C, R_L_C(obs.pod.pitch_rad, obs.pod.yaw_rad))
    return sup._laser_ambiguous(obs, bobs)


def test_a_usv_detection_at_the_centre_makes_the_return_ambiguous() -> None:
    sup = _supervisor()
    assert _ambiguous(sup, _frame((0.01, 0.0), 2400.0))
    assert not _ambiguous(sup, _frame((0.6, 0.1), 2400.0))


def test_the_usv_track_on_the_line_of_sight_makes_the_return_ambiguous_when_its_detection_is_missed() -> None:
    sup = _supervisor()
    sup.target_estimate = _estimate(TARGET[:2], 3.0)
    on_axis = TARGET[:2] * (2420.0 / float(np.hypot(*TARGET[:2])))  # 80 m short of the target, in line
    sup.usv_estimate = _estimate(on_axis, 3.0)
    assert _ambiguous(sup, _frame(None, 2420.0))
    # carried forward at its velocity: a USV 60 m off the axis two seconds ago, now on it
    sup.usv_estimate = _estimate(on_axis + np.array([0.0, -60.0]), 3.0, t_s=8.0, v=(0.0, 30.0))
    assert _ambiguous(sup, _frame(None, 2420.0))


def test_a_usv_off_the_axis_or_behind_the_target_leaves_the_return_alone() -> None:
    sup = _supervisor()
    sup.target_estimate = _estimate(TARGET[:2], 3.0)
    along = TARGET[:2] / float(np.hypot(*TARGET[:2]))
    sup.usv_estimate = _estimate(along * 2420.0 + np.array([-along[1], along[0]]) * 80.0, 3.0)  # 80 m beside
    assert not _ambiguous(sup, _frame(None, 2520.0))
    sup.usv_estimate = _estimate(along * 2600.0, 3.0)  # 100 m beyond the target
    assert not _ambiguous(sup, _frame(None, 2520.0))
    sup.usv_estimate = None
    assert not _ambiguous(sup, _frame(None, 2520.0))


def test_a_near_usv_that_would_be_seen_and_is_not_is_not_in_the_beam() -> None:
    # 250 m out on the target's azimuth it would fill a third of the 2.4 deg view: not seen, it
    # is not there (taking it for being there dropped every laser return of three revisits)
    sup = _supervisor()
    sup.target_estimate = _estimate(TARGET[:2], 3.0)
    near = TARGET[:2] * (250.0 / float(np.hypot(*TARGET[:2])))
    sup.usv_estimate = _estimate(near, 3.0)
    assert not _ambiguous(sup, _frame(None, 2520.0))
    assert _ambiguous(sup, _frame((0.02, 0.01), 250.0))  # seen at the centre, it is


def test_a_stale_usv_estimate_says_nothing_of_the_beam() -> None:
    # the USV not tracked for 20 s (the search resumed after the target was lost): its old
    # estimate carried forward would put it anywhere
    sup = _supervisor()
    sup.target_estimate = _estimate(TARGET[:2], 3.0)
    on_axis = TARGET[:2] * (2420.0 / float(np.hypot(*TARGET[:2])))
    sup.usv_estimate = _estimate(on_axis, 3.0, t_s=-10.0)
    assert not _ambiguous(sup, _frame(None, 2420.0))


def test_a_return_at_the_usv_predicted_range_is_the_usvs_even_when_the_feedback_puts_it_off_centre() -> None:
    # drifting bay, seed 97: the USV 70 m short of the target on its line of sight, missed by
    # the detector; the frame's camera rotation comes from the pod-angle feedback, which puts
    # the USV's prediction about 1 deg off the centre of a 2.4 deg view.  A return at the USV's
    # range is the USV's; a return at the target's range is the target's
    sup = _supervisor()
    sup.target_estimate = _estimate(TARGET[:2], 3.0)
    along = TARGET[:2] / float(np.hypot(*TARGET[:2]))
    side = np.array([-along[1], along[0]])
    usv_xy = along * 2450.0 + side * 2450.0 * math.radians(1.0)
    sup.usv_estimate = _estimate(usv_xy, 4.0)
    usv_range = float(np.linalg.norm(np.r_[usv_xy, 0.0] - UAV))
    assert _ambiguous(sup, _frame(None, usv_range + 2.0))
    assert not _ambiguous(sup, _frame(None, float(np.linalg.norm(TARGET - UAV))))


def test_a_usv_seen_at_the_centre_does_not_hold_a_return_from_beyond_it() -> None:
    # turning bay, seed 602: the USV guided along the line of sight sits in front of the
    # target, 200 m short of it, its detection near the centre of every revisit's frame; the
    # returns come from 200 m beyond the USV's tracked range: the target's, not the USV's
    sup = _supervisor()
    sup.target_estimate = _estimate(TARGET[:2], 3.0)
    along = TARGET[:2] / float(np.hypot(*TARGET[:2]))
    usv_xy = along * 2320.0
    sup.usv_estimate = _estimate(usv_xy, 3.0)
    usv_range = float(np.linalg.norm(np.r_[usv_xy, 0.0] - UAV))
    target_range = float(np.linalg.norm(TARGET - UAV))
    assert not _ambiguous(sup, _frame((0.01, 0.0), target_range))
    # a return at the USV's range is the USV's
    assert _ambiguous(sup, _frame((0.01, 0.0), usv_range + 1.0))
    # without a recent track the USV's detection there keeps the return ambiguous
    sup.usv_estimate = None
    assert _ambiguous(sup, _frame((0.01, 0.0), target_range))
    # nor when the track does not place the USV at that detection (another vessel taken for it)
    sup.usv_estimate = _estimate(usv_xy + np.array([-along[1], along[0]]) * 400.0, 3.0)
    assert _ambiguous(sup, _frame((0.01, 0.0), target_range))
    # another vessel at the centre keeps it ambiguous whatever the USV's track says
    sup.usv_estimate = _estimate(usv_xy, 3.0)
    obs = _frame((0.01, 0.0), target_range)
    other = Observation(obs.t_s, obs.uav_position_m, obs.uav_attitude_rad, obs.pod,
                        obs.detections + (Detection(Identity.OTHER, 0.9, -0.01, 0.0, 0.05),), obs.laser_range_m,
                        None, False, True)
    assert _ambiguous(sup, other)

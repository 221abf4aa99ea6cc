"""The supervisory state machine (the paper's Algorithm 1).

``Supervisor.step(obs, commands)`` takes one observation and the operator's commands and
returns the pod command, the USV command and the events of the tick.  Modes and their
transitions are data (:data:`TRANSITIONS`); every transition is an event with its time and
reason.  Guards, from the paper:

* SEARCH flies the scan plan; a confident target detection -> TRACK_TARGET.
* TRACK_TARGET centres and zooms on the target (eq. pod_alignment_command, box width band)
  with the laser on; the first laser-gated estimator update -> CONFIRM.  A laser return is
  dropped when another vessel's box is on the optical axis too (the return may be its range).
* CONFIRM: the target is confirmed after ``confirm_updates`` laser-gated updates with a
  horizontal position sigma <= ``confirm_sigma_m`` -> ACQUIRE_USV.  No confident target
  detection for T_loss,t in TRACK_TARGET or CONFIRM -> SEARCH, resuming the *remaining* plan.
  TRACK_TARGET for ``target_range_timeout_s`` without one laser-gated update -> SEARCH too: the
  laser finds nothing where the detector sees a target (a false target); its direction is
  excluded from target detections until the search pass ends.
* ACQUIRE_USV points the pod at the USV dock region (or, after a failed recovery, at the
  USV's predicted position); if the USV is not there, it sweeps the admissible sector at the
  range the datalink reports; a confident USV detection -> GUIDE.
* GUIDE tracks the USV (datalink range), sends n_{v->t} and psi_n every tick; no confident
  USV detection for T_loss,v -> RECOVER_USV; the USV's LiDAR flag -> HANDOFF.
* RECOVER_USV expands the FOV and runs the spiral (eqs. fov_expansion, spiral_scan) around
  the last valid direction, moved with the tracker's prediction of the USV when the track was
  still fusing bearings up to the loss (otherwise the paper's fixed centre); reacquisition ->
  GUIDE; no reacquisition within ``recovery_timeout_s`` -> ACQUIRE_USV.
* HANDOFF holds ``handoff_hold_s`` -> DONE.  The operator's abort -> ABORTED from any mode.

The operator's actions through the camera view (token-protected at the server, each an event;
their code is :mod:`auslun_core.supervision.operator_actions`):

* Designation (``designate``): a box drawn on a frame, as the line of sight in L of its centre
  in that frame's pose and an angular radius (:meth:`MissionRun.designate
  <auslun_core.supervision.run.MissionRun.designate>`).  A *target* designation is taken in
  SEARCH, TRACK_TARGET, CONFIRM and MANUAL (:data:`TARGET_DESIGNATION_MODES`); elsewhere (the
  target already confirmed, the USV under way) it is ignored with an event.  It waits up to
  ``designation_wait_s`` for a confident target detection whose line of sight is within the
  radius (the nearest one, the false-target exclusions not applied), then -> TRACK_TARGET
  (``target_designated``) on it: the scan is interrupted where it stood (SEARCH), the target
  track starts afresh on the designated vessel (in TRACK_TARGET or CONFIRM another vessel's
  track is dropped), MANUAL is left without its resume point.  For ``designation_hold_s``
  after the match only detections within the radius of the designated direction (followed
  frame to frame) are the target's.  A *USV* designation (ACQUIRE_USV, GUIDE, RECOVER_USV:
  :data:`USV_DESIGNATION_MODES`) changes no mode by itself: for ``designation_hold_s`` after
  its match only USV detections in its direction count, so the modes' own guards (USV detected,
  reacquired) act on the designated vessel.  A designation no detection matched in time is
  dropped with an event.
* Manual pod control (``pod``): from any mode in flight (:data:`RESUMABLE_MODES`) -> MANUAL.
  The pod follows the operator: rates (limited to ``pod_rate_rad_s``; the HFOV within its
  bounds, the pitch within
  :data:`~auslun_core.supervision.operator_actions.MANUAL_PITCH_RANGE_RAD`) integrated from the
  pod's angles at the entry, each applying ``manual_rate_hold_s`` after its command, or absolute targets.
  The estimators keep running (the target's in the search and target modes, the USV's, with
  the target predicted, once the USV is being sought; the USV keeps its navigation commands
  when it had them).  Entering from SEARCH interrupts the scan as a detection does.
* ``resume``: MANUAL -> the mode it was entered from, the scan plan resuming where it stood
  (the executor's cursor, a half image back); the left mode's loss and range timers restart.

Pod alignment integrates the image error on the previous command (theta* = theta_cmd +
g alpha) while the pod is at that command (its chi flags), rather than on the angle feedback,
whose noise would otherwise shake the pod; while the pod is still slewing, the feedback is
the base (integrating on a command the pod has not reached would wind up).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from auslun_core.camera import widest_hfov_rad
from auslun_core.estimation import BearingObservation, NoiseParams, RangeSource, TrackerParams, VesselTracker
from auslun_core.estimation.imm import IMMParams
from auslun_core.estimation.track import TrackEstimate, carried, mean_bearing
from auslun_core.mission import VesselParams
from auslun_core.observation import Actions, Detection, Event, Identity, Observation, PodCommand, UsvCommand
from auslun_core.planning.rings import ScanPlan
from auslun_core.supervision.executor import ScanExecutor
from auslun_core.supervision.guidance import Intercept, intercept_command
from auslun_core.supervision.modes import (
    INITIAL_MODE,
    TERMINAL_MODES,
    TRANSITIONS,
    Mode,
    OperatorCommand,
    OperatorKind,
    Trigger,
)
from auslun_core.supervision.operator_actions import OperatorActions, _Designation, _Manual
from auslun_core.supervision.pointing import (
    CommandHistory,
    SupervisorParams,
    align_command,
    bearing_observation,
    both_in_view,
    both_in_view_command,
    camera_rotation,
    hold_command,
    line_of_sight_L,
    point_at_command,
    ring_sweep_command,
)
from auslun_core.supervision.recovery import RecoveryScan
from auslun_core.supervision.revisit import RevisitRecord, next_interval_s, revisit_due
from auslun_core.supervision.sightings import return_beyond_usv, target_near, usv_in_beam
from auslun_core.types import FloatArray


@dataclass
class Recovery:
    """One recovery episode for the record."""

    t_start: float
    kind: str
    t_end: float | None = None
    success: bool | None = None


@dataclass
class _RevisitState:
    """A revisit under way: its record, its phase (``find``, ``search``, ``track``,
    ``return``) and when the phase began; the local search's scan; the predicted target
    position when the target was found (for the correction the updates made)."""

    record: RevisitRecord
    phase: str
    t_phase: float
    scan: RecoveryScan | None = None
    predicted_xy_m: FloatArray | None = None
    return_by_s: float = math.inf  # the USV must be found again by then, or its recovery starts
    seen_s: float = -math.inf  # the target's last confident detection in this revisit


class Supervisor(OperatorActions):
    """The UAV-side state machine; pure: everything comes in through :meth:`step`."""

    def __init__(self, plan: ScanPlan, params: SupervisorParams | None = None,
                 target_tracker: TrackerParams | None = None, usv_tracker: TrackerParams | None = None) -> None:
        self.params = params or SupervisorParams()
        self.plan = plan
        self.mode = INITIAL_MODE
        self.scan = ScanExecutor(plan, self.params.pod_rate_rad_s)
        default_target, default_usv = tracker_params(VesselParams())
        self.target = VesselTracker(target_tracker or default_target)
        self.usv = VesselTracker(usv_tracker or default_usv)
        self.target_estimate: TrackEstimate | None = None
        self.usv_estimate: TrackEstimate | None = None
        self.usv_command: UsvCommand | None = None
        self.recoveries: list[Recovery] = []
        #: when each track ("target", "usv") last took a measurement (mission s): the age of its estimate
        self.measured_t_s: dict[str, float] = {}
        self.revisits: list[RevisitRecord] = []
        self.intercept: Intercept | None = None  # the USV's meeting point with the target
        self._rv: _RevisitState | None = None
        self._revisit_since = math.inf  # when GUIDE started or the last revisit ended
        self._revisit_interval_s = self.params.revisit.max_interval_s  # the interval rule's (next_interval_s)
        self.laser_ambiguous = 0  # laser returns dropped: another vessel on the optical axis
        self.target_seen_in_passing = 0  # target bearing updates in GUIDE, the pod on the USV
        self._guide_refresh_t = -math.inf  # when GUIDE last refreshed the intercept (guide_refresh_s)
        self._passing: list[BearingObservation] = []  # target bearings seen in GUIDE, not yet fused
        self._passing_t = -math.inf  # when they were last fused (or the target predicted)
        self._holding_both = False  # GUIDE holds the USV and the target in one view
        self._revisits_missed = 0  # revisits in a row that did not find the target
        self._R_frame: tuple[Observation, FloatArray] | None = None  # this frame's R_L_C
        self._both_last: tuple[float, PodCommand] | None = None  # when, and its last command
        self._events: list[Event] = []
        self._last_cmd: PodCommand | None = None
        # (driver clock when issued, command): the command a late frame was taken under
        self._cmd_history = CommandHistory(maxlen=100)
        self._last_seen = -math.inf  # last confident detection of the vessel being tracked
        self._mode_t0 = 0.0
        self._recovery: RecoveryScan | None = None
        self._mask_usv_until = -math.inf
        self._last_bearing_fused = -math.inf
        self._usv_refused = 0  # USV detections the track refused since it last fused a bearing
        self._datalink_range_m: float | None = None
        self._usv_track_healthy = False
        #: in a USV recovery, (position, velocity, time) the spiral follows instead of the track
        self._dead_reckoning: tuple[FloatArray, FloatArray, float] | None = None
        self._link_ok = True
        self._pod_fault: str | None = None
        self._t = 0.0
        #: lines of sight (unit vectors in L) and angular radii excluded as false targets this pass
        self.false_targets: list[tuple[FloatArray, float]] = []
        self._manual: _Manual | None = None
        self._designation: _Designation | None = None

    # ------------------------------------------------------------------ transitions
    def _go(self, trigger: Trigger, t: float, reason: str) -> None:
        nxt = TRANSITIONS[self.mode].get(trigger)
        if trigger is Trigger.RESUME and self.mode is Mode.MANUAL and self._manual is not None:
            nxt = self._manual.left  # the history transition (modes.RESUMABLE_MODES)
        if nxt is None:
            raise RuntimeError(f"no transition {self.mode} --{trigger}-->")
        data: dict[str, object] = {"from": self.mode.value, "to": nxt.value, "trigger": trigger.value}
        self._events.append(Event(t, "mode", reason, data))
        if nxt is Mode.GUIDE and self.mode is Mode.ACQUIRE_USV:
            self._revisit_since = t
            self._revisit_interval_s = self.params.revisit.max_interval_s
        self.mode = nxt
        self._mode_t0 = t

    def _event(self, t: float, kind: str, reason: str, **data: Any) -> None:
        self._events.append(Event(t, kind, reason, dict(data)))

    # ------------------------------------------------------------------ the tick
    def step(self, obs: Observation, commands: tuple[OperatorCommand, ...] = ()) -> Actions:
        t = obs.t_s
        self._t = t
        if obs.datalink_range_m is not None:
            self._datalink_range_m = obs.datalink_range_m
        self._events = []
        for c in commands:
            self._operator(c, t, obs)
        if obs.link_ok != self._link_ok:
            self._link_ok = obs.link_ok
            self._event(t, "link", "UAV link lost: pod held, estimates stale" if not obs.link_ok
                        else "UAV link restored")
        if obs.pod_fault != self._pod_fault:
            self._pod_fault = obs.pod_fault
            self._event(t, "pod_fault", f"{obs.pod_fault}: pod and USV commands held until it is ours again"
                        if obs.pod_fault else "pod control is ours again: the mission goes on")
        if not obs.link_ok or obs.pod_fault or self.mode in TERMINAL_MODES or self.mode is Mode.IDLE:
            return Actions(self._hold(obs), None, tuple(self._events))
        if self._designation is not None:
            self._check_designation(obs)
        handler = {
            Mode.SEARCH: self._search, Mode.TRACK_TARGET: self._track_target, Mode.CONFIRM: self._track_target,
            Mode.ACQUIRE_USV: self._acquire_usv, Mode.GUIDE: self._guide, Mode.REVISIT_TARGET: self._revisit,
            Mode.RECOVER_USV: self._recover,
            Mode.HANDOFF: self._handoff, Mode.MANUAL: self._manual_step,
        }[self.mode]
        cmd = handler(obs)
        self._last_cmd = cmd
        self._cmd_history.append(obs.t_s if obs.clock_s is None else obs.clock_s, cmd)
        steering = (Mode.GUIDE, Mode.REVISIT_TARGET, Mode.RECOVER_USV)
        usv_cmd = self.usv_command if self.mode in steering or (
            self._manual is not None and self._manual.left in steering) else None
        return Actions(cmd, usv_cmd, tuple(self._events))

    def _track_event(self, est: TrackEstimate, track: str) -> None:
        """A track's lifecycle event (initialised, re-initialised with its reason) as a
        supervisor event of kind ``track``."""
        if est.updated:
            self.measured_t_s[track] = est.t_s
        if est.event is not None:
            self._event(est.t_s, "track", f"{track} track {est.event}", track=track,
                        reinitialised=est.event.startswith("re-initialised"))

    def _operator(self, c: OperatorCommand, t: float, obs: Observation) -> None:
        if c.kind is OperatorKind.ABORT:
            if self.mode not in TERMINAL_MODES:
                self._manual = self._designation = None
                self._go(Trigger.ABORT, t, "operator abort")
        elif c.kind is OperatorKind.START:
            if self.mode is Mode.IDLE:
                self._go(Trigger.START, t, "operator start")
            else:
                self._event(t, "operator", f"start ignored in {self.mode}")
        elif c.kind is OperatorKind.DESIGNATE:
            self._designate(c, t)
        elif c.kind is OperatorKind.POD:
            self._pod_command(c, t, obs)
        elif c.kind is OperatorKind.RESUME:
            self._resume(c, t)
        else:
            self._mask_usv_until = t + c.duration_s
            self._event(t, "recovery_test", f"USV detections masked for {c.duration_s:g} s (forced visual loss)",
                        duration_s=c.duration_s)
            rv = self._rv
            if rv is not None and rv.phase != "return":
                # the test is of the USV's recovery: the pod goes back to the USV now
                rv.record.outcome = rv.record.outcome or ("updated" if rv.record.updates else "interrupted")
                self._rv_phase(rv, t, "return")
                rv.return_by_s = t + self.params.usv_loss_timeout_s  # the loss is declared as in GUIDE
                self._event(t, "revisit", "revisit cut short by the recovery test: back to the USV")

    def _hold(self, obs: Observation) -> PodCommand:
        return hold_command(self._last_cmd, obs, self.params.pod_rate_rad_s)

    # ------------------------------------------------------------------ helpers
    def _excluded(self, obs: Observation, det: Detection) -> bool:
        if not self.false_targets:
            return False
        los = line_of_sight_L(obs, det, self.params.aspect_ratio)
        return any(float(np.dot(los, u)) >= math.cos(r) for u, r in self.false_targets)

    def _best(self, obs: Observation, identity: Identity) -> Detection | None:
        dets = [d for d in obs.detections if d.identity is identity and d.confidence >= self.params.confidence_min]
        designated = self._designated(obs, identity, dets)
        if designated is not None:
            dets = designated
        elif identity is Identity.TARGET and self.mode is Mode.SEARCH:
            dets = [d for d in dets if not self._excluded(obs, d)]
        if identity is Identity.USV and obs.t_s < self._mask_usv_until:
            return None
        if not dets:
            return None
        return min(dets, key=lambda d: d.u * d.u + d.v * d.v)

    def _any(self, obs: Observation, identity: Identity) -> Detection | None:
        """The vessel's detection for the estimator (the gates judge confidence)."""
        if identity is Identity.USV and obs.t_s < self._mask_usv_until:
            return None
        dets = [d for d in obs.detections if d.identity is identity]
        designated = self._designated(obs, identity, dets)
        dets = dets if designated is None else designated
        return max(dets, key=lambda d: d.confidence) if dets else None

    def _rotation(self, obs: Observation) -> FloatArray:
        """R_L_C of this frame, computed once per frame (the bearings, the target's projection
        and the shared view all need it)."""
        cached = self._R_frame
        if cached is not None and cached[0] is obs:
            return cached[1]
        R = camera_rotation(obs)
        self._R_frame = (obs, R)
        return R

    def _bearing(self, obs: Observation, det: Detection | None) -> BearingObservation:
        return bearing_observation(obs, det, self.params.aspect_ratio, self._rotation(obs))

    def _align(self, obs: Observation, det: Detection, band: tuple[float, float], laser: bool) -> PodCommand:
        base = self._cmd_history.at(obs.t_s) or self._last_cmd
        return align_command(obs, det, base, band, laser, self.params)

    def _point_at(self, obs: Observation, xy: FloatArray, radius_m: float) -> PodCommand:
        return point_at_command(obs, xy, radius_m, self._last_cmd, self.params)

    def _laser_ambiguous(self, obs: Observation, bobs: BearingObservation) -> bool:
        """Another vessel may be on the optical axis, so that the laser return may be its
        range: a detection of another vessel near the image centre (the USV's not, when its
        track says the return comes from beyond it: :func:`return_beyond_usv`), or the USV's
        track (:meth:`_usv_in_beam`) when its detection is missed on this frame."""
        tol = 2.0 * self.target.params.gates.centre_tolerance
        rng = bobs.laser_range_m
        for d in obs.detections:
            if d.identity is Identity.TARGET or math.hypot(d.u, d.v) > tol:
                continue
            if d.identity is Identity.USV and rng is not None and return_beyond_usv(
                    obs, bobs.R_L_C, self.usv_estimate, d, rng, self.params, self.target.params.noise):
                continue
            return True
        return self._usv_in_beam(obs, bobs, tol)

    def _usv_in_beam(self, obs: Observation, bobs: BearingObservation, tol: float) -> bool:
        return usv_in_beam(obs, bobs.R_L_C, self.usv_estimate, self.target_estimate, tol, self.params,
                           bobs.laser_range_m, self.target.params.noise)

    # ------------------------------------------------------------------ modes
    def _search(self, obs: Observation) -> PodCommand:
        det = self._best(obs, Identity.TARGET)
        if det is not None:
            # align from where the pod is now, not from the sweep's end-point command
            here = self.scan.pointing(obs.t_s, obs.uav_attitude_rad[2]) or (
                obs.pod.pitch_rad, obs.pod.yaw_rad, obs.pod.hfov_rad)
            self._last_cmd = PodCommand(here[0], here[1], here[2], self.params.pod_rate_rad_s, True)
            self.scan.interrupt(obs.t_s)
            self._last_seen = obs.t_s
            self._go(Trigger.TARGET_DETECTED, obs.t_s, f"target detected (confidence {det.confidence:.2f}, "
                                                 f"plan {100 * self.scan.progress:.0f} % flown)")
            return self._track_target(obs)
        cmd = self.scan.command(obs.t_s, obs.pod, obs.uav_attitude_rad[2])
        if cmd is None:
            self._go(Trigger.PLAN_COMPLETE, obs.t_s, f"search plan complete (pass {self.scan.passes + 1}) "
                                               "without a target: flying it again")
            self.scan.restart()
            self.false_targets.clear()  # a new pass looks again everywhere
            cmd = self.scan.command(obs.t_s, obs.pod, obs.uav_attitude_rad[2])
            assert cmd is not None
        return cmd

    def _step_target(self, obs: Observation) -> TrackEstimate:
        """One frame of the target track (TRACK_TARGET, CONFIRM, a revisit on the target): its
        detection and the laser range, unless another vessel sits on the optical axis too
        (the return may be its range); the track's event, and the estimate kept if valid."""
        if self._passing:
            self._fuse_passing(obs.t_s)
        bobs = self._bearing(obs, self._any(obs, Identity.TARGET))
        if bobs.laser_range_m is not None and self._laser_ambiguous(obs, bobs):
            self.laser_ambiguous += 1
            bobs = replace(bobs, laser_range_m=None)
        est = self.target.step(bobs)
        self._track_event(est, "target")
        if est.valid:
            self.target_estimate = est
        return est

    def _track_target(self, obs: Observation) -> PodCommand:
        p = self.params
        det = self._best(obs, Identity.TARGET)
        est = self._step_target(obs)
        if det is None:
            if obs.t_s - self._last_seen >= p.target_loss_timeout_s:
                self._go(Trigger.TARGET_LOST, obs.t_s, f"no confident target detection for "
                                                       f"{p.target_loss_timeout_s:g} s: "
                                                       "resuming the remaining search plan")
                return self._search(obs)
            return self._hold(obs) if self._last_cmd is None else PodCommand(
                self._last_cmd.pitch_rad, self._last_cmd.yaw_rad, self._last_cmd.hfov_rad, p.pod_rate_rad_s, True)
        self._last_seen = obs.t_s
        if self.mode is Mode.TRACK_TARGET and obs.t_s - self._mode_t0 >= p.target_range_timeout_s:
            radius = max(p.false_target_radius_rad, 0.5 * obs.pod.hfov_rad)
            self.false_targets.append((line_of_sight_L(obs, det, self.params.aspect_ratio), radius))
            self._go(Trigger.TARGET_LOST, obs.t_s, f"no laser return on the target detection in "
                                             f"{p.target_range_timeout_s:g} s: a false target, its direction "
                                             f"(radius {math.degrees(radius):.1f} deg) excluded this pass; "
                                             "resuming the remaining search plan")
            return self._search(obs)
        laser_updates = self.target.counters.get("accepted", 0)
        if self.mode is Mode.TRACK_TARGET and est.updated and est.reason == "accepted":
            self._go(Trigger.TARGET_RANGED, obs.t_s, "first laser-gated bearing-range update")
        elif (self.mode is Mode.CONFIRM and laser_updates >= p.confirm_updates and est.valid
              and est.position_sigma_m <= p.confirm_sigma_m):
            self._go(Trigger.TARGET_CONFIRMED, obs.t_s, f"target confirmed: {laser_updates} laser-gated updates, "
                                                  f"sigma {est.position_sigma_m:.1f} m")
            self._event(obs.t_s, "target", "target localised", x=float(est.x[0]), y=float(est.x[1]),
                        sigma_m=est.position_sigma_m)
            # the confirm window's velocity is not trusted (TrackerParams: forget_velocity);
            # the revisits' longer baselines estimate the drift
            self.target.forget_velocity(self.target.params.speed_prior_sigma_m_s)
            self.target_estimate = self.target.predict(obs.t_s)
            return self._acquire_usv(obs)
        return self._align(obs, det, p.target_box_band, laser=True)

    def _acquire_usv(self, obs: Observation) -> PodCommand:
        p = self.params
        det = self._best(obs, Identity.USV)
        est = self.usv.step(self._bearing(obs, self._any(obs, Identity.USV)))
        self._track_event(est, "usv")
        if est.valid:
            self.usv_estimate = est
        if det is not None:
            self._last_seen = obs.t_s
            self._go(Trigger.USV_DETECTED, obs.t_s, f"USV detected (confidence {det.confidence:.2f})")
            return self._align(obs, det, p.usv_box_band, laser=False)
        if obs.t_s - self._mode_t0 >= p.acquire_point_s and self._datalink_range_m is not None:
            return ring_sweep_command(obs, self._datalink_range_m, obs.t_s - self._mode_t0 - p.acquire_point_s, p)
        if self.usv_estimate is not None and self.usv_estimate.valid:
            return self._point_at(obs, self.usv_estimate.x[:2], 3 * self.usv_estimate.position_sigma_m + 10)
        return self._point_at(obs, np.asarray(p.dock_xy_m), p.dock_radius_m)

    def _update_usv(self, obs: Observation) -> TrackEstimate:
        est = self.usv.step(self._bearing(obs, self._any(obs, Identity.USV)))
        self._track_event(est, "usv")
        if est.updated and est.reason in ("accepted", "bearing_only"):
            self._last_bearing_fused = obs.t_s
            self._usv_refused = 0
        elif est.reason == "outlier":
            self._usv_refused += 1
        if est.valid:
            self.usv_estimate = est
        due = self.mode is not Mode.GUIDE or obs.t_s - self._guide_refresh_t >= self.params.guide_refresh_s - 1e-9
        self._target_in_passing(obs, due)
        tgt = self.target_estimate
        if due and tgt is not None and tgt.valid and est.valid:
            self._guide_refresh_t = obs.t_s
            nav, self.intercept = intercept_command(obs.t_s, carried(tgt, obs.t_s), tgt.P, carried(est, obs.t_s),
                                                    est.P, self.params.usv_cruise_speed_m_s)
            self.usv_command = UsvCommand(obs.t_s, nav.vector_m, nav.heading_rad, nav.heading_sigma_rad,
                                          nav.distance_m)
        return est

    def _target_in_passing(self, obs: Observation, due: bool) -> None:
        """While the pod is on the USV the target is predicted forward (its covariance grows
        with its motion model).  In GUIDE, while that prediction is tight (:meth:`_track_tight`),
        a target detection in the same frame near it is also a bearing of the target (no laser:
        the pod is not centred on it).  A USV approaching along the line of sight has the
        target in view for minutes.

        The bearings are fused at a guidance refresh (``guide_refresh_s``, the rate at which
        the prediction is refreshed in the other modes with the pod on the USV too) once
        ``passing_fusion_s`` has passed since the last fusion, as their mean
        (:func:`~auslun_core.estimation.track.mean_bearing`, 1/n of one bearing's angle
        variances), the tracker's gates judging it as any other, and the estimate stays at their
        mean time (a quarter of a refresh back; the intercept carries it to its frame); between
        refreshes the target is neither predicted nor updated, and each frame's detection is
        matched against the estimate carried to the frame at its velocity.  The n frames' information in one
        filter cycle instead of n: fused one by one, the in-passing bearings made the target's
        IMM (two models and their mixture) half of the mission loop's time, and fused at the
        refresh rate without averaging they left a drifting target 2.3 times less accurate
        (sqrt 5: the information of one frame in five).  Averaged over 1 s instead of 0.5 s
        they leave the drifting campaigns' target error where it was (seeds 1-100, 0-1 m/s: p95
        3.10 / 2.16 m on Yas and the corridor against 3.08 / 2.44 m) at half the filter cycles,
        the loop's largest cost in GUIDE; over 2 s the p95 grows by a quarter."""
        tight = False
        if self.mode is Mode.GUIDE and self.params.target_in_passing:
            est = self.target_estimate
            if est is not None and est.valid and (tight := self._track_tight(est)):
                det = target_near(obs, self._rotation(obs), est, self.params, self.target.params.noise, carry=True)
                if det is not None:
                    self._passing.append(self._bearing(obs, det))
        if self.mode is not Mode.GUIDE:  # the pod on the USV elsewhere (the return from a revisit,
            # a recovery): the prediction is refreshed at the same rate
            due = obs.t_s - self._passing_t >= self.params.guide_refresh_s - 1e-9
        elif due and tight and self._passing:  # the bearings seen in passing: at their own period
            due = obs.t_s - self._passing_t >= self.params.passing_fusion_s - 1e-9
        if due or (self._passing and not tight):
            self._fuse_passing(obs.t_s)

    def _fuse_passing(self, t_s: float) -> None:
        """The target bearings seen in passing since the last fusion, as their mean, or the
        target's prediction to ``t_s`` if there are none; every path that steps the target
        track calls this first (the frames must reach the tracker in time order)."""
        frames, self._passing = self._passing, []
        self._passing_t = t_s
        if frames:  # the estimate stays at the frames' mean time (a fraction of a refresh before
            # t_s): its users carry it to their frame at its velocity, and one cycle of the IMM fewer
            est = self.target.step(replace(mean_bearing(frames), laser_range_m=None, datalink_range_m=None))
            self._track_event(est, "target")
            self.target_seen_in_passing += len(frames) if est.updated else 0
        else:
            est = self.target.predict(t_s)
        if est.valid:
            self.target_estimate = est

    def _track_tight(self, tgt: TrackEstimate) -> bool:
        """The target's prediction is as tight as the guidance needs (below the revisit
        trigger's sigma): only then is a bearing without a range taken for the target's, since
        a wide prediction's gate admits look-alikes."""
        usv = self.usv_estimate
        if usv is None or not usv.valid:
            return False
        rp = self.params.revisit
        (tx, ty), (ux, uy) = tgt.x[:2].tolist(), usv.x[:2].tolist()
        return tgt.position_sigma_m <= max(rp.sigma_min_m, rp.sigma_fraction * math.hypot(tx - ux, ty - uy))

    def _target_near(self, obs: Observation, est: TrackEstimate) -> Detection | None:
        return target_near(obs, self._rotation(obs), est, self.params, self.target.params.noise)

    def _guide(self, obs: Observation) -> PodCommand:
        p = self.params
        self._update_usv(obs)
        if obs.usv_lidar_acquired:
            self._go(Trigger.LIDAR_ACQUIRED, obs.t_s, "USV reports LiDAR acquisition: handing off")
            return self._hold(obs)
        det = self._best(obs, Identity.USV)
        if det is None:
            if obs.t_s - self._last_seen >= p.usv_loss_timeout_s:
                self._go(Trigger.USV_LOST, obs.t_s, f"no confident USV detection for {p.usv_loss_timeout_s:g} s: "
                                              "local recovery")
                # follow the track's prediction only if it was fusing bearings until the loss
                return self._start_usv_recovery(obs, obs.t_s - self._last_bearing_fused <= p.usv_loss_timeout_s + 1.0)
            return self._hold(obs)
        self._last_seen = obs.t_s
        why = self._revisit_reason(obs)
        if why is not None:
            return self._start_revisit(obs, why)
        both = self._both_in_view(obs, det)
        if both is not None:
            return both
        return self._align(obs, det, p.usv_box_band, laser=False)

    def _both_in_view(self, obs: Observation, det: Detection) -> PodCommand | None:
        """The command that holds the USV and the target in one view, if the zoom allows
        (:attr:`SupervisorParams.hold_both_in_view`); an event when that starts and ends."""
        p = self.params
        if not self._holding_both and obs.t_s - self._guide_refresh_t > 1e-9:
            return None  # whether both fit is judged when the intercept is refreshed (guide_refresh_s)
        tgt, usv = self.target_estimate, self.usv_estimate
        view = None
        if p.hold_both_in_view and tgt is not None and tgt.valid and usv is not None and usv.valid:
            seen = self._target_near(obs, tgt)
            last = self._both_last
            if seen is None and self._holding_both and last is not None and obs.t_s - last[0] <= 1.0:
                return last[1]  # the target missed on a frame: hold the view (its projection is noisier)
            r_u = float(np.linalg.norm(usv.x[:3] - obs.uav_position_m))
            view = both_in_view(obs, det, r_u, tgt.x, tgt.position_sigma_m, p, target=seen, R=self._rotation(obs))
        limit = 1.0 if self._holding_both else 0.9
        holding = view is not None and view.need_rad <= limit * view.allowed_rad
        if holding != self._holding_both:
            self._holding_both = holding
            if holding and view is not None:
                self._event(obs.t_s, "pod", f"USV and target held in one view (HFOV {math.degrees(view.need_rad):.1f} "
                                            f"of at most {math.degrees(view.allowed_rad):.1f} deg)")
            else:
                self._event(obs.t_s, "pod", "USV and target no longer fit one view: the pod follows the USV")
        if not holding or view is None:
            return None
        base = self._cmd_history.at(obs.t_s) or self._last_cmd
        cmd = both_in_view_command(view, det, base, obs, p)
        self._both_last = (obs.t_s, cmd)
        return cmd

    # ------------------------------------------------------------------ revisits (pod time-sharing)
    def _revisit_reason(self, obs: Observation) -> str | None:
        if obs.t_s < self._mask_usv_until:
            return None  # never during a recovery test
        tgt, usv = self.target_estimate, self.usv_estimate
        if tgt is None or not tgt.valid or usv is None or not usv.valid:
            return None
        (tx, ty), (ux, uy) = tgt.x[:2].tolist(), usv.x[:2].tolist()
        distance = math.hypot(tx - ux, ty - uy)
        return revisit_due(obs.t_s, self._revisit_since, tgt.position_sigma_m, distance, self.params.revisit,
                           self._revisit_interval_s)

    def _start_revisit(self, obs: Observation, reason: str) -> PodCommand:
        rec = RevisitRecord(obs.t_s, reason)
        self.revisits.append(rec)
        self._rv = _RevisitState(rec, "find", obs.t_s)
        rec.phases.append((obs.t_s, "find"))
        self._event(obs.t_s, "revisit", f"revisit: {reason}", why=reason)
        self._go(Trigger.REVISIT_DUE, obs.t_s, f"pod leaves the USV to revisit the target: {reason}")
        return self._revisit(obs)

    def _rv_phase(self, rv: _RevisitState, t: float, phase: str) -> None:
        rv.phase, rv.t_phase = phase, t
        rv.record.phases.append((t, phase))

    def _target_detectable_hfov(self, obs: Observation) -> float:
        """The widest HFOV that shows the target, at its predicted range, at gamma_w of the
        image width (the planner's detectability rule)."""
        p = self.params
        tgt = self.target_estimate
        assert tgt is not None
        r = max(float(np.linalg.norm(tgt.x[:3] - obs.uav_position_m)), 1.0)
        return min(max(widest_hfov_rad(p.target_length_m, r, p.min_width_fraction), p.hfov_min_rad),
                   p.hfov_max_rad)

    def _target_point_command(self, obs: Observation) -> PodCommand:
        """At the predicted target, zoomed for its 3-sigma region but never wider than keeps the
        target detectable: a wider view shows the region, not the target (a look-alike was
        all it saw).  A region wider than that view is scanned by the local search."""
        p = self.params
        tgt = self.target_estimate
        assert tgt is not None
        cmd = point_at_command(obs, tgt.x[:2], 3.0 * tgt.position_sigma_m + 10.0, self._last_cmd, p, laser=True,
                               length_m=p.target_length_m, band=p.target_box_band)
        return replace(cmd, hfov_rad=min(cmd.hfov_rad, self._target_detectable_hfov(obs)))

    def _revisit(self, obs: Observation) -> PodCommand:
        """REVISIT_TARGET: find the target at its prediction (or search around it), take
        laser-gated updates, then find the USV again at its prediction (module docstring of
        :mod:`auslun_core.supervision.revisit`).  The USV is steered on its prediction
        throughout."""
        p, rp = self.params, self.params.revisit
        rv = self._rv
        assert rv is not None
        t = obs.t_s
        if rv.phase == "track":
            self._revisit_track_step(obs, rv)
        self._update_usv(obs)
        if obs.usv_lidar_acquired:
            self._end_revisit(rv, t, rv.record.outcome or "interrupted")
            self._go(Trigger.LIDAR_ACQUIRED, t, "USV reports LiDAR acquisition during a target revisit: handing off")
            return self._hold(obs)
        if rv.phase in ("find", "search"):
            if rv.record.t_found is not None and t - rv.record.t_found >= rp.track_s:  # found, then lost
                return self._revisit_return(obs, rv, "updated" if rv.record.updates else "no update")
            det = self._best(obs, Identity.TARGET)
            if det is not None:
                if rv.record.t_found is None:
                    rv.record.t_found = t
                    tgt = self.target_estimate
                    rv.predicted_xy_m = None if tgt is None else tgt.x[:2].copy()
                rv.seen_s = t
                self._rv_phase(rv, t, "track")
                return self._align(obs, det, p.target_box_band, laser=True)
            if rv.phase == "find" and t - rv.t_phase >= rp.find_s:
                if rp.search_s <= 0:
                    return self._revisit_return(obs, rv, "not found")
                base = self._last_cmd or self._hold(obs)
                # the FOV expansion stops where the target would no longer be detectable
                widest = max(self._target_detectable_hfov(obs), base.hfov_rad)
                rv.scan = RecoveryScan(t, base.pitch_rad, base.yaw_rad, base.hfov_rad, widest, p.recovery)
                rv.record.searched = True
                self._rv_phase(rv, t, "search")
                self._event(t, "revisit", f"target not at its predicted position after {rp.find_s:g} s: "
                                          "local search around it")
            if rv.phase == "search":
                if t - rv.t_phase >= rp.search_s:
                    return self._revisit_return(obs, rv, "not found")
                assert rv.scan is not None
                centre = self._direction_of(obs, self.target_estimate.x[:3]) if self.target_estimate else None
                pitch, yaw, hfov = rv.scan.command(t, centre)
                return PodCommand(pitch, yaw, hfov, p.recovery.rate_limit_rad_s, True)
            return self._target_point_command(obs)
        if rv.phase == "track":
            if rv.record.updates >= rp.updates:
                return self._revisit_return(obs, rv, "updated")
            found = rv.record.t_found if rv.record.t_found is not None else rv.t_phase
            if t - found >= rp.track_s:
                return self._revisit_return(obs, rv, "updated" if rv.record.updates else "no update")
            det = self._best(obs, Identity.TARGET)
            if det is not None:
                rv.seen_s = t
            elif t - rv.seen_s > rp.lost_s:  # lost again: look at its (updated) prediction
                self._rv_phase(rv, t, "find")
                return self._target_point_command(obs)
            if det is None:  # hold where it was seen (as TRACK_TARGET does): the pod must settle
                last = self._last_cmd
                return self._hold(obs) if last is None else PodCommand(
                    last.pitch_rad, last.yaw_rad, last.hfov_rad, p.pod_rate_rad_s, True)
            return self._align(obs, det, p.target_box_band, laser=True)
        # return: find the USV again at its prediction
        det = self._best(obs, Identity.USV)
        if det is not None:
            self._last_seen = t
            self._end_revisit(rv, t, rv.record.outcome or "updated")
            self._go(Trigger.REVISIT_DONE, t, f"USV found again after {t - rv.record.t_start:.1f} s on the target "
                                            f"({rv.record.outcome})")
            return self._align(obs, det, p.usv_box_band, laser=False)
        if t >= rv.return_by_s:
            self._end_revisit(rv, t, rv.record.outcome or "updated")
            self._go(Trigger.USV_LOST, t, f"USV not found at its predicted position within "
                                          f"{t - rv.t_phase:.1f} s of a target revisit: local recovery")
            return self._start_usv_recovery(obs, False)
        return self._point_at_usv(obs)

    def _revisit_track_step(self, obs: Observation, rv: _RevisitState) -> None:
        """One frame on the target: the laser-gated estimator update, as in TRACK_TARGET; its
        bearing alone only once this revisit has fused a laser range.  The prediction is wide
        by now, and a look-alike or a glint inside it has the target's bearing gate but not
        its range: a detection at the start of a revisit, two sigmas from a still target's
        prediction, moved the track 106 m onto a glint the laser never ranged (bay, seed 156).
        Beyond the laser's reach a revisit therefore updates nothing (a known limit)."""
        if rv.record.updates == 0 and obs.laser_range_m is None:
            return  # the object is not yet known to be the target
        est = self._step_target(obs)
        if est.updated and est.reason == "accepted":
            rv.record.updates += 1

    def _revisit_return(self, obs: Observation, rv: _RevisitState, outcome: str) -> PodCommand:
        rec = rv.record
        rec.outcome = outcome
        self._revisits_missed = self._revisits_missed + 1 if outcome == "not found" else 0
        give_up = self.params.revisit.give_up_after
        if give_up and self._revisits_missed >= give_up:
            return self._target_lost_in_guide(obs, rv)
        tgt = self.target_estimate
        if outcome == "updated" and tgt is not None and rv.predicted_xy_m is not None:
            rec.correction_m = float(np.hypot(*(tgt.x[:2] - rv.predicted_xy_m)))
            horizon = (rec.t_found if rec.t_found is not None else rec.t_start) - self._revisit_since
            self._revisit_interval_s = next_interval_s(self._revisit_interval_s, horizon, rec.correction_m,
                                                       self.params.revisit)
        moved = "" if rec.correction_m is None else f", the estimate moved {rec.correction_m:.1f} m"
        what = {"updated": f"{rec.updates} laser-gated updates{moved}",
                "no update": "target seen but no laser-gated update",
                "not found": "target not found (the estimate stays a prediction)"}[outcome]
        self._event(obs.t_s, "revisit", f"revisit {outcome}: {what}; back to the USV", outcome=outcome,
                    updates=rec.updates, correction_m=rec.correction_m)
        self._rv_phase(rv, obs.t_s, "return")
        rv.return_by_s = min(rv.return_by_s, obs.t_s + self.params.revisit.return_s)
        return self._point_at_usv(obs)

    def _target_lost_in_guide(self, obs: Observation, rv: _RevisitState) -> PodCommand:
        """``give_up_after`` revisits in a row found nothing: the target track is dropped (a
        fresh one starts on the next detection), the USV waits (no navigation command), and the
        remaining search plan resumes."""
        t = obs.t_s
        n = self._revisits_missed
        self._event(t, "revisit", f"revisit not found: target not found ({n} revisits in a row); the target is lost",
                    outcome="not found", updates=rv.record.updates, correction_m=None)
        self._end_revisit(rv, t, "not found")
        self._revisits_missed = 0
        self.target = VesselTracker(self.target.params)
        self._passing = []
        self.target_estimate = None
        self.intercept = None
        self.usv_command = None
        self._holding_both = False
        self._event(t, "target", "target track dropped: it will start again on the next detection")
        self._go(Trigger.TARGET_LOST, t, f"target not found by {n} revisits in a row: the USV waits, "
                                         "resuming the remaining search plan")
        self._last_seen = t
        return self._search(obs)

    def _point_at_usv(self, obs: Observation) -> PodCommand:
        """At the USV's predicted position, zoomed for its 3-sigma region (else hold)."""
        usv = self.usv_estimate
        if usv is not None and usv.valid:
            return self._point_at(obs, usv.x[:2], 3 * usv.position_sigma_m + 10)
        return self._hold(obs)

    def _start_usv_recovery(self, obs: Observation, follow_track: bool) -> PodCommand:
        """RECOVER_USV begins (the mode change is the caller's): FOV expansion and the spiral
        around the last command, moved with the USV track's prediction if ``follow_track``
        (it was fusing bearings up to the loss) or if that prediction is tight: its 3-sigma
        region within the view's half width at its range.  Back from a target revisit the pod once
        took a USV detection made while it slewed and then saw nothing; centred on that
        direction, the spiral missed for 60 s a USV its prediction had within 5 m (drifting
        bay, seed 16).

        Neither, when the track refused ``recovery_refused_detections`` or more of the USV's
        detections since it last fused one: the pod, aligned on those detections, knew better
        than the track where the USV was.  An outlier-bearing burst had dragged the track's
        velocity off a USV 90 m from the UAV, the track then refused every true bearing, and the
        spiral followed its tight but wrong prediction away from the USV for 60 s (held-out bay
        turning -0.12 deg/s, seed 1294)."""
        p = self.params
        base = self._last_cmd or self._hold(obs)
        self._dead_reckoning = None
        est, cmd = self.usv_estimate, self.usv_command
        if self._usv_refused >= p.recovery_refused_detections:
            self._event(obs.t_s, "recovery", f"the USV track refused its last {self._usv_refused} detections: the "
                                             "spiral centres on where the pod last saw the USV, not on the track")
            follow_track = False
            est = None
        elif not follow_track and est is not None and est.valid:
            rng = float(np.linalg.norm(est.x[:3] - obs.uav_position_m))
            follow_track = 3.0 * est.position_sigma_m <= rng * math.tan(0.5 * base.hfov_rad)
        self._usv_track_healthy = follow_track
        if follow_track and est is not None and est.valid and cmd is not None:
            speed_sigma = math.sqrt(max(float(est.P[3, 3] + est.P[4, 4]), 0.0))
            if speed_sigma > p.recovery_track_speed_sigma_m_s:
                # a track restarted just before the loss has its prior for a velocity (zero):
                # the USV sails on along the heading it was last sent, at its cruise speed
                v = p.usv_cruise_speed_m_s * np.array([math.cos(cmd.heading_rad), math.sin(cmd.heading_rad), 0.0])
                self._dead_reckoning = (est.x[:3].copy(), v, est.t_s)
                self._event(obs.t_s, "recovery", f"USV track restarted {speed_sigma:.1f} m/s unsure of its speed: "
                                                 "the spiral follows the last navigation command instead")
        self._recovery = RecoveryScan(obs.t_s, base.pitch_rad, base.yaw_rad, base.hfov_rad, p.hfov_max_rad,
                                      p.recovery)
        self.recoveries.append(Recovery(obs.t_s, "usv"))
        return self._recover(obs)

    def _end_revisit(self, rv: _RevisitState, t: float, outcome: str) -> None:
        rv.record.outcome = outcome
        rv.record.t_back = t
        self._revisit_since = t
        self._rv = None

    def _direction_of(self, obs: Observation, p_m: FloatArray) -> tuple[float, float]:
        """Pod (pitch, yaw relative to the body) toward a point in L."""
        d = np.asarray(p_m, dtype=float)[:3] - obs.uav_position_m
        yaw_rel = math.atan2(float(d[1]), float(d[0])) - obs.uav_attitude_rad[2]
        if self._last_cmd is not None:
            yaw_rel = self._last_cmd.yaw_rad + math.remainder(yaw_rel - self._last_cmd.yaw_rad, 2 * math.pi)
        return math.atan2(-float(d[2]), float(np.hypot(d[0], d[1]))), yaw_rel

    def _recover(self, obs: Observation) -> PodCommand:
        p = self.params
        est = self._update_usv(obs)
        rec = self._recovery
        assert rec is not None
        if obs.usv_lidar_acquired:
            self._close_recovery(obs.t_s, True)
            self._go(Trigger.LIDAR_ACQUIRED, obs.t_s, "USV reports LiDAR acquisition during recovery: handing off")
            return self._hold(obs)
        det = self._best(obs, Identity.USV)
        if det is not None:
            self._last_seen = obs.t_s
            self._close_recovery(obs.t_s, True)
            self._go(Trigger.USV_REACQUIRED, obs.t_s, f"USV reacquired after {obs.t_s - rec.t0_s:.1f} s of recovery")
            return self._align(obs, det, p.usv_box_band, laser=False)
        if obs.t_s - rec.t0_s >= p.recovery_timeout_s:
            self._close_recovery(obs.t_s, False)
            self._go(Trigger.RECOVERY_FAILED, obs.t_s, f"no reacquisition within {p.recovery_timeout_s:g} s: pointing "
                                                 "at the predicted USV position")
            return self._acquire_usv(obs)
        centre = None
        if est.valid and self._usv_track_healthy:
            dr = self._dead_reckoning
            at = est.x[:3] if dr is None else dr[0] + dr[1] * (obs.t_s - dr[2])
            d = at - obs.uav_position_m
            yaw_rel = math.atan2(float(d[1]), float(d[0])) - obs.uav_attitude_rad[2]
            yaw_rel = rec.yaw0_rad + math.remainder(yaw_rel - rec.yaw0_rad, 2 * math.pi)
            centre = (math.atan2(-float(d[2]), float(np.hypot(d[0], d[1]))), yaw_rel)
        pitch, yaw, hfov = rec.command(obs.t_s, centre)
        return PodCommand(pitch, yaw, hfov, p.recovery.rate_limit_rad_s, False)

    def _close_recovery(self, t: float, success: bool) -> None:
        if self.recoveries and self.recoveries[-1].t_end is None:
            self.recoveries[-1].t_end = t
            self.recoveries[-1].success = success
        self._recovery = None

    def _handoff(self, obs: Observation) -> PodCommand:
        if obs.t_s - self._mode_t0 >= self.params.handoff_hold_s:
            self._go(Trigger.HANDOFF_COMPLETE, obs.t_s, "USV has taken over the final approach")
        return self._hold(obs)


#: the target's process acceleration (m/s^2, the discrete model's sigma_a of the estimator's
#: noise parameters; the IMM's moving mode uses :data:`TARGET_ACCEL_PSD_M2_S3`)
TARGET_ACCEL_SIGMA_M_S2 = 0.02
#: the power spectral density of the target's acceleration in the IMM's quiet moving mode
#: (m^2/s^3): a vessel adrift, whose velocity changes with the current and the wind over
#: minutes.  Continuous white noise, so that its prediction, carried for minutes between
#: revisits in steps of one frame or of a guidance refresh, grows by the same amount per
#: second whatever the steps.  4e-5 (velocity sigma +0.05 m/s a minute) is what the discrete
#: model with sigma_a 0.02 m/s^2 gave in steps of one 10 Hz frame
TARGET_ACCEL_PSD_M2_S3 = 4e-5
#: ... and in its manoeuvring mode: a vessel in a slow turn (velocity sigma +0.17 m/s a
#: minute; a 1 m/s drift turning 0.2 deg/s changes its velocity by 0.2 m/s a minute).  With
#: the adaptive revisit interval, on 30 seeds each (handoff error mean / p95, m): straight
#: drift Yas 1.86 / 3.65 and bay 1.88 / 3.30, against 2.15 / 4.16 and 2.45 / 5.52 with two
#: modes and one moving mode of 1e-4; turning Yas (0.2 deg/s) 3.77 / 7.77, corridor (0.25)
#: 3.70 / 8.72, bay (0.3) 5.73 / 13.84, against 3.48 / 6.90, 3.25 / 8.56, 4.83 / 13.40;
#: manoeuvring at 1e-3 lost the bay's turning p95 (23.0 m, with the fixed interval)
TARGET_MANOEUVRE_PSD_M2_S3 = 5e-4
#: ... and its turning modes (rad/s; :class:`~auslun_core.estimation.imm.FixedTurnFilter`):
#: left and right at 0.2, 0.5 and 1 deg/s, a factor 2.5 apart, for a vessel in a slow turn,
#: which the constant-velocity modes lag by an error growing with the square of the time
#: between revisits.  Handoff error p95 (m) over 100 seeds each, before / after (README,
#: moving-target scenarios): turning bay 0.3 deg/s 9.1 / 5.7, Yas 0.2 6.5 / 2.8, corridor 0.25
#: 8.4 / 3.5; held-out files written before the choice, Yas 0.55 deg/s 12.6 / 4.4, bay -0.12
#: 5.3 / 4.0, corridor 0.9 16.7 / 4.2; a straight drift (200 seeds) 2.90 / 3.01 (Yas),
#: 2.40 / 2.70 (corridor), 3.80 / 3.43 (bay).  Two rates a factor 3 apart (0.25, 0.75) missed
#: a turn between them (Yas 0.55 deg/s: 10.7); a single rate fits only its own turn.
TARGET_TURN_RATES_RAD_S = tuple(math.radians(w) for w in (0.2, -0.2, 0.5, -0.5, 1.0, -1.0))


def tracker_params(vessels: VesselParams) -> tuple[TrackerParams, TrackerParams]:
    """The target's and the USV's estimator parameters for the mission's vessel classes: the
    laser-ranged target with the IMM of a still, a drifting, a manoeuvring and a turning vessel
    (the drifting mode's model is quiet, the manoeuvring one follows a change of velocity, the
    turning ones a turn at their rates) and its drift bound, the datalink-ranged USV with its
    top speed."""
    target = TrackerParams(source=RangeSource.LASER, noise=NoiseParams(accel_sigma_m_s2=TARGET_ACCEL_SIGMA_M_S2),
                           max_speed_m_s=vessels.target_max_speed_m_s,
                           imm=IMMParams(moving_accel_psd_m2_s3=TARGET_ACCEL_PSD_M2_S3,
                                         manoeuvre_accel_psd_m2_s3=TARGET_MANOEUVRE_PSD_M2_S3,
                                         turn_rates_rad_s=TARGET_TURN_RATES_RAD_S))
    usv = TrackerParams(source=RangeSource.DATALINK, max_speed_m_s=vessels.usv_max_speed_m_s)
    return target, usv

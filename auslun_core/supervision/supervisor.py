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

Pod alignment integrates the image error on the previous command (theta* = theta_cmd +
g alpha) while the pod is at that command (its chi flags), rather than on the angle feedback,
whose noise would otherwise shake the pod; while the pod is still slewing, the feedback is
the base (integrating on a command the pod has not reached would wind up).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from auslun_core.camera import bearing_range_to_camera, pixel_to_angles, vfov_from_hfov
from auslun_core.estimation import BearingObservation, NoiseParams, RangeSource, TrackerParams, VesselTracker
from auslun_core.estimation.tracker import TrackEstimate
from auslun_core.frames import R_L_C
from auslun_core.observation import Actions, Detection, Event, Identity, Observation, PodCommand, UsvCommand
from auslun_core.planning.rings import ScanPlan
from auslun_core.supervision.executor import ScanExecutor
from auslun_core.supervision.guidance import navigation_command
from auslun_core.supervision.modes import (
    INITIAL_MODE,
    TERMINAL_MODES,
    TRANSITIONS,
    Mode,
    OperatorCommand,
    OperatorKind,
    Trigger,
)
from auslun_core.supervision.recovery import RecoveryParams, RecoveryScan
from auslun_core.types import FloatArray


@dataclass(frozen=True)
class SupervisorParams:
    """Supervisor parameters (paper's table where it has them; radians, metres, seconds).

    Attributes:
        dock_xy_m: centre of the USV dock region in L.
        dock_radius_m: its radius.
        usv_length_m, target_length_m: nominal lengths (zoom when pointing at the dock).
        confidence_min: tau_c.
        target_loss_timeout_s, usv_loss_timeout_s: T_loss,t and T_loss,v.
        target_range_timeout_s: TRACK_TARGET without a single laser-gated update for this long
            means the laser finds nothing where the detector sees the target: a false target
            (glint, a look-alike).  Its line of sight is excluded from target detections for the
            rest of the search pass and the remaining plan resumes.
        false_target_radius_rad: smallest angular radius of such an exclusion (it is at least
            half the HFOV of the tracking view).
        target_box_band, usv_box_band: box width fractions the zoom keeps.
        alignment_gain: g of theta* = theta_cmd + g alpha per tick.
        confirm_updates, confirm_sigma_m: what confirms the target.
        recovery: FOV expansion and spiral parameters.
        recovery_timeout_s: local recovery gives up after this long.
        handoff_hold_s: HANDOFF lasts this long before DONE.
        pod_rate_rad_s: pod slew rate.
        acquire_point_s: ACQUIRE_USV points at the dock / predicted USV for this long, then
            sweeps the admissible sector (yaw_center_rad +- yaw_span_rad / 2) at the range the
            datalink reports, at HFOV / in_view_time_s.
        hfov_min_rad, hfov_max_rad, aspect_ratio: camera limits.
    """

    dock_xy_m: tuple[float, float] = (60.0, -30.0)
    dock_radius_m: float = 15.0
    usv_length_m: float = 6.0
    target_length_m: float = 10.0
    confidence_min: float = 0.9
    target_loss_timeout_s: float = 20.0
    target_range_timeout_s: float = 30.0
    false_target_radius_rad: float = math.radians(1.0)
    usv_loss_timeout_s: float = 5.0
    target_box_band: tuple[float, float] = (0.10, 0.50)
    usv_box_band: tuple[float, float] = (0.08, 0.12)
    alignment_gain: float = 0.6
    confirm_updates: int = 10
    confirm_sigma_m: float = 3.0
    recovery: RecoveryParams = field(default_factory=RecoveryParams)
    recovery_timeout_s: float = 60.0
    handoff_hold_s: float = 2.0
    pod_rate_rad_s: float = math.radians(20.0)
    acquire_point_s: float = 10.0
    yaw_center_rad: float = 0.0
    yaw_span_rad: float = math.pi
    in_view_time_s: float = 4.0
    hfov_min_rad: float = math.radians(2.36)
    hfov_max_rad: float = math.radians(63.49)
    aspect_ratio: float = 16.0 / 9.0

    def __post_init__(self) -> None:
        for name in ("target_loss_timeout_s", "usv_loss_timeout_s", "recovery_timeout_s", "confirm_sigma_m",
                     "target_range_timeout_s", "false_target_radius_rad"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}: must be > 0, got {getattr(self, name)!r}")
        if not 0 < self.alignment_gain <= 1:
            raise ValueError(f"alignment_gain: must be in (0, 1], got {self.alignment_gain!r}")
        for name in ("target_box_band", "usv_box_band"):
            lo, hi = getattr(self, name)
            if not 0 < lo < hi <= 1:
                raise ValueError(f"{name}: need 0 < low < high <= 1, got {(lo, hi)!r}")


@dataclass
class Recovery:
    """One recovery episode for the record."""

    t_start: float
    kind: str
    t_end: float | None = None
    success: bool | None = None


class Supervisor:
    """The UAV-side state machine; pure: everything comes in through :meth:`step`."""

    def __init__(self, plan: ScanPlan, params: SupervisorParams | None = None,
                 target_tracker: TrackerParams | None = None, usv_tracker: TrackerParams | None = None) -> None:
        self.params = params or SupervisorParams()
        self.plan = plan
        self.mode = INITIAL_MODE
        self.scan = ScanExecutor(plan, self.params.pod_rate_rad_s)
        # the non-cooperative target is stationary or at constant velocity: a quiet CV model
        self.target = VesselTracker(target_tracker or TrackerParams(
            source=RangeSource.LASER, noise=NoiseParams(accel_sigma_m_s2=0.1)))
        self.usv = VesselTracker(usv_tracker or TrackerParams(source=RangeSource.DATALINK))
        self.target_estimate: TrackEstimate | None = None
        self.usv_estimate: TrackEstimate | None = None
        self.usv_command: UsvCommand | None = None
        self.recoveries: list[Recovery] = []
        self.laser_ambiguous = 0  # laser returns dropped: another vessel on the optical axis
        self._events: list[Event] = []
        self._last_cmd: PodCommand | None = None
        # (driver clock when issued, command): the command a late frame was taken under
        self._cmd_history: deque[tuple[float, PodCommand]] = deque(maxlen=100)
        self._last_seen = -math.inf  # last confident detection of the vessel being tracked
        self._mode_t0 = 0.0
        self._recovery: RecoveryScan | None = None
        self._mask_usv_until = -math.inf
        self._last_bearing_fused = -math.inf
        self._datalink_range_m: float | None = None
        self._usv_track_healthy = False
        self._link_ok = True
        self._t = 0.0
        #: lines of sight (unit vectors in L) and angular radii excluded as false targets this pass
        self.false_targets: list[tuple[FloatArray, float]] = []

    # ------------------------------------------------------------------ transitions
    def _go(self, trigger: Trigger, t: float, reason: str) -> None:
        nxt = TRANSITIONS[self.mode].get(trigger)
        if nxt is None:
            raise RuntimeError(f"no transition {self.mode} --{trigger}-->")
        data: dict[str, object] = {"from": self.mode.value, "to": nxt.value, "trigger": trigger.value}
        self._events.append(Event(t, "mode", reason, data))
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
            self._operator(c, t)
        if obs.link_ok != self._link_ok:
            self._link_ok = obs.link_ok
            self._event(t, "link", "UAV link lost: pod held, estimates stale" if not obs.link_ok
                        else "UAV link restored")
        if not obs.link_ok or self.mode in TERMINAL_MODES or self.mode is Mode.IDLE:
            return Actions(self._hold(obs), None, tuple(self._events))
        handler = {
            Mode.SEARCH: self._search, Mode.TRACK_TARGET: self._track_target, Mode.CONFIRM: self._track_target,
            Mode.ACQUIRE_USV: self._acquire_usv, Mode.GUIDE: self._guide, Mode.RECOVER_USV: self._recover,
            Mode.HANDOFF: self._handoff,
        }[self.mode]
        cmd = handler(obs)
        self._last_cmd = cmd
        self._cmd_history.append((obs.t_s if obs.clock_s is None else obs.clock_s, cmd))
        usv_cmd = self.usv_command if self.mode in (Mode.GUIDE, Mode.RECOVER_USV) else None
        return Actions(cmd, usv_cmd, tuple(self._events))

    def _operator(self, c: OperatorCommand, t: float) -> None:
        if c.kind is OperatorKind.ABORT:
            if self.mode not in TERMINAL_MODES:
                self._go(Trigger.ABORT, t, "operator abort")
        elif c.kind is OperatorKind.START:
            if self.mode is Mode.IDLE:
                self._go(Trigger.START, t, "operator start")
            else:
                self._event(t, "operator", f"start ignored in {self.mode}")
        else:
            self._mask_usv_until = t + c.duration_s
            self._event(t, "recovery_test", f"USV detections masked for {c.duration_s:g} s (forced visual loss)",
                        duration_s=c.duration_s)

    def _hold(self, obs: Observation) -> PodCommand:
        if self._last_cmd is not None:
            return PodCommand(self._last_cmd.pitch_rad, self._last_cmd.yaw_rad, self._last_cmd.hfov_rad,
                              self.params.pod_rate_rad_s, False)
        return PodCommand(obs.pod.pitch_rad, obs.pod.yaw_rad, obs.pod.hfov_rad, self.params.pod_rate_rad_s, False)

    # ------------------------------------------------------------------ helpers
    def _line_of_sight(self, obs: Observation, det: Detection) -> FloatArray:
        """Unit vector in L toward a detection's box centre."""
        roll, pitch, yaw = obs.uav_attitude_rad
        vfov = vfov_from_hfov(obs.pod.hfov_rad, self.params.aspect_ratio)
        alpha, eps = pixel_to_angles(det.u, det.v, obs.pod.hfov_rad, vfov)
        d = R_L_C(obs.pod.pitch_rad, obs.pod.yaw_rad, roll, pitch, yaw) @ bearing_range_to_camera(1.0, alpha, eps)
        return np.asarray(d / np.linalg.norm(d), dtype=float)

    def _excluded(self, obs: Observation, det: Detection) -> bool:
        if not self.false_targets:
            return False
        los = self._line_of_sight(obs, det)
        return any(float(np.dot(los, u)) >= math.cos(r) for u, r in self.false_targets)

    def _best(self, obs: Observation, identity: Identity) -> Detection | None:
        dets = [d for d in obs.detections if d.identity is identity and d.confidence >= self.params.confidence_min]
        if identity is Identity.TARGET and self.mode is Mode.SEARCH:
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
        return max(dets, key=lambda d: d.confidence) if dets else None

    def _laser_ambiguous(self, obs: Observation) -> bool:
        tol = 2.0 * self.target.params.gates.centre_tolerance
        return any(d.identity is not Identity.TARGET and math.hypot(d.u, d.v) <= tol for d in obs.detections)

    def _bearing_obs(self, obs: Observation, det: Detection | None) -> BearingObservation:
        roll, pitch, yaw = obs.uav_attitude_rad
        R = R_L_C(obs.pod.pitch_rad, obs.pod.yaw_rad, roll, pitch, yaw)
        if det is None:
            return BearingObservation(obs.t_s, obs.uav_position_m, R, math.nan, math.nan, False, 0.0, math.nan,
                                      math.nan, obs.pod.settled, obs.laser_range_m, obs.datalink_range_m)
        vfov = vfov_from_hfov(obs.pod.hfov_rad, self.params.aspect_ratio)
        alpha, eps = pixel_to_angles(det.u, det.v, obs.pod.hfov_rad, vfov)
        return BearingObservation(obs.t_s, obs.uav_position_m, R, alpha, eps, True, det.confidence, det.u, det.v,
                                  obs.pod.settled, obs.laser_range_m, obs.datalink_range_m)

    def _command_at(self, t_s: float) -> PodCommand | None:
        """The last command issued at or before driver time ``t_s`` (the one a frame taken at
        ``t_s`` was taken under); the last command if none is that old."""
        for t_issued, cmd in reversed(self._cmd_history):
            if t_issued <= t_s:
                return cmd
        return self._last_cmd

    def _align(self, obs: Observation, det: Detection, band: tuple[float, float], laser: bool) -> PodCommand:
        """eq. pod_alignment_command on the command the frame was taken under (the previous
        one unless the frame arrived late), zoom by box width band.  Correcting the command of
        the frame's own time keeps the loop stable whatever the video latency: corrections
        measured on frames in flight are not added up."""
        p = self.params
        base = self._command_at(obs.t_s)
        if base is None or not (obs.pod.at_pitch and obs.pod.at_yaw):
            # the pod is not at its last command (still slewing): the image error is relative
            # to where it is now, which only the feedback knows (integrating on the command
            # would wind up while the pod lags)
            base = PodCommand(obs.pod.pitch_rad, obs.pod.yaw_rad, base.hfov_rad if base else obs.pod.hfov_rad,
                              p.pod_rate_rad_s)
        vfov = vfov_from_hfov(obs.pod.hfov_rad, p.aspect_ratio)
        alpha, eps = pixel_to_angles(det.u, det.v, obs.pod.hfov_rad, vfov)
        g = p.alignment_gain
        hfov = base.hfov_rad
        lo, hi = band
        if det.width > 0 and math.hypot(det.u, det.v) < 0.3 and obs.pod.at_zoom and not lo <= det.width <= hi:
            aim = 0.5 * (lo + hi)
            hfov = 2 * math.atan(math.tan(obs.pod.hfov_rad / 2) * det.width / aim)
            hfov = min(max(hfov, p.hfov_min_rad), p.hfov_max_rad)
        return PodCommand(base.pitch_rad + g * eps, base.yaw_rad + g * alpha, hfov, p.pod_rate_rad_s, laser)

    def _point_at(self, obs: Observation, xy: np.ndarray, radius_m: float, laser: bool = False) -> PodCommand:
        p = self.params
        d = np.asarray(xy, dtype=float)[:2] - obs.uav_position_m[:2]
        rng = max(float(np.hypot(*d)), 1.0)
        yaw_abs = math.atan2(float(d[1]), float(d[0]))
        pitch = math.atan2(float(obs.uav_position_m[2]), rng)
        hfov_region = 2 * math.atan((radius_m + 10.0) / rng)
        hfov_box = 2 * math.atan(p.usv_length_m / (2 * p.usv_box_band[0] * rng))
        hfov = min(max(max(hfov_region, min(hfov_box, hfov_region * 3)), p.hfov_min_rad), p.hfov_max_rad)
        yaw_rel = yaw_abs - obs.uav_attitude_rad[2]
        base = self._last_cmd
        if base is not None:  # keep the command continuous (no 360 deg turn)
            yaw_rel = base.yaw_rad + math.remainder(yaw_rel - base.yaw_rad, 2 * math.pi)
        return PodCommand(pitch, yaw_rel, hfov, p.pod_rate_rad_s, laser)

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

    def _track_target(self, obs: Observation) -> PodCommand:
        p = self.params
        det = self._best(obs, Identity.TARGET)
        bobs = self._bearing_obs(obs, self._any(obs, Identity.TARGET))
        if bobs.laser_range_m is not None and self._laser_ambiguous(obs):
            # another vessel sits on the optical axis too: the return may be its range
            self.laser_ambiguous += 1
            bobs = replace(bobs, laser_range_m=None)
        est = self.target.step(bobs)
        self.target_estimate = est if est.valid else self.target_estimate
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
            self.false_targets.append((self._line_of_sight(obs, det), radius))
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
            return self._acquire_usv(obs)
        return self._align(obs, det, p.target_box_band, laser=True)

    def _acquire_usv(self, obs: Observation) -> PodCommand:
        p = self.params
        det = self._best(obs, Identity.USV)
        est = self.usv.step(self._bearing_obs(obs, self._any(obs, Identity.USV)))
        if est.valid:
            self.usv_estimate = est
        if det is not None:
            self._last_seen = obs.t_s
            self._go(Trigger.USV_DETECTED, obs.t_s, f"USV detected (confidence {det.confidence:.2f})")
            return self._align(obs, det, p.usv_box_band, laser=False)
        if obs.t_s - self._mode_t0 >= p.acquire_point_s and self._datalink_range_m is not None:
            return self._ring_sweep(obs, self._datalink_range_m)
        if self.usv_estimate is not None and self.usv_estimate.valid:
            return self._point_at(obs, self.usv_estimate.x[:2], 3 * self.usv_estimate.position_sigma_m + 10)
        return self._point_at(obs, np.asarray(p.dock_xy_m), p.dock_radius_m)

    def _ring_sweep(self, obs: Observation, range_m: float) -> PodCommand:
        """The USV was not where it was expected: sweep the admissible sector at the range the
        datalink reports, with an HFOV that still shows the USV at the lower box-width bound."""
        p = self.params
        h = float(obs.uav_position_m[2])
        ground = math.sqrt(max(range_m * range_m - h * h, 1.0))
        pitch = math.atan2(h, ground)
        hfov = 2 * math.atan(p.usv_length_m / (2 * p.usv_box_band[0] * ground))
        hfov = min(max(hfov, p.hfov_min_rad), p.hfov_max_rad)
        half = 0.5 * p.yaw_span_rad
        rate = hfov / p.in_view_time_s
        lo, hi = p.yaw_center_rad - half, p.yaw_center_rad + half
        span = max(hi - lo, 1e-6)
        # a triangle wave over the sector, starting from the pod's current yaw
        phase = (obs.t_s - self._mode_t0 - p.acquire_point_s) * rate
        k, r = divmod(phase, span)
        yaw_abs = lo + r if int(k) % 2 == 0 else hi - r
        return PodCommand(pitch, yaw_abs - obs.uav_attitude_rad[2], hfov, rate, False)

    def _update_usv(self, obs: Observation) -> TrackEstimate:
        est = self.usv.step(self._bearing_obs(obs, self._any(obs, Identity.USV)))
        if est.updated and est.reason in ("accepted", "bearing_only"):
            self._last_bearing_fused = obs.t_s
        if est.valid:
            self.usv_estimate = est
        tgt = self.target_estimate
        if tgt is not None and tgt.valid and est.valid:
            nav = navigation_command(obs.t_s, tgt.x[:3], tgt.P[:3, :3], est.x[:3], est.P[:3, :3])
            self.usv_command = UsvCommand(obs.t_s, nav.vector_m, nav.heading_rad, nav.heading_sigma_rad,
                                          nav.distance_m)
        return est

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
                base = self._last_cmd or self._hold(obs)
                # follow the track's prediction only if it was fusing bearings until the loss
                self._usv_track_healthy = obs.t_s - self._last_bearing_fused <= p.usv_loss_timeout_s + 1.0
                self._recovery = RecoveryScan(obs.t_s, base.pitch_rad, base.yaw_rad, base.hfov_rad, p.hfov_max_rad,
                                              p.recovery)
                self.recoveries.append(Recovery(obs.t_s, "usv"))
                return self._recover(obs)
            return self._hold(obs)
        self._last_seen = obs.t_s
        return self._align(obs, det, p.usv_box_band, laser=False)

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
            d = est.x[:3] - obs.uav_position_m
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

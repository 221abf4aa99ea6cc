"""The operator's actions through the camera view, as the supervisor takes them: designation,
manual pod control (MANUAL) and resume (the rules are in :mod:`auslun_core.supervision.supervisor`'s
docstring).  :class:`OperatorActions` is a part of :class:`~auslun_core.supervision.supervisor.Supervisor`
(its base class): the methods act on the supervisor's state, declared here for the type checker.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from auslun_core.estimation import BearingObservation, VesselTracker
from auslun_core.estimation.track import TrackEstimate
from auslun_core.observation import Detection, Identity, Observation, PodCommand
from auslun_core.supervision.executor import ScanExecutor
from auslun_core.supervision.modes import (
    RESUMABLE_MODES,
    TARGET_DESIGNATION_MODES,
    USV_DESIGNATION_MODES,
    Mode,
    OperatorCommand,
    Trigger,
)
from auslun_core.supervision.pointing import SupervisorParams, line_of_sight_L
from auslun_core.types import FloatArray

#: the pitch (rad, positive down) manual pod control keeps within
MANUAL_PITCH_RANGE_RAD = (math.radians(-20.0), math.radians(90.0))
#: the modes whose estimator steps are the USV's (the target predicted) while in MANUAL
_USV_PHASE = frozenset({Mode.ACQUIRE_USV, Mode.GUIDE, Mode.REVISIT_TARGET, Mode.RECOVER_USV, Mode.HANDOFF})


@dataclass
class _Manual:
    """MANUAL under way: the mode it left, the pod's set point (pitch, yaw relative to the
    body, HFOV, rad), the operator's rates (rad/s) and when they were given, the time the set
    point was last integrated to, and the laser (on if the left mode had it on)."""

    left: Mode
    pitch_rad: float
    yaw_rad: float
    hfov_rad: float
    laser_on: bool
    t_s: float
    rates: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rates_t_s: float = -math.inf


@dataclass
class _Designation:
    """An operator's designation: identity, line of sight in L (unit) and angular radius, when
    it was given, the operator's reason, and when a detection first matched it (None: not yet)."""

    identity: Identity
    los: FloatArray
    radius_rad: float
    t_s: float
    reason: str
    matched_s: float | None = None


class OperatorActions:
    """The supervisor's handling of the operator's designation, manual pod control and resume."""

    if TYPE_CHECKING:  # the supervisor's state these methods use (set in Supervisor.__init__)
        params: SupervisorParams
        mode: Mode
        scan: ScanExecutor
        target: VesselTracker
        target_estimate: TrackEstimate | None
        _manual: _Manual | None
        _designation: _Designation | None
        _last_cmd: PodCommand | None
        _last_seen: float
        _passing: list[BearingObservation]

        def _go(self, trigger: Trigger, t: float, reason: str) -> None: ...
        def _event(self, t: float, kind: str, reason: str, **data: Any) -> None: ...
        def _update_usv(self, obs: Observation) -> TrackEstimate: ...
        def _step_target(self, obs: Observation) -> TrackEstimate: ...
        def _any(self, obs: Observation, identity: Identity) -> Detection | None: ...

    @staticmethod
    def _why(c: OperatorCommand) -> str:
        return f": {c.reason}" if c.reason else ""

    def _designate(self, c: OperatorCommand, t: float) -> None:
        ident = Identity(c.identity or "")
        allowed = TARGET_DESIGNATION_MODES if ident is Identity.TARGET else USV_DESIGNATION_MODES
        if self.mode not in allowed:
            self._event(t, "designation", f"{ident.value} designation ignored in {self.mode}{self._why(c)}",
                        identity=ident.value, accepted=False)
            return
        assert c.line_of_sight is not None
        radius = math.hypot(c.radius_rad, 2.0 * math.sqrt(2.0) * self.params.designation_pose_sigma_rad)
        self._designation = _Designation(ident, np.asarray(c.line_of_sight, dtype=float), radius, t, c.reason)
        self._event(t, "designation", f"operator designates the {ident.value}{self._why(c)}", identity=ident.value,
                    accepted=True, radius_deg=math.degrees(radius), box_radius_deg=math.degrees(c.radius_rad),
                    reason_given=c.reason)

    def _angle_to(self, obs: Observation, det: Detection, los: FloatArray) -> float:
        return math.acos(min(1.0, max(-1.0, float(np.dot(line_of_sight_L(obs, det, self.params.aspect_ratio), los)))))

    def _designated_detection(self, obs: Observation, d: _Designation) -> Detection | None:
        """The confident detection of the designation's identity nearest its direction, within its radius."""
        best: tuple[float, Detection] | None = None
        for det in obs.detections:
            if det.identity is not d.identity or det.confidence < self.params.confidence_min:
                continue
            a = self._angle_to(obs, det, d.los)
            if a <= d.radius_rad and (best is None or a < best[0]):
                best = (a, det)
        return None if best is None else best[1]

    def _check_designation(self, obs: Observation) -> None:
        """Match a waiting designation on this frame (-> TRACK_TARGET for the target), follow a
        matched one, drop it when it has waited or held long enough (module docstring)."""
        d = self._designation
        assert d is not None
        t, p = obs.t_s, self.params
        allowed = TARGET_DESIGNATION_MODES if d.identity is Identity.TARGET else USV_DESIGNATION_MODES
        if d.matched_s is None and self.mode not in allowed:
            self._designation = None
            self._event(t, "designation", f"{d.identity.value} designation dropped: the run is now in {self.mode}",
                        identity=d.identity.value)
            return
        det = self._designated_detection(obs, d)
        if d.matched_s is not None:
            if t - d.matched_s > p.designation_hold_s or (d.identity is Identity.TARGET and
                                                          self.mode not in (Mode.TRACK_TARGET, Mode.CONFIRM)):
                self._designation = None
            elif det is not None:
                d.los = line_of_sight_L(obs, det, p.aspect_ratio)
            return
        if det is None:
            if t - d.t_s > p.designation_wait_s:
                self._designation = None
                self._event(t, "designation", f"no {d.identity.value} detection within "
                                              f"{math.degrees(d.radius_rad):.1f} deg of the designated box in "
                                              f"{p.designation_wait_s:g} s: designation dropped",
                            identity=d.identity.value)
            return
        angle = math.degrees(self._angle_to(obs, det, d.los))
        d.matched_s = t
        d.los = line_of_sight_L(obs, det, p.aspect_ratio)
        why = f" ({d.reason})" if d.reason else ""
        if d.identity is Identity.USV:
            self._last_seen = t
            self._event(t, "designation", f"designated USV matched: detection {det.confidence:.2f}, {angle:.1f} deg "
                                          f"from the box{why}", identity="usv")
            return
        if self.mode is Mode.SEARCH:
            here = self.scan.pointing(t, obs.uav_attitude_rad[2]) or (
                obs.pod.pitch_rad, obs.pod.yaw_rad, obs.pod.hfov_rad)
            self._last_cmd = PodCommand(here[0], here[1], here[2], p.pod_rate_rad_s, True)
            self.scan.interrupt(t)
        elif self.mode is Mode.MANUAL:
            self._manual = None
        if self.target.counters.get("frames", 0) or self.target_estimate is not None:
            self.target = VesselTracker(self.target.params)
            self._passing = []
            self.target_estimate = None
            self._event(t, "target", "target track restarted on the designated vessel")
        self._last_seen = t
        self._go(Trigger.TARGET_DESIGNATED, t, f"operator designated the target{why}: detection "
                                               f"{det.confidence:.2f}, {angle:.1f} deg from the box")

    def _designated(self, obs: Observation, identity: Identity, dets: list[Detection]) -> list[Detection] | None:
        """The one of ``dets`` nearest a matched designation of ``identity``'s followed direction,
        if within its radius (an empty list: none is; None: no such designation).  One only: with
        the pose slack of the radius another vessel may lie within it too."""
        d = self._designation
        if d is None or d.matched_s is None or d.identity is not identity:
            return None
        near = [(self._angle_to(obs, x, d.los), i) for i, x in enumerate(dets)]
        inside = [(a, i) for a, i in near if a <= d.radius_rad]
        return [dets[min(inside)[1]]] if inside else []

    def _pod_command(self, c: OperatorCommand, t: float, obs: Observation) -> None:
        p = self.params
        if self.mode not in RESUMABLE_MODES and self.mode is not Mode.MANUAL:
            self._event(t, "operator", f"manual pod control ignored in {self.mode}")
            return
        if self.mode is not Mode.MANUAL:
            left = self.mode
            if left is Mode.SEARCH:
                self.scan.interrupt(t)
            laser = left in (Mode.TRACK_TARGET, Mode.CONFIRM, Mode.REVISIT_TARGET)
            self._manual = _Manual(left, obs.pod.pitch_rad, obs.pod.yaw_rad, obs.pod.hfov_rad, laser, t)
            self._go(Trigger.MANUAL, t, f"operator takes the pod from {left}{self._why(c)}")
        m = self._manual
        assert m is not None
        self._manual_integrate(t)
        lim = p.pod_rate_rad_s
        pr, yr, fr = (min(max(r, -lim), lim) for r in (c.pitch_rate_rad_s, c.yaw_rate_rad_s, c.hfov_rate_rad_s))
        m.rates = (pr, yr, fr)
        m.rates_t_s = t
        if c.pitch_rad is not None or c.yaw_rad is not None or c.hfov_rad is not None:
            m.pitch_rad = m.pitch_rad if c.pitch_rad is None else c.pitch_rad
            m.yaw_rad = m.yaw_rad if c.yaw_rad is None else c.yaw_rad
            m.hfov_rad = m.hfov_rad if c.hfov_rad is None else c.hfov_rad
            self._manual_clamp(m)
            self._event(t, "manual", f"pod set to pitch {math.degrees(m.pitch_rad):.1f}, yaw "
                                     f"{math.degrees(m.yaw_rad):.1f}, HFOV {math.degrees(m.hfov_rad):.2f} deg"
                                     f"{self._why(c)}")

    def _manual_clamp(self, m: _Manual) -> None:
        lo, hi = MANUAL_PITCH_RANGE_RAD
        m.pitch_rad = min(max(m.pitch_rad, lo), hi)
        m.hfov_rad = min(max(m.hfov_rad, self.params.hfov_min_rad), self.params.hfov_max_rad)

    def _manual_integrate(self, t: float) -> None:
        """The set point moved by the rates from its last time to ``t`` (each rate applies up to
        ``manual_rate_hold_s`` after its command)."""
        m = self._manual
        assert m is not None
        dt = max(0.0, min(t, m.rates_t_s + self.params.manual_rate_hold_s) - m.t_s)
        m.t_s = max(m.t_s, t)
        if dt > 0:
            m.pitch_rad += m.rates[0] * dt
            m.yaw_rad += m.rates[1] * dt
            m.hfov_rad += m.rates[2] * dt
            self._manual_clamp(m)

    def _manual_step(self, obs: Observation) -> PodCommand:
        """MANUAL: the operator's set point; the estimators keep running (module docstring)."""
        m = self._manual
        assert m is not None
        self._manual_integrate(obs.t_s)
        if m.left in _USV_PHASE:
            self._update_usv(obs)
        elif self.target_estimate is not None or self._any(obs, Identity.TARGET) is not None:
            self._step_target(obs)
        return PodCommand(m.pitch_rad, m.yaw_rad, m.hfov_rad, self.params.pod_rate_rad_s, m.laser_on)

    def _resume(self, c: OperatorCommand, t: float) -> None:
        m = self._manual
        if self.mode is not Mode.MANUAL or m is None:
            self._event(t, "operator", f"resume ignored in {self.mode}: not under manual pod control")
            return
        self._go(Trigger.RESUME, t, f"operator gives the pod back: resuming {m.left}{self._why(c)}")
        self._manual = None
        self._last_seen = t  # the mode's loss timers restart
        if m.left is Mode.SEARCH and not self.scan.complete:
            self._event(t, "manual", f"scan resumes at segment {self.scan.cursor.index + 1} of "
                                     f"{len(self.scan.segments)}", segment=self.scan.cursor.index)


__all__ = ["MANUAL_PITCH_RANGE_RAD", "OperatorActions"]

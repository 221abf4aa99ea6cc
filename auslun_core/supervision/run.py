"""The one mission run: the supervisor stepped on observations, the run's record and its live
state, whatever clock drives it.

Three shells drive a :class:`MissionRun`, and each supplies only drivers and a clock:

* the simulator (:class:`auslun_core.sim.runner.Simulator`) advances its world one frame,
  then calls :meth:`MissionRun.step` on the drivers' observation;
* a real link (MAVLink, video) keeps its own time: :meth:`MissionRun.poll` steps only when the
  detector's frame time has moved on.  It looks at the frame time *before* observing, because
  an observation consumes the laser and datalink reports that arrived since the last one:
  polled between frames they would be lost;
* the server (:class:`gcs_server.runtime.Runtime`) calls either of the two, paced in real time.

The live state is :class:`RunState`, a typed snapshot in SI units and radians; the server turns
it into its wire message (degrees) at the API edge.  Ground truth, where a simulated world
provides it (:class:`GroundTruth`), is kept apart from what the GCS knows.

Pure: no threads, sockets, clocks or I/O; time arrives in the observations.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, Protocol

import numpy as np

from auslun_core.camera import vfov_from_hfov
from auslun_core.estimation.track import TrackEstimate, carried
from auslun_core.estimation.tracker import INTEGRITY_COUNTERS
from auslun_core.interfaces import DriverSet
from auslun_core.observation import Detection, Event, Identity, Observation
from auslun_core.supervision.executor import ScanExecutor
from auslun_core.supervision.modes import TERMINAL_MODES, Mode, OperatorCommand, OperatorKind
from auslun_core.supervision.pointing import line_of_sight_L
from auslun_core.supervision.supervisor import Supervisor
from auslun_core.types import FloatArray


class GroundTruth(Protocol):
    """What a simulated world knows and a real link does not (positions in L, m; time in s)."""

    @property
    def t_s(self) -> float: ...

    @property
    def target_position_m(self) -> FloatArray: ...

    @property
    def usv_position_m(self) -> FloatArray: ...

    @property
    def distance_usv_target_m(self) -> float: ...


# ------------------------------------------------------------------------------ the live state
@dataclass(frozen=True)
class PodState:
    """Pod feedback: pitch (positive down) and yaw (positive left) relative to the body, HFOV (rad)."""

    pitch_rad: float
    yaw_rad: float
    hfov_rad: float


@dataclass(frozen=True)
class TrackState:
    """A valid track estimate in L: position (m), horizontal velocity (m/s), the horizontal
    position sigma (m), the 1-sigma ellipse (semi-axes in m, orientation in rad from +x) and the
    horizontal covariance (m^2).  ``moving_probability``: with the target's stationary +
    constant-velocity IMM, the probability that it moves (None for a one-model track);
    ``measured_t_s``: when the track last took a measurement (None: not known)."""

    position_m: tuple[float, float, float]
    velocity_m_s: tuple[float, float]
    sigma_xy_m: float
    ellipse_axes_m: tuple[float, float]
    ellipse_angle_rad: float
    cov_xy_m2: tuple[tuple[float, float], tuple[float, float]]
    predicted: bool = False
    velocity_sigma_m_s: float = math.nan
    moving_probability: float | None = None
    measured_t_s: float | None = None

    @classmethod
    def of(cls, e: TrackEstimate | None, measured_t_s: float | None = None) -> TrackState | None:
        """The state of an estimate; None if there is none or it is not valid.  ``predicted``:
        carried forward out of view, not updated by this frame's measurements; ``measured_t_s``:
        when the track last took a measurement (the age of what it knows)."""
        if e is None or not e.valid:
            return None
        a, b, ang = e.ellipse()
        P = e.P
        return cls(position_m=(float(e.x[0]), float(e.x[1]), float(e.x[2])),
                   velocity_m_s=(float(e.x[3]), float(e.x[4])), sigma_xy_m=e.position_sigma_m,
                   ellipse_axes_m=(a, b), ellipse_angle_rad=ang,
                   cov_xy_m2=((float(P[0, 0]), float(P[0, 1])), (float(P[1, 0]), float(P[1, 1]))),
                   predicted=e.reason == "predicted",
                   velocity_sigma_m_s=math.sqrt(max(float(P[3, 3] + P[4, 4]), 0.0)),
                   moving_probability=e.moving_probability, measured_t_s=measured_t_s)


@dataclass(frozen=True)
class NavigationState:
    """The command sent to the USV: heading (rad, counter-clockwise from +x) with its sigma, the
    distance to the point it aims at (m), and that point: where the USV at cruise speed meets
    the target (L, m), when (s from now) and how uncertain (horizontal sigma, m)."""

    heading_rad: float
    heading_sigma_rad: float
    distance_m: float
    intercept_xy_m: tuple[float, float] | None = None
    time_to_go_s: float | None = None
    intercept_sigma_m: float | None = None


@dataclass(frozen=True)
class TruthState:
    """Ground truth of a simulated run (horizontal positions in L, m)."""

    target_xy_m: tuple[float, float]
    usv_xy_m: tuple[float, float]


@dataclass(frozen=True)
class LinkState:
    """A real link's health: the UAV link alive (None before the first frame), frames stepped on,
    and why the pod is not ours to trust (None: it is; e.g. another controller took the gimbal)."""

    ok: bool | None
    frames: int
    pod_fault: str | None = None


@dataclass(frozen=True)
class ScanProgressState:
    """Where the scan plan stands, finer than ``plan_progress`` (which counts only finished
    segments' time): ``segment`` indexes the plan's segments in flown order
    (:attr:`~auslun_core.planning.plan.ScanPlan.segments`; their count once the pass is
    complete), ``swept_fraction`` is the part of that segment's yaw span swept so far from its
    start yaw (the executor's nominal sweep yaw; while slewing, 0 or the point an interrupted
    sweep resumes from), ``passes`` the complete passes flown before this one."""

    segment: int
    swept_fraction: float
    passes: int

    @classmethod
    def of(cls, scan: ScanExecutor, t_s: float) -> ScanProgressState:
        """The progress of ``scan`` at time ``t_s`` (s, the drivers' clock)."""
        if scan.complete:
            return cls(len(scan.segments), 1.0, scan.passes)
        index = scan.cursor.index
        seg = scan.segments[index]
        here = scan.pointing(t_s, 0.0)  # body yaw 0: the absolute yaw
        yaw = here[1] if here is not None else scan.cursor.resume_yaw_rad
        span = seg.yaw_end_rad - seg.yaw_start_rad
        frac = 0.0 if yaw is None or span == 0.0 else (yaw - seg.yaw_start_rad) / span
        return cls(index, min(max(float(frac), 0.0), 1.0), scan.passes)


@dataclass(frozen=True)
class RunState:
    """The live state of a run, in SI units and radians.

    Attributes:
        t_s: time of the latest observation on the drivers' clock (0 before the first).
        mode: the supervisor's mode.
        plan_progress: fraction of the scan plan flown, in [0, 1].
        pod: pod feedback of the latest observation (None before the first).
        uav_position_m: the UAV's position in L from the latest observation.
        target, usv: the track estimates (None until valid).
        usv_target_distance_m: horizontal distance between the two estimates.
        navigation: the latest command sent to the USV.
        truth: ground truth (simulated runs only).
        link: the link's health (real links only).
        uav_attitude_rad: the UAV's (roll, pitch down, yaw counter-clockwise from east) of the
            latest observation (None before the first).
        scan: where the scan plan stands (segment and how far it is swept).
    """

    t_s: float
    mode: Mode
    plan_progress: float
    pod: PodState | None
    uav_position_m: tuple[float, float, float] | None
    target: TrackState | None
    usv: TrackState | None
    usv_target_distance_m: float | None
    navigation: NavigationState | None
    truth: TruthState | None
    link: LinkState | None
    uav_attitude_rad: tuple[float, float, float] | None = None
    scan: ScanProgressState | None = None


# ------------------------------------------------------------------------------ the record
@dataclass
class MissionResult:
    """What one run produced (times in s, distances in m); ``scenario`` and ``seed`` are None on
    a real link, and so are the figures that need ground truth."""

    scenario: str | None
    seed: int | None
    outcome: str  # "handoff" | "timeout" | "aborted"
    time_to_handoff_s: float | None
    target_error_m: float | None
    min_usv_target_distance_m: float | None
    modes: list[dict[str, Any]]
    recoveries: list[dict[str, Any]]
    estimator: dict[str, Any]
    events: list[dict[str, Any]] = field(default_factory=list)
    sim_time_s: float = 0.0
    history: dict[str, list[Any]] = field(default_factory=dict)
    link: dict[str, Any] = field(default_factory=dict)  # a mission over MAVLink: wall time, detector figures
    #: target revisits during GUIDE: start, reason, outcome, updates, correction, USV out of view (s)
    revisits: list[dict[str, Any]] = field(default_factory=list)

    def to_dict(self, with_events: bool = False) -> dict[str, Any]:
        d = {k: v for k, v in self.__dict__.items() if k not in ("events", "history")}
        if with_events:
            d["events"] = self.events
        return d


def counters(c: dict[str, int]) -> dict[str, Any]:
    """A tracker's frame counters as the run summary reports them (fused updates by kind,
    rejections, re-initialisations and velocity pseudo-measurements)."""
    fused = ("accepted", "bearing_only", "range_only")
    accepted = sum(c.get(k, 0) for k in fused)
    rejected = {k: v for k, v in c.items() if k not in (*fused, "frames") and v}
    rejected = {k: v for k, v in rejected.items() if k not in INTEGRITY_COUNTERS}
    return {"accepted": accepted, "bearing_range": c.get("accepted", 0), "bearing_only": c.get("bearing_only", 0),
            "range_only": c.get("range_only", 0), "rejected": rejected,
            "reinitialisations": c.get("reinitialisations", 0), "speed_constrained": c.get("speed_constrained", 0)}


def record_events(events: Sequence[Event], modes: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One step's events as the run's records (``t``, ``kind``, ``reason`` and the event's data);
    mode changes are also appended to ``modes`` (``t``, ``mode``, ``reason``)."""
    out = []
    for ev in events:
        out.append({"t": ev.t_s, "kind": ev.kind, "reason": ev.reason, **ev.data})
        if ev.kind == "mode":
            modes.append({"t": ev.t_s, "mode": ev.data["to"], "reason": ev.reason})
    return out


def handoff_time(records: Sequence[dict[str, Any]]) -> float | None:
    """The time of the first change to HANDOFF among event records, None if there is none."""
    return next((float(r["t"]) for r in records if r["kind"] == "mode" and r.get("to") == Mode.HANDOFF.value), None)


# ------------------------------------------------------------------------------ the run
#: observations kept by time for the operator's designations (frames drawn on a console a
#: moment ago: 5 s at 10 frames/s)
OBSERVATION_RING = 50
#: the smallest angular radius of a designation (rad): a box drawn around a small detection
DESIGNATION_MIN_RADIUS_RAD = math.radians(0.5)


#: a designation on a video link's frame takes the pose of the nearest observation within this
#: time (s): the camera view may show frames the detector skipped.  At the pod's slew rate
#: (60 deg/s) a pose 0.3 s off is off by at most 18 deg, but an operator draws on a still view
#: (in MANUAL, once the pod has settled, the poses of neighbouring frames agree).
VIDEO_DESIGNATION_TOL_S = 0.3


class FrameUnknown(LookupError):
    """A designation on a frame the run no longer holds (or never stepped on)."""


class MissionRun:
    """One mission: ``supervisor`` stepped on the observations of ``drivers`` (module docstring).

    Args:
        drivers: the drivers (their time stamps are the run's clock, s).
        supervisor: a fresh supervisor for the mission (its plan is the mission's plan).
        duration_s: mission time limit (s), counted from ``t0_s``.
        t0_s: the clock's time at the start of the mission; None: the first observation's time
            (a real link, whose clock started before the mission).
        truth: ground truth, where a simulated world is behind the drivers.
        real_link: the drivers are a real link: the live state reports its health and the
            summary the number of frames stepped on.
        scenario, seed: what the record names the run after (None on a real link).
    """

    def __init__(self, drivers: DriverSet, supervisor: Supervisor, *, duration_s: float = math.inf,
                 t0_s: float | None = None, truth: GroundTruth | None = None, real_link: bool = False,
                 scenario: str | None = None, seed: int | None = None) -> None:
        if not duration_s > 0:
            raise ValueError(f"duration_s: must be > 0, got {duration_s!r}")
        self.drivers = drivers
        self.supervisor = supervisor
        self.plan = supervisor.plan
        self.duration_s = duration_s
        self.t0_s = t0_s
        self.truth = truth
        self.real_link = real_link
        self.scenario, self.seed = scenario, seed
        self.events: list[dict[str, Any]] = []
        self.modes: list[dict[str, Any]] = [{"t": 0.0, "mode": supervisor.mode.value, "reason": "initial"}]
        self.handoff_t: float | None = None
        self.min_distance_m = math.inf
        self.frames = 0
        self._last_t = -math.inf
        self._obs: Observation | None = None
        self._pending: list[OperatorCommand] = [OperatorCommand(OperatorKind.START)]
        #: the operator's commands as the steps took them: (the step's time, command), the run's
        #: own START left out (a replay of the run queues them again before the same steps)
        self.commands: list[tuple[float, OperatorCommand]] = []
        self._timed_out = False
        self._video_state: str | None = None
        self._recent_obs: deque[Observation] = deque(maxlen=OBSERVATION_RING)
        self._noted: list[dict[str, Any]] = []

    # -------------------------------------------------------------------- driving it
    @property
    def t_s(self) -> float:
        """Time of the latest observation on the drivers' clock, as in the events (0 before it)."""
        return 0.0 if self._obs is None else float(self._obs.t_s)

    @property
    def done(self) -> bool:
        return self.supervisor.mode in TERMINAL_MODES or self._timed_out

    def command(self, cmd: OperatorCommand) -> None:
        """Queue an operator command for the next step."""
        self._pending.append(cmd)

    def step(self, obs: Observation) -> list[dict[str, Any]]:
        """Step the supervisor on ``obs`` with the queued operator commands, send its commands to
        the drivers and return this step's event records (possibly none)."""
        self._last_t = obs.t_s
        if self.t0_s is None:
            self.t0_s = obs.t_s
        self._obs = obs
        self._recent_obs.append(obs)
        self.frames += 1
        cmds = tuple(self._pending)
        self._pending.clear()
        self.commands.extend((float(obs.t_s), c) for c in cmds if c.kind is not OperatorKind.START)
        actions = self.supervisor.step(obs, cmds)
        self.drivers.apply(actions.pod, actions.usv)
        new = record_events(actions.events, self.modes)
        if self._noted:
            new = [dict(e, t=obs.t_s) for e in self._noted] + new
            self._noted.clear()
        if self.handoff_t is None:
            self.handoff_t = handoff_time(new)
        self.events.extend(new)
        if self.truth is not None:
            self.min_distance_m = min(self.min_distance_m, self.truth.distance_usv_target_m)
        if obs.t_s - self.t0_s >= self.duration_s and self.supervisor.mode not in TERMINAL_MODES:
            self._timed_out = True
        return new

    def note(self, kind: str, reason: str, **data: Any) -> None:
        """An event of something done to the run from outside the supervisor (e.g. the detector's
        templates changed by a designation), recorded at the next step's time, before that step's
        own events."""
        self._noted.append({"t": self.t_s, "kind": kind, "reason": reason, **data})

    def observation_at(self, t_s: float, tol_s: float = 1e-6) -> Observation | None:
        """The observation stepped on nearest ``t_s`` (the frame's time, s) among the last
        :data:`OBSERVATION_RING`, if it is within ``tol_s`` of it; None if none is (or no longer) held."""
        best: Observation | None = None
        for obs in self._recent_obs:
            if abs(obs.t_s - t_s) <= tol_s and (best is None or abs(obs.t_s - t_s) < abs(best.t_s - t_s)):
                best = obs
        return best

    def designate(self, t_s: float, identity: str, u: float, v: float, width: float, height: float,
                  reason: str = "", tol_s: float = 1e-6) -> OperatorCommand:
        """Queue the operator's designation of a box drawn on the frame of time ``t_s``: centre
        (``u`` right, ``v`` down, in [-1, 1] as in :class:`~auslun_core.observation.Detection`),
        ``width`` and ``height`` as fractions of the image's; its line of sight in L is taken in
        that frame's pose (UAV attitude, pod angles and HFOV), its radius from the box's
        half-diagonal (at least :data:`DESIGNATION_MIN_RADIUS_RAD`).  Returns the command.

        ``tol_s``: the pose is the nearest observation's within this time of ``t_s``.  On the
        simulator every camera-view frame is an observation (the default, exact); on a video link
        the view may show a frame the detector skipped (it was busy), so the server takes the
        nearest observation within :data:`VIDEO_DESIGNATION_TOL_S`.

        Raises:
            FrameUnknown: the run does not hold that frame.
            ValueError: a bad identity or box (the message names the field).
        """
        if identity not in ("target", "usv"):
            raise ValueError(f"identity: must be target or usv, got {identity!r}")
        for name, x, lo, hi in (("box.u", u, -1.0, 1.0), ("box.v", v, -1.0, 1.0), ("box.width", width, 0.0, 2.0),
                                ("box.height", height, 0.0, 2.0)):
            if not (math.isfinite(x) and lo <= x <= hi) or (name in ("box.width", "box.height") and x <= 0):
                raise ValueError(f"{name}: must be in {'(0' if lo == 0 else '[-1'}, {hi:g}], got {x!r}")
        obs = self.observation_at(t_s, tol_s)
        if obs is None:
            held = f"{self._recent_obs[0].t_s:.2f}-{self._recent_obs[-1].t_s:.2f} s" if self._recent_obs else "none"
            raise FrameUnknown(f"the frame at t={t_s:.3f} s is not among the run's last {OBSERVATION_RING} frames "
                               f"(held: {held})")
        aspect = self.supervisor.params.aspect_ratio
        los = line_of_sight_L(obs, Detection(Identity(identity), 1.0, u, v, width), aspect)
        half = 0.5 * math.hypot(width * obs.pod.hfov_rad, height * vfov_from_hfov(obs.pod.hfov_rad, aspect))
        cmd = OperatorCommand(OperatorKind.DESIGNATE, identity=identity,
                              line_of_sight=(float(los[0]), float(los[1]), float(los[2])),
                              radius_rad=min(max(half, DESIGNATION_MIN_RADIUS_RAD), math.radians(45.0)),
                              reason=reason)
        self.command(cmd)
        return cmd

    def poll(self) -> list[dict[str, Any]] | None:
        """The frame clock: if the drivers have a new camera frame, observe and :meth:`step` on
        it (its events, possibly none); None when no new frame has come.

        A detector on a video stream may say how the stream is (``video_state``: ``streaming``,
        ``stalled``, ``backoff``, ...).  Each change is a ``video_link`` event with its reason.
        Without frames the supervisor is not stepped: the pod and the USV keep their last
        commands until the frames come back, and the operator is told.

        A pod that watches for other controllers (``take_notices``: the MAVLink pod, see
        :mod:`auslun_core.drivers.mavlink.contest`) gives ``pod_contest`` events: another GCS's pod
        commands, the gimbal taken or given back, the pod moved or zoomed off our command.  What
        the supervisor does about it comes as its own ``pod_fault`` event (hold, then go on).
        """
        video_events = self._video_link_events() + self._pod_contest_events()
        t_frame, _ = self.drivers.detector.detections()  # peek: observing consumes the laser and datalink
        if t_frame <= self._last_t:
            return video_events or None
        obs = self.drivers.observe()
        if obs.t_s <= self._last_t:  # pragma: no cover - the frame cannot go back between the two calls
            return video_events or None
        return video_events + self.step(obs)

    def _pod_contest_events(self) -> list[dict[str, Any]]:
        take = getattr(self.drivers.pod, "take_notices", None)
        if not callable(take):
            return []
        out = []
        for n in take():
            ev = {"t": self.t_s, "kind": "pod_contest", "reason": n["reason"], "what": n["what"],
                  "contest": n["contest"]}
            ev.update({k: n[k] for k in ("by", "command", "result", "count") if k in n})
            out.append(ev)
        self.events.extend(out)
        return out

    def _video_link_events(self) -> list[dict[str, Any]]:
        state = getattr(self.drivers.detector, "video_state", None)
        if not isinstance(state, str) or state == self._video_state:
            return []
        first, self._video_state = self._video_state is None, state
        if first and state == "streaming":
            return []
        reason = {"streaming": "video frames are arriving again",
                  "stalled": "no video frame for a while: the supervisor holds until frames come back",
                  "backoff": "the video stream failed; reconnecting with back-off",
                  "connecting": "opening the video stream"}.get(state, f"video stream {state}")
        ev = {"t": self.t_s, "kind": "video_link", "reason": reason, "state": state}
        self.events.append(ev)
        return [ev]

    # -------------------------------------------------------------------- what it produced
    @property
    def outcome(self) -> str:
        mode = self.supervisor.mode
        return "handoff" if mode is Mode.DONE else "aborted" if mode is Mode.ABORTED else "timeout"

    def target_error_m(self) -> float | None:
        """Horizontal error of the target estimate against the truth (None without either), the
        estimate carried to the truth's time at its velocity (it may date from a fraction of a
        second before)."""
        tgt = self.supervisor.target_estimate
        if self.truth is None or tgt is None or not tgt.valid:
            return None
        return float(np.hypot(*(carried(tgt, self.truth.t_s)[:2] - np.asarray(self.truth.target_position_m)[:2])))

    def result(self) -> MissionResult:
        """The run's record so far (complete once :attr:`done`)."""
        sup = self.supervisor
        truth = self.truth
        return MissionResult(
            scenario=self.scenario, seed=self.seed, outcome=self.outcome, time_to_handoff_s=self.handoff_t,
            target_error_m=self.target_error_m(),
            min_usv_target_distance_m=None if truth is None else float(self.min_distance_m),
            modes=self.modes, recoveries=[asdict(r) for r in sup.recoveries],
            revisits=[{**{k: v for k, v in asdict(r).items() if k != "phases"},
                       "usv_out_of_view_s": r.usv_out_of_view_s} for r in sup.revisits],
            estimator={"target": {**counters(sup.target.counters), "laser_ambiguous": sup.laser_ambiguous,
                                  "seen_in_passing": sup.target_seen_in_passing},
                       "usv": counters(sup.usv.counters)},
            events=self.events, sim_time_s=self.t_s if truth is None else truth.t_s,
        )

    def summary(self) -> dict[str, Any]:
        """The run summary the server stores: :meth:`result` as a dict without events, plus the
        frames stepped on for a real link."""
        d = self.result().to_dict()
        if self.real_link:
            d["frames"] = self.frames
        return d

    def _navigation(self, heading_rad: float, sigma_rad: float, distance_m: float) -> NavigationState:
        ic = self.supervisor.intercept
        if ic is None:
            return NavigationState(heading_rad, sigma_rad, distance_m)
        c = ic.covariance_m2
        return NavigationState(heading_rad, sigma_rad, distance_m,
                               (float(ic.point_m[0]), float(ic.point_m[1])), float(ic.time_to_go_s),
                               math.sqrt(max(float(c[0, 0] + c[1, 1]), 0.0)))

    def state(self) -> RunState:
        """The live state (SI units, radians)."""
        sup = self.supervisor
        tgt = TrackState.of(sup.target_estimate, sup.measured_t_s.get("target"))
        usv = TrackState.of(sup.usv_estimate, sup.measured_t_s.get("usv"))
        dist = None
        if tgt is not None and usv is not None:
            dist = math.hypot(tgt.position_m[0] - usv.position_m[0], tgt.position_m[1] - usv.position_m[1])
        obs = self._obs
        pod = uav = att = None
        if obs is not None:
            pod = PodState(obs.pod.pitch_rad, obs.pod.yaw_rad, obs.pod.hfov_rad)
            p = np.asarray(obs.uav_position_m, dtype=float)
            uav = (float(p[0]), float(p[1]), float(p[2]))
            r, pt, y = obs.uav_attitude_rad
            att = (float(r), float(pt), float(y))
        nav = sup.usv_command
        truth = None
        if self.truth is not None:
            t, u = np.asarray(self.truth.target_position_m), np.asarray(self.truth.usv_position_m)
            truth = TruthState((float(t[0]), float(t[1])), (float(u[0]), float(u[1])))
        link = (LinkState(None if obs is None else bool(obs.link_ok), self.frames,
                          None if obs is None else obs.pod_fault) if self.real_link else None)
        return RunState(
            t_s=self.t_s, mode=sup.mode, plan_progress=float(sup.scan.progress), pod=pod, uav_position_m=uav,
            uav_attitude_rad=att,
            target=tgt, usv=usv, usv_target_distance_m=dist,
            navigation=None if nav is None else self._navigation(nav.heading_rad, nav.heading_sigma_rad,
                                                                 nav.distance_m),
            truth=truth, link=link, scan=ScanProgressState.of(sup.scan, self.t_s))


__all__ = ["VIDEO_DESIGNATION_TOL_S", "FrameUnknown", "GroundTruth", "LinkState", "MissionResult", "MissionRun",
           "NavigationState", "PodState", "RunState", "ScanProgressState", "TrackState", "TruthState", "counters",
           "handoff_time", "record_events"]

"""Track lifecycle: one gated recursive bearing-range estimator per vessel, and the two
non-recursive baselines of the paper behind the same ``step(obs)`` interface.

The range source is a property of the track (``RangeSource.LASER`` for the
non-cooperative target, ``RangeSource.DATALINK`` for the cooperative USV).  The schedule
(``paper``: bearing-range pairs only; ``async``: also bearing-only updates between ranges)
is separate from the gates.  Options that go beyond the paper, each measurable against
:meth:`TrackerParams.paper_faithful`: the datalink quantization term in R, the asynchronous
schedule, the chi-square innovation gate with a re-initialisation after too many consecutive
rejections, and track integrity (:mod:`auslun_core.estimation.initiation`): a track starts only
on mutually consistent bearing-range frames, is started again when the ranges it refuses agree
with each other, and its speed is held to the vessel class's by a pseudo-measurement.
"""

from __future__ import annotations

import math
from collections import Counter, deque
from dataclasses import dataclass, field, replace
from typing import Literal, Protocol

import numpy as np

from auslun_core.estimation import model
from auslun_core.estimation.ekf import CVFilter, ellipse_xy
from auslun_core.estimation.gating import CHI2_999, FrameCue, GateParams, RangeSource, Reason, bearing_gate, range_gate
from auslun_core.estimation.initiation import Conversion, DivergenceMonitor, PairInitiator, agree, convert
from auslun_core.types import FloatArray

Schedule = Literal["paper", "async"]


@dataclass(frozen=True)
class BearingObservation:
    """One camera frame as the estimator sees it.

    Attributes:
        t_s: frame time (s).
        uav_position_m: p_u in L (m).
        R_L_C: camera-to-local rotation (UAV attitude times pod angles).
        alpha_rad, epsilon_rad: camera azimuth (left +) and elevation (down +) of the
            tracking point; NaN without a detection.
        cue: what the gates need (detection, confidence, image point, settled, range).
        laser_range_m, datalink_range_m: ranges that arrived with this frame (None: none).
    """

    t_s: float
    uav_position_m: FloatArray
    R_L_C: FloatArray
    alpha_rad: float
    epsilon_rad: float
    detected: bool
    confidence: float
    u: float
    v: float
    settled: bool = True
    laser_range_m: float | None = None
    datalink_range_m: float | None = None

    def range_for(self, source: RangeSource) -> float | None:
        return self.laser_range_m if source is RangeSource.LASER else self.datalink_range_m

    def cue(self, source: RangeSource) -> FrameCue:
        return FrameCue(self.detected, self.confidence, self.u, self.v, self.settled, self.range_for(source))


@dataclass(frozen=True)
class TrackerParams:
    """Estimator options.

    Attributes:
        source: range modality of the track.
        schedule: ``paper`` or ``async``.
        model_quantization: add q^2/12 to the datalink range variance.
        innovation_gate: chi-square test (p = 0.999) on the normalised innovation.
        max_consecutive_rejects: frames in a row with nothing fused after which a confirmed
            track is re-initialised from the next gated bearing-range frame.
        max_bearing_rejects: frames in a row whose bearing was refused (while ranges still
            agreed) after which a confirmed track is re-initialised: a bearing-outlier burst
            shorter than this (5 s at 10 Hz) is ridden out on the ranges.
        confirm_updates: bearing updates after which a new track is confirmed; until then
            ``tentative_max_rejects`` bearing rejections in a row re-initialise it (a track
            started on an outlier frame is replaced within a second).
        init_speed_sigma_m_s: prior velocity sigma at initialisation; None: half the vessel
            class's ``max_speed_m_s`` (its top speed at 2 sigma).
        max_speed_m_s: the vessel class's top horizontal speed (m/s): the USV's top speed, the
            target's largest drift (mission file, ``vessels``).
        init_frames: mutually consistent gated bearing-range frames (within ``init_window_s``)
            a track starts on; 1 is the paper's "first gated frame".
        init_window_s: how far apart those frames may be (s).
        init_separation_s: how far apart they must be at least (s): set it longer than the
            link's outlier bursts last, so that two frames of one burst do not start a track
            (0 by default: on the harsh-far family 1.5 s moved the worst log rather than
            removing it, at one range of start-up latency).
        divergence_ranges: ranges in a row refused by the innovation gate, while the bearings
            are fused, that agree with each other: the track has run away and is started again
            from them; 0: never.
        reinit_holdoff_s: at most one such re-initialisation per this long (hysteresis).
        reacquire_gap_s: after this long without a fused range (a datalink outage, ranges
            refused), while the predicted range sigma exceeds 2 measurement sigmas, the first
            range back is fused provisionally: if the next range disagrees with it, the track is
            rolled back to before it (an outlier there passes the innovation gate, whose range
            sigma has grown) and that range is provisional in its turn; 0: never.
        nis_window: fused frames over which the normalised innovation squared (NIS / dof) is
            averaged; when the mean exceeds ``nis_inflate_above`` the track is overconfident
            (a young track that absorbed an outlier burst): its covariance is inflated by the
            mean, so that the correct measurements pull it back at once; 0: never.
        speed_constraint: hold the speed to ``max_speed_m_s`` by a pseudo-measurement of sigma
            ``speed_constraint_sigma_m_s`` when it exceeds it.
        noise: measurement and process noise.
        gates: measurement-condition terms.
    """

    source: RangeSource = RangeSource.DATALINK
    schedule: Schedule = "async"
    model_quantization: bool = True
    innovation_gate: bool = True
    max_consecutive_rejects: int = 20
    max_bearing_rejects: int = 50
    confirm_updates: int = 5
    tentative_max_rejects: int = 3
    init_speed_sigma_m_s: float | None = None
    max_speed_m_s: float = 8.0
    init_frames: int = 2
    init_window_s: float = 8.0
    init_separation_s: float = 0.0
    divergence_ranges: int = 4
    reinit_holdoff_s: float = 10.0
    reacquire_gap_s: float = 1.5
    nis_window: int = 20
    nis_inflate_above: float = 2.5
    speed_constraint: bool = True
    speed_constraint_sigma_m_s: float = 2.0
    noise: model.NoiseParams = field(default_factory=model.NoiseParams)
    gates: GateParams = field(default_factory=GateParams)

    def __post_init__(self) -> None:
        if self.schedule not in ("paper", "async"):
            raise ValueError(f"schedule: must be 'paper' or 'async', got {self.schedule!r}")
        for name in ("max_consecutive_rejects", "max_bearing_rejects", "tentative_max_rejects"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name}: must be >= 1, got {getattr(self, name)!r}")
        if self.confirm_updates < 0:
            raise ValueError(f"confirm_updates: must be >= 0, got {self.confirm_updates!r}")
        if self.init_speed_sigma_m_s is not None and not self.init_speed_sigma_m_s > 0:
            raise ValueError(f"init_speed_sigma_m_s: must be > 0, got {self.init_speed_sigma_m_s!r}")
        for name in ("max_speed_m_s", "init_window_s", "speed_constraint_sigma_m_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}: must be > 0, got {getattr(self, name)!r}")
        if self.init_frames < 1:
            raise ValueError(f"init_frames: must be >= 1, got {self.init_frames!r}")
        for name in ("divergence_ranges", "reinit_holdoff_s", "reacquire_gap_s", "nis_window"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name}: must be >= 0, got {getattr(self, name)!r}")

    def paper_faithful(self) -> TrackerParams:
        """The paper's estimator: pairs only, the datalink as a sigma_rho sensor, no
        innovation gate, a track started on the first gated frame, no integrity checks (the
        measurement gates are kept as configured)."""
        return replace(self, schedule="paper", model_quantization=False, innovation_gate=False, init_frames=1,
                       divergence_ranges=0, reacquire_gap_s=0.0, nis_window=0, speed_constraint=False)

    @property
    def quantized(self) -> bool:
        return self.source is RangeSource.DATALINK and self.model_quantization

    @property
    def speed_prior_sigma_m_s(self) -> float:
        """The velocity prior of a new track (m/s)."""
        return self.init_speed_sigma_m_s if self.init_speed_sigma_m_s is not None else 0.5 * self.max_speed_m_s


@dataclass(frozen=True)
class TrackEstimate:
    """The estimate after one frame.

    Attributes:
        t_s: frame time.
        x: state (NaN before the first estimate).
        P: covariance (NaN before the first estimate).
        updated: this frame changed the estimate.
        reason: what the frame gave (ACCEPTED / BEARING_ONLY) or why it gave nothing.
        event: a lifecycle event on this frame (initialised, re-initialised), else None.
    """

    t_s: float
    x: FloatArray
    P: FloatArray
    updated: bool
    reason: str
    event: str | None = None

    @property
    def valid(self) -> bool:
        return bool(np.isfinite(self.x[0]))

    @property
    def position_sigma_m(self) -> float:
        """Horizontal position sigma sqrt(P_xx + P_yy) (m): the confidence shown to guidance."""
        return math.sqrt(max(float(self.P[0, 0] + self.P[1, 1]), 0.0)) if self.valid else math.inf

    def ellipse(self, k_sigma: float = 1.0) -> tuple[float, float, float]:
        return ellipse_xy(self.P, k_sigma)


BEARING_ONLY = "bearing_only"
RANGE_ONLY = "range_only"
_NAN6 = np.full(6, np.nan)
_NAN66 = np.full((6, 6), np.nan)


class Estimator(Protocol):
    """What the recursive estimator and the baselines share."""

    def step(self, obs: BearingObservation) -> TrackEstimate: ...

    @property
    def counters(self) -> dict[str, int]: ...


def initial_state(obs: BearingObservation, rho: float, p: TrackerParams) -> tuple[FloatArray, FloatArray]:
    """Position from direct conversion, covariance J R J^T from the measurement noise; zero
    velocity with the prior speed sigma."""
    n = p.noise
    pos = model.bearing_range_to_local(rho, obs.alpha_rad, obs.epsilon_rad, obs.uav_position_m, obs.R_L_C)
    J = model.conversion_jacobian(rho, obs.alpha_rad, obs.epsilon_rad, obs.R_L_C)
    Rm = np.diag([n.range_variance_m2(p.quantized), n.azimuth_sigma_rad**2, n.elevation_sigma_rad**2])
    P = np.zeros((6, 6))
    P[:3, :3] = J @ Rm @ J.T
    P[3:, 3:] = np.eye(3) * p.speed_prior_sigma_m_s**2
    x = np.concatenate([pos, np.zeros(3)])
    return x, P


class VesselTracker:
    """The gated recursive bearing-range estimator of one vessel (the paper's f_t / f_v)."""

    def __init__(self, params: TrackerParams | None = None) -> None:
        self.params = params or TrackerParams()
        p = self.params
        self.filter: CVFilter | None = None
        self._counts: Counter[str] = Counter()  # one outcome per frame
        self._extra: Counter[str] = Counter()  # range-level and lifecycle counts
        self._rejects_in_row = 0  # frames in a row with nothing fused
        self._bearing_rejects = 0  # frames in a row whose bearing was refused
        self._updates_since_init = 0
        self._R_full = p.noise.R(p.quantized)
        self._R_conv = self._R_full[:3, :3]
        self._initiator = PairInitiator(p.init_frames, p.init_window_s, p.max_speed_m_s, p.init_separation_s)
        self._divergence = DivergenceMonitor(p.divergence_ranges, 2.0 * p.init_window_s, p.reinit_holdoff_s,
                                             p.max_speed_m_s)
        self._last_range_s = -math.inf  # when a range was last fused
        self._nis: deque[float] = deque(maxlen=max(p.nis_window, 1))  # NIS / dof of the last fused frames
        self._held: Conversion | None = None  # the first range back after an outage, provisional
        # the track before a divergence re-initialisation or a confirmed provisional range, and
        # until when it may be restored
        self._previous: tuple[CVFilter, float] | None = None
        self._witness: Conversion | None = None  # a refused range the previous track accepts
        self._held_state: tuple[FloatArray, FloatArray, float] = (_NAN6, _NAN66, 0.0)  # the track before it
        self._held_last_range_s = -math.inf
        #: a range back after an outage is provisional when the predicted range variance S_rr
        #: exceeds this (2 measurement sigmas, squared, plus the measurement's own variance)
        self._reacquire_s2 = 5.0 * float(self._R_full[0, 0])

    @property
    def confirmed(self) -> bool:
        """The track has had ``confirm_updates`` accepted updates since its (re-)initialisation."""
        return self.filter is not None and self._updates_since_init >= self.params.confirm_updates

    @property
    def counters(self) -> dict[str, int]:
        """Frames by outcome (``accepted``, ``bearing_only``, ``range_only``, ``initialising``
        (a gated bearing-range frame not yet confirmed by a consistent one), or the rejection
        reason), plus ``frames``, ``reinitialisations`` (``reinit_divergence`` of them on
        ranges that agreed with each other against the track), ``speed_constrained`` (velocity
        pseudo-measurements), ``range_outliers`` / ``bearing_outliers`` (the half of a
        bearing-range frame the innovation gate refused) and ``range_<reason>`` for ranges lost
        to a measurement-gate term on frames whose bearing was still fused."""
        return {**self._counts, **self._extra, "frames": sum(self._counts.values())}

    def _estimate(self, t: float, updated: bool, reason: str, event: str | None = None) -> TrackEstimate:
        f = self.filter
        if f is None:
            return TrackEstimate(t, _NAN6, _NAN66, updated, reason, event)
        return TrackEstimate(t, f.x.copy(), f.P.copy(), updated, reason, event)

    def _convert(self, obs: BearingObservation, rho: float) -> Conversion:
        return convert(obs.t_s, rho, obs.alpha_rad, obs.epsilon_rad, obs.uav_position_m, obs.R_L_C, self._R_conv)

    def _initialise(self, obs: BearingObservation, rho: float, event: str) -> TrackEstimate:
        p = self.params
        self._initiator.clear()
        x, P = initial_state(obs, rho, p)
        self.filter = CVFilter(x, P, obs.t_s, p.noise.accel_sigma_m_s2)
        # the conversion did not use the water-plane component: fuse it now
        z = np.array([rho, obs.alpha_rad, obs.epsilon_rad, float(obs.uav_position_m[2])])
        y, S_inv, PHt, _ = self.filter.innovation(z, (3,), obs.uav_position_m, obs.R_L_C, self._R_full)
        self.filter.update(y, S_inv, PHt)
        self._rejects_in_row = 0
        self._bearing_rejects = 0
        self._updates_since_init = 0
        self._divergence.reset(obs.t_s)
        self._last_range_s = obs.t_s
        self._held = None
        self._nis.clear()
        self._previous = self._witness = None
        self._counts[Reason.ACCEPTED.value] += 1
        if event.startswith("re"):
            self._extra["reinitialisations"] += 1
        return self._estimate(obs.t_s, True, Reason.ACCEPTED.value, event)

    def _needs_reinit(self) -> str | None:
        p = self.params
        if self.confirmed:
            if self._rejects_in_row >= p.max_consecutive_rejects:
                return f"{self._rejects_in_row} consecutive frames with nothing fusable"
            if self._bearing_rejects >= p.max_bearing_rejects:
                return f"{self._bearing_rejects} consecutive bearing rejections"
            return None
        if self._bearing_rejects >= p.tentative_max_rejects:
            return f"{self._bearing_rejects} consecutive bearing rejections of the tentative track"
        return None

    def step(self, obs: BearingObservation) -> TrackEstimate:
        """Process one frame: predict, gate, update (or predict only)."""
        p = self.params
        cue = obs.cue(p.source)
        full = range_gate(cue, p.source, p.gates)
        rho = obs.range_for(p.source)
        ranged = full is Reason.ACCEPTED and rho is not None
        f = self.filter
        if f is None:
            if ranged and rho is not None and self._initiator.offer(self._convert(obs, rho)):
                n = p.init_frames
                how = "the first gated bearing-range frame" if n == 1 else f"{n} consistent gated bearing-range frames"
                return self._initialise(obs, rho, f"initialised from {how}")
            reason = "initialising" if ranged else full.value
            self._counts[reason] += 1
            return self._estimate(obs.t_s, False, reason)
        f.predict(obs.t_s)
        if ranged and rho is not None:
            return self._ranged_step(obs, rho)
        if p.schedule == "async" and bearing_gate(cue, p.gates) is Reason.ACCEPTED:
            if rho is not None:
                self._extra[f"range_{full.value}"] += 1
            z = np.array([np.nan, obs.alpha_rad, obs.epsilon_rad, float(obs.uav_position_m[2])])
            if self._try_update(obs, z, model.BEARING_ONLY):
                return self._fused(obs.t_s, BEARING_ONLY, bearing=True)
            return self._nothing_fused(obs.t_s)
        self._counts[full.value] += 1
        return self._estimate(obs.t_s, False, full.value)

    def _ranged_step(self, obs: BearingObservation, rho: float) -> TrackEstimate:
        """A gated bearing-range frame on a running track: re-initialise if the track is lost
        (on consistent frames), else fuse what agrees with it, and watch the ranges it refuses."""
        asyn = self.params.schedule == "async"
        why = self._needs_reinit()
        if why is not None and self._initiator.offer(self._convert(obs, rho)):
            return self._initialise(obs, rho, f"re-initialised after {why}")
        z = np.array([rho, obs.alpha_rad, obs.epsilon_rad, float(obs.uav_position_m[2])])
        self._provisional(obs, rho)
        if self._try_update(obs, z, model.FULL):
            self._range_fused(obs.t_s)
            return self._fused(obs.t_s, Reason.ACCEPTED.value, bearing=True)
        if self._revert(obs, rho, z):
            return self._initialise(obs, rho, "re-initialised on a range the track before its last jump agrees "
                                              "with: the ranges that moved it were a consistent outlier burst")
        # one of the two is an outlier: keep what agrees with the track
        if asyn and self._try_update(obs, z, model.BEARING_ONLY):
            self._extra["range_outliers"] += 1
            diverged = self._divergence.refused(self._convert(obs, rho))
            if diverged is not None:
                self._extra["reinit_divergence"] += 1
                previous = self.filter
                est = self._initialise(obs, rho, f"re-initialised: {diverged}")
                if previous is not None:  # kept for the hold-off: the burst may have been the ranges' fault
                    self._previous = (previous, obs.t_s + self.params.reinit_holdoff_s)
                return est
            return self._fused(obs.t_s, BEARING_ONLY, bearing=True)
        if asyn and self._try_update(obs, z, model.RANGE_ONLY):
            self._range_fused(obs.t_s)
            self._extra["bearing_outliers"] += 1
            return self._fused(obs.t_s, RANGE_ONLY, bearing=False)
        return self._nothing_fused(obs.t_s)

    def _revert(self, obs: BearingObservation, rho: float, z: FloatArray) -> bool:
        """After a divergence re-initialisation or a confirmed provisional range, two ranges in a
        row that the track refuses, that agree with each other and that the previous track
        (predicted to now) accepts mean the ranges that moved the track were a consistent
        outlier burst (a stale relay): True, and the track is started again on them (the
        previous one missed the bearings since, so it is the witness, not the new track).  Only
        within ``reinit_holdoff_s`` of the change."""
        if self._previous is None:
            return False
        prev, until_s = self._previous
        if obs.t_s > until_s:
            self._previous = self._witness = None
            return False
        prev.predict(obs.t_s)
        _, _, _, nis = prev.innovation(z, model.FULL, obs.uav_position_m, obs.R_L_C, self._R_full)
        if nis > CHI2_999[len(model.FULL)]:
            self._witness = None
            return False
        conv = self._convert(obs, rho)
        first, self._witness = self._witness, conv
        if first is None or not agree(first, conv, self.params.max_speed_m_s):
            return False
        self._previous = self._witness = None
        self._extra["reinit_reverted"] += 1
        return True

    def _provisional(self, obs: BearingObservation, rho: float) -> None:
        """The first range back after an outage is fused provisionally (``reacquire_gap_s``);
        the next range confirms it, or, disagreeing with it, rolls the track back to before it
        (predicted to now), so that a lone outlier cannot move a track whose range sigma has
        grown."""
        f = self.filter
        assert f is not None
        held = self._held
        if held is not None:
            conv = self._convert(obs, rho)
            x, P, t = self._held_state
            self._held = None
            if agree(held, conv, self.params.max_speed_m_s):
                return  # confirmed
            f.x, f.P, f.t_s = x, P, t
            f.predict(obs.t_s)
            self._last_range_s = self._held_last_range_s
            self._extra["range_rolled_back"] += 1
            # this range is then the first back after the outage: provisional in its turn
        gap = self.params.reacquire_gap_s
        if gap <= 0 or obs.t_s - self._last_range_s <= gap:
            return
        z = np.array([rho, obs.alpha_rad, obs.epsilon_rad, float(obs.uav_position_m[2])])
        _, S_inv, _, _ = f.innovation(z, (0,), obs.uav_position_m, obs.R_L_C, self._R_full)
        if 1.0 / float(S_inv[0, 0]) <= self._reacquire_s2:
            return  # the predicted range is still known about as well as one measurement
        self._held = self._convert(obs, rho)
        self._held_state = (f.x.copy(), f.P.copy(), f.t_s)
        self._held_last_range_s = self._last_range_s

    def _range_fused(self, t_s: float) -> None:
        self._divergence.reset()
        self._last_range_s = t_s

    def _fused(self, t: float, outcome: str, *, bearing: bool) -> TrackEstimate:
        p = self.params
        f = self.filter
        if p.speed_constraint and f is not None and f.constrain_speed(p.max_speed_m_s, p.speed_constraint_sigma_m_s):
            self._extra["speed_constrained"] += 1
        self._counts[outcome] += 1
        self._rejects_in_row = 0
        if bearing:
            self._bearing_rejects = 0
            self._updates_since_init += 1
        else:
            self._bearing_rejects += 1
        return self._estimate(t, True, outcome)

    def _nothing_fused(self, t: float) -> TrackEstimate:
        self._counts[Reason.OUTLIER.value] += 1
        self._rejects_in_row += 1
        self._bearing_rejects += 1
        return self._estimate(t, False, Reason.OUTLIER.value)

    def _try_update(self, obs: BearingObservation, z: FloatArray, rows: tuple[int, ...]) -> bool:
        f = self.filter
        assert f is not None
        y, S_inv, PHt, nis = f.innovation(z, rows, obs.uav_position_m, obs.R_L_C, self._R_full)
        if self.params.innovation_gate and nis > CHI2_999[len(rows)]:
            return False
        f.update(y, S_inv, PHt)
        self._watch_nis(nis / len(rows))
        return True

    def _watch_nis(self, nis_per_dof: float) -> None:
        """Windowed NIS: a consistent track averages 1 per degree of freedom; far above it the
        track is overconfident and its covariance is inflated by the mean (``nis_window``)."""
        p = self.params
        if p.nis_window <= 0:
            return
        w = self._nis
        w.append(nis_per_dof)
        if len(w) == p.nis_window:
            mean = sum(w) / len(w)
            if mean > p.nis_inflate_above:
                f = self.filter
                assert f is not None
                f.P = f.P * mean
                w.clear()
                self._extra["nis_inflations"] += 1


# ------------------------------------------------------------------------------ baselines
class DirectConversion:
    """Baseline: instantaneous bearing-range conversion of each gated frame (eqs.
    target_camera_position, target_inertial_position); held between frames."""

    def __init__(self, params: TrackerParams | None = None) -> None:
        self.params = params or TrackerParams()
        self._last: TrackEstimate | None = None
        self._counts: Counter[str] = Counter()

    @property
    def counters(self) -> dict[str, int]:
        return {**self._counts, "frames": sum(self._counts.values())}

    def _convert(self, obs: BearingObservation) -> tuple[FloatArray, FloatArray] | None:
        p = self.params
        reason = range_gate(obs.cue(p.source), p.source, p.gates)
        rho = obs.range_for(p.source)
        if reason is not Reason.ACCEPTED or rho is None:
            self._counts[reason.value] += 1
            return None
        self._counts[Reason.ACCEPTED.value] += 1
        return initial_state(obs, rho, p)

    def step(self, obs: BearingObservation) -> TrackEstimate:
        got = self._convert(obs)
        if got is None:
            last = self._last
            x = last.x if last is not None else _NAN6
            P = last.P if last is not None else _NAN66
            return TrackEstimate(obs.t_s, x, P, False, "held")
        x, P = got
        x[3:] = np.nan
        self._last = TrackEstimate(obs.t_s, x, P, True, Reason.ACCEPTED.value)
        return self._last


class MeanFilter(DirectConversion):
    """Baseline: running mean of the direct estimates (the paper's mean filter)."""

    def __init__(self, params: TrackerParams | None = None) -> None:
        super().__init__(params)
        self._sum = np.zeros(3)
        self._n = 0
        self._P_sum = np.zeros((3, 3))

    def step(self, obs: BearingObservation) -> TrackEstimate:
        got = self._convert(obs)
        if got is not None:
            x, P = got
            self._sum += x[:3]
            self._P_sum += P[:3, :3]
            self._n += 1
            mean = np.concatenate([self._sum / self._n, np.full(3, np.nan)])
            cov = np.full((6, 6), np.nan)
            cov[:3, :3] = self._P_sum / (self._n * self._n)  # covariance of the mean of independent frames
            self._last = TrackEstimate(obs.t_s, mean, cov, True, Reason.ACCEPTED.value)
            return self._last
        last = self._last
        return TrackEstimate(obs.t_s, last.x if last else _NAN6, last.P if last else _NAN66, False, "held")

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
with each other (or, while it is tentative, when the bearings it refuses do), and its speed is
held to the vessel class's by a pseudo-measurement.  The filter is the constant-velocity EKF
with the vessel's turn rate as a seventh state (:mod:`auslun_core.estimation.turn`; the paper's
plain constant-velocity model with ``turn=None``), or the stationary + constant-velocity IMM.
"""

from __future__ import annotations

import math
from collections import Counter, deque
from dataclasses import replace
from typing import Protocol

import numpy as np

from auslun_core.estimation import model
from auslun_core.estimation.ekf import CVFilter
from auslun_core.estimation.gating import CHI2_999, Reason, bearing_gate, range_gate
from auslun_core.estimation.imm import IMMFilter
from auslun_core.estimation.initiation import Conversion, DivergenceMonitor, PairInitiator, agree, convert
from auslun_core.estimation.track import BearingObservation, TrackerParams, TrackEstimate
from auslun_core.estimation.turn import TurnFilter
from auslun_core.types import FloatArray

BEARING_ONLY = "bearing_only"
RANGE_ONLY = "range_only"
#: the track-integrity counters of :attr:`VesselTracker.counters` (not frame outcomes)
INTEGRITY_COUNTERS = ("reinitialisations", "reinit_divergence", "reinit_reverted", "reinit_bearings",
                      "reinit_bearings_undone", "range_rolled_back", "range_held_back", "range_unconfirmed",
                      "nis_inflations", "speed_constrained")
#: the filter of a track: one constant-velocity model, or the stationary + CV IMM
TrackFilter = CVFilter | IMMFilter  # TurnFilter is a CVFilter

#: the reasons :func:`range_gate` gives only after the bearing terms passed
_RANGE_TERMS = frozenset({Reason.ACCEPTED, Reason.OFF_CENTRE, Reason.NO_RANGE})
_NAN6 = np.full(6, np.nan)
_NAN66 = np.full((6, 6), np.nan)


def _snapshot(f: TrackFilter) -> tuple[FloatArray, FloatArray, float]:
    """The filter's state, to be put back by :func:`_restore` (the turn filter's with its turn rate)."""
    if isinstance(f, TurnFilter):
        return f.snapshot()
    return f.x.copy(), f.P.copy(), f.t_s


def _restore(f: TrackFilter, snap: tuple[FloatArray, FloatArray, float]) -> None:
    if isinstance(f, TurnFilter):
        f.restore(snap)
    else:
        f.x, f.P, f.t_s = snap


def _moving(f: TrackFilter) -> float | None:
    return f.moving_probability if isinstance(f, IMMFilter) else None


class Estimator(Protocol):
    """What the recursive estimator and the baselines share."""

    def step(self, obs: BearingObservation) -> TrackEstimate: ...

    @property
    def counters(self) -> dict[str, int]: ...


def initial_state(obs: BearingObservation, rho: float, p: TrackerParams,
                  range_variance_m2: float | None = None) -> tuple[FloatArray, FloatArray]:
    """Position from direct conversion, covariance J R J^T from the measurement noise (the
    range's variance ``range_variance_m2`` when the range is not a measurement); zero
    velocity with the prior speed sigma."""
    n = p.noise
    pos = model.bearing_range_to_local(rho, obs.alpha_rad, obs.epsilon_rad, obs.uav_position_m, obs.R_L_C)
    J = model.conversion_jacobian(rho, obs.alpha_rad, obs.epsilon_rad, obs.R_L_C)
    var_rho = n.range_variance_m2(p.quantized) if range_variance_m2 is None else range_variance_m2
    Rm = np.diag([var_rho, n.azimuth_sigma_rad**2, n.elevation_sigma_rad**2])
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
        self.filter: TrackFilter | None = None
        self._counts: Counter[str] = Counter()  # one outcome per frame
        self._extra: Counter[str] = Counter()  # range-level and lifecycle counts
        self._rejects_in_row = 0  # frames in a row with nothing fused
        self._bearing_rejects = 0  # frames in a row whose bearing was refused
        self._refused_bearings: deque[BearingObservation] = deque(
            maxlen=max(p.tentative_max_rejects, p.confirmed_bearing_reinit))
        self._updates_since_init = 0
        self._init_s = -math.inf  # when the track was (re-)initialised
        self._R_full = p.noise.R(p.quantized)
        self._bin_update = p.quantized and p.quantized_bins and p.noise.datalink_quantum_m > 0
        self._R_conv = self._R_full[:3, :3]
        self._R_mean: dict[int, FloatArray] = {1: self._R_full}  # R of a bearing averaged over n frames
        self._initiator = PairInitiator(p.init_frames, p.init_window_s, p.max_speed_m_s, p.init_separation_s)
        self._divergence = DivergenceMonitor(p.divergence_ranges, 2.0 * p.init_window_s, p.reinit_holdoff_s,
                                             p.max_speed_m_s)
        self._last_range_s = -math.inf  # when a range was last fused
        self._nis: deque[float] = deque(maxlen=max(p.nis_window, 1))  # NIS / dof of the last fused frames
        # the first range back after an outage, provisional: (t, range, fused or held back)
        self._held: tuple[float, float, bool] | None = None
        self._held_state: tuple[FloatArray, FloatArray, float] = (_NAN6, _NAN66, 0.0)  # the track before it
        self._held_last_range_s = -math.inf
        # the track before a divergence re-initialisation, and until when it may be restored
        self._previous: tuple[TrackFilter, float] | None = None
        self._witness: Conversion | None = None  # a refused range the previous track accepts
        # the track before a bearing re-initialisation (its bearing updates, until when it may
        # be restored), and how many bearings in a row it accepts that the new one refuses
        self._before_bearings: tuple[TrackFilter, int, float] | None = None
        self._before_accepts = 0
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
        ranges that agreed with each other against the track, ``reinit_reverted`` those undone;
        ``reinit_bearings`` those of a tentative track on the bearings it refused,
        ``reinit_bearings_undone`` those undone), ``range_rolled_back`` (provisional ranges
        after an outage that the next range contradicted), ``range_held_back`` (such ranges
        beyond 2 predicted sigmas, not fused until corroborated; ``held_back`` is the frame
        outcome in the paper schedule) and ``range_unconfirmed`` (those the next range
        contradicted), ``nis_inflations``,
        ``speed_constrained`` (velocity
        pseudo-measurements), ``range_outliers`` / ``bearing_outliers`` (the half of a
        bearing-range frame the innovation gate refused) and ``range_<reason>`` for ranges lost
        to a measurement-gate term on frames whose bearing was still fused."""
        return {**self._counts, **self._extra, "frames": sum(self._counts.values())}

    def _estimate(self, t: float, updated: bool, reason: str, event: str | None = None) -> TrackEstimate:
        f = self.filter
        if f is None:
            return TrackEstimate(t, _NAN6, _NAN66, updated, reason, event)
        return TrackEstimate(t, f.x.copy(), f.P.copy(), updated, reason, event, _moving(f))

    def _convert(self, obs: BearingObservation, rho: float) -> Conversion:
        return convert(obs.t_s, rho, obs.alpha_rad, obs.epsilon_rad, obs.uav_position_m, obs.R_L_C, self._R_conv)

    def _initialise(self, obs: BearingObservation, rho: float, event: str,
                    range_variance_m2: float | None = None) -> TrackEstimate:
        p = self.params
        self._initiator.clear()
        x, P = initial_state(obs, rho, p, range_variance_m2)
        sa = p.noise.accel_sigma_m_s2
        if p.imm is not None:
            self.filter = IMMFilter(x, P, obs.t_s, sa, p.imm)
        elif p.turn is not None:
            self.filter = TurnFilter(x, P, obs.t_s, sa, p.turn)
        else:
            self.filter = CVFilter(x, P, obs.t_s, sa)
        # the conversion did not use the water-plane component: fuse it now
        z = np.array([rho, obs.alpha_rad, obs.epsilon_rad, float(obs.uav_position_m[2])])
        y, S_inv, PHt, _ = self.filter.innovation(z, (3,), obs.uav_position_m, obs.R_L_C, self._R_full)
        self.filter.update(y, S_inv, PHt)
        self._rejects_in_row = 0
        self._bearing_rejects = 0
        self._refused_bearings.clear()
        self._updates_since_init = 0
        self._init_s = obs.t_s
        self._divergence.reset(obs.t_s)
        self._last_range_s = obs.t_s
        self._held = None
        self._nis.clear()
        self._previous = self._witness = None
        self._before_bearings = None
        self._before_accepts = 0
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

    def forget_velocity(self, sigma_m_s: float) -> None:
        """Start the velocity again from the prior: zero, ``sigma_m_s`` on each horizontal axis,
        uncorrelated with the position.  A few seconds of data cannot tell a slow drift from
        noise (nor from an outlier burst fused on the way); carried forward for minutes, such a
        velocity would move the prediction further than the drift itself.  The position and its
        covariance are kept."""
        if self.filter is not None:
            self.filter.forget_velocity(sigma_m_s)

    def predict(self, t_s: float) -> TrackEstimate:
        """The track predicted to ``t_s`` without a frame (reason ``predicted``): how a vessel
        out of view is carried forward, its covariance growing with the motion model.  The
        filter moves to ``t_s``; no frame is counted.  Invalid before the track starts."""
        f = self.filter
        if f is None:
            return TrackEstimate(t_s, _NAN6, _NAN66, False, "predicted")
        if t_s > f.t_s:
            f.predict(t_s)
        return TrackEstimate(f.t_s, f.x.copy(), f.P.copy(), False, "predicted", None, _moving(f))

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
        # the range condition failed on a range term (or passed without a track): the bearing
        # terms, which it checks first, passed; else ask the bearing gate
        bearing_ok = full in _RANGE_TERMS or bearing_gate(cue, p.gates) is Reason.ACCEPTED
        if p.schedule == "async" and bearing_ok:
            if rho is not None:
                self._extra[f"range_{full.value}"] += 1
            z = np.array([np.nan, obs.alpha_rad, obs.epsilon_rad, float(obs.uav_position_m[2])])
            if self._try_update(obs, z, model.BEARING_ONLY):
                return self._fused(obs.t_s, BEARING_ONLY, bearing=True)
            return self._nothing_fused(obs)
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
        if self._provisional(obs, rho):
            if asyn and self._try_update(obs, z, model.BEARING_ONLY):
                # held back is refused for now: the divergence monitor counts it, so that
                # agreeing ranges far from a track that ran off in an outage restart it
                return self._divergence_reinit(obs, rho) or self._fused(obs.t_s, BEARING_ONLY, bearing=True)
            if not asyn:
                self._counts["held_back"] += 1  # the frame's outcome; range_held_back counts the ranges
                return self._estimate(obs.t_s, False, "held_back")
            return self._nothing_fused(obs)
        if self._try_update(obs, z, model.FULL):
            self._range_fused(obs.t_s)
            return self._fused(obs.t_s, Reason.ACCEPTED.value, bearing=True)
        if self._revert(obs, rho, z):
            return self._initialise(obs, rho, "re-initialised on a range the track before its last jump agrees "
                                              "with: the ranges that moved it were a consistent outlier burst")
        # one of the two is an outlier: keep what agrees with the track
        if asyn and self._try_update(obs, z, model.BEARING_ONLY):
            self._extra["range_outliers"] += 1
            return self._divergence_reinit(obs, rho) or self._fused(obs.t_s, BEARING_ONLY, bearing=True)
        if asyn and self._try_update(obs, z, model.RANGE_ONLY):
            self._range_fused(obs.t_s)
            self._extra["bearing_outliers"] += 1
            return self._bearing_refused(obs) or self._fused(obs.t_s, RANGE_ONLY, bearing=False)
        return self._nothing_fused(obs)

    def _divergence_reinit(self, obs: BearingObservation, rho: float) -> TrackEstimate | None:
        """A range refused while the bearing was fused goes to the divergence monitor; when the
        refused ranges agree with each other the track is started again from them (the
        estimate of that re-initialisation), else None."""
        diverged = self._divergence.refused(self._convert(obs, rho))
        if diverged is None:
            return None
        self._extra["reinit_divergence"] += 1
        previous = self.filter
        est = self._initialise(obs, rho, f"re-initialised: {diverged}")
        if previous is not None:  # kept for the hold-off: the burst may have been the ranges' fault
            self._previous = (previous, obs.t_s + self.params.reinit_holdoff_s)
        return est

    def _revert(self, obs: BearingObservation, rho: float, z: FloatArray) -> bool:
        """After a divergence re-initialisation, two ranges in a row that the track refuses,
        that agree with each other and that the previous track (predicted to now) accepts mean
        the ranges that moved the track were a consistent outlier burst (a stale relay): True,
        and the track is started again on them (the previous one missed the bearings since, so
        it is the witness, not the new track).  Only within ``reinit_holdoff_s`` of the
        change."""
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

    def _provisional(self, obs: BearingObservation, rho: float) -> bool:
        """The first range back after an outage (``reacquire_gap_s``, while the predicted range
        sigma exceeds two measurement sigmas) is provisional: an outlier there passes the
        innovation gate, whose range sigma has grown.  Within 2 predicted sigmas it is fused,
        and the next range confirms it or, disagreeing with it, rolls the track back to before
        it (predicted to now); further out it is held back (True: fuse the frame's bearing
        only) until the next range agrees with it (then that one is fused) or disagrees (it is
        dropped, ``range_unconfirmed``).  Either way the disagreeing range is provisional in
        its turn, fused within 3 predicted sigmas after a held-back one (one of the two is an
        outlier, and it is the nearer).  Ranges are compared as ranges (chi-square, 1 dof, p = 0.999, on twice the
        range variance plus what the vessel class can move in between), not as conversions: a
        bearing outlier on either frame must not roll back a true range."""
        f = self.filter
        assert f is not None
        held = self._held
        contradicted = False
        if held is not None:
            t_held, rho_held, fused = held
            self._held = None
            d = rho - rho_held
            motion = 0.5 * self.params.max_speed_m_s * (obs.t_s - t_held)
            if d * d <= CHI2_999[1] * (2.0 * float(self._R_full[0, 0]) + motion * motion):
                return False  # confirmed (a held-back one: this range is fused in its place)
            if fused:
                _restore(f, self._held_state)
                f.predict(obs.t_s)
                self._last_range_s = self._held_last_range_s
                self._extra["range_rolled_back"] += 1
            else:
                self._extra["range_unconfirmed"] += 1
                contradicted = True
        gap = self.params.reacquire_gap_s
        if gap <= 0 or obs.t_s - self._last_range_s <= gap:
            return False
        z = np.array([rho, obs.alpha_rad, obs.epsilon_rad, float(obs.uav_position_m[2])])
        y, S_inv, _, _ = f.innovation(z, (0,), obs.uav_position_m, obs.R_L_C, self._R_full)
        s_rr = 1.0 / float(S_inv[0, 0])
        if s_rr <= self._reacquire_s2:
            return False  # the predicted range is still known about as well as one measurement
        # alone, a range must sit within 2 predicted sigmas to be fused; one that contradicts a
        # held-back range (so that one of the two is an outlier) within 3
        fuse = float(y[0]) ** 2 <= (9.0 if contradicted else 4.0) * s_rr
        self._held = (obs.t_s, rho, fuse)
        if fuse:
            self._held_state = _snapshot(f)
            self._held_last_range_s = self._last_range_s
            return False
        self._extra["range_held_back"] += 1
        return True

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
            self._before_accepts = 0
            self._refused_bearings.clear()
            self._updates_since_init += 1
        else:
            self._bearing_rejects += 1
        return self._estimate(t, True, outcome)

    def _nothing_fused(self, obs: BearingObservation) -> TrackEstimate:
        reinit = self._bearing_refused(obs)
        if reinit is not None:
            return reinit
        self._counts[Reason.OUTLIER.value] += 1
        self._rejects_in_row += 1
        self._bearing_rejects += 1
        return self._estimate(obs.t_s, False, Reason.OUTLIER.value)

    def _bearing_refused(self, obs: BearingObservation) -> TrackEstimate | None:
        """A gated bearing the track refused.  A track that refuses consecutive bearings which
        agree with each other (``tentative_max_rejects`` while tentative: it was started on the
        wrong bearings, e.g. two frames of one outlier burst whose ranges were right;
        ``confirmed_bearing_reinit`` once confirmed, within ``young_track_s`` of its start: an
        outlier burst dragged it sideways while its ranges still agree) is started again on
        the newest of them at the track's own predicted range, with that range's predicted
        variance (plus the measurement's), without waiting for a ranged frame.  The estimate
        of that re-initialisation, else None."""
        p = self.params
        f = self.filter
        if f is None or not p.bearing_reinit:
            return None
        back = self._bearings_undone(obs)
        if back is not None:
            return back
        refused = self._refused_bearings
        refused.append(obs)
        confirmed = self.confirmed
        if confirmed and obs.t_s - self._init_s > p.young_track_s:
            return None  # a mature track rides a consistent burst out on its ranges
        n = p.confirmed_bearing_reinit if confirmed else p.tentative_max_rejects
        if len(refused) < n:
            return None
        hz, Hp = model.measure_and_jacobian(f.x, obs.uav_position_m, obs.R_L_C)
        rho = float(hz[0])
        h = Hp[0]
        var_rho = float(h @ f.P[:3, :3] @ h) + float(self._R_full[0, 0])
        R = self._R_conv.copy()
        R[0, 0] = var_rho
        recent = list(refused)[-n:]
        convs = [convert(o.t_s, rho, o.alpha_rad, o.epsilon_rad, o.uav_position_m, o.R_L_C, R) for o in recent]
        newest = convs[-1]
        if not all(agree(c, newest, p.max_speed_m_s) for c in convs[:-1]):
            return None
        self._extra["reinit_bearings"] += 1
        before = (f, self._updates_since_init, obs.t_s + p.reinit_holdoff_s)
        which = "confirmed" if confirmed else "tentative"
        est = self._initialise(obs, rho, f"re-initialised on {n} consistent bearings the {which} track refused "
                                         "(at the track's range)", var_rho)
        self._before_bearings = before
        return est

    def _bearings_undone(self, obs: BearingObservation) -> TrackEstimate | None:
        """After a bearing re-initialisation, ``tentative_max_rejects`` bearings in a row that
        the new track refuses and the track before it (predicted to now) accepts mean the new
        one was started on an outlier burst: the track before is restored and fuses the
        bearing.  Only within ``reinit_holdoff_s`` of the change."""
        before = self._before_bearings
        if before is None:
            return None
        prev, updates, until_s = before
        if obs.t_s > until_s:
            self._before_bearings = None
            return None
        prev.predict(obs.t_s)
        z = np.array([np.nan, obs.alpha_rad, obs.epsilon_rad, float(obs.uav_position_m[2])])
        _, _, _, nis = prev.innovation(z, model.BEARING_ONLY, obs.uav_position_m, obs.R_L_C, self._R_of(obs))
        if nis > CHI2_999[len(model.BEARING_ONLY)]:
            self._before_accepts = 0
            return None
        self._before_accepts += 1
        if self._before_accepts < self.params.tentative_max_rejects:
            return None
        self.filter = prev
        self._updates_since_init = updates
        self._before_bearings = None
        self._before_accepts = 0
        self._refused_bearings.clear()
        self._bearing_rejects = self._rejects_in_row = 0
        self._extra["reinitialisations"] += 1
        self._extra["reinit_bearings_undone"] += 1
        self._try_update(obs, z, model.BEARING_ONLY)
        est = self._fused(obs.t_s, BEARING_ONLY, bearing=True)
        return replace(est, event="re-initialised back onto the track before the last bearing re-initialisation: "
                                  "the bearings it was started on were an outlier burst")

    def _try_update(self, obs: BearingObservation, z: FloatArray, rows: tuple[int, ...]) -> bool:
        f = self.filter
        assert f is not None
        y, S_inv, PHt, nis = f.innovation(z, rows, obs.uav_position_m, obs.R_L_C, self._R_of(obs))
        if self.params.innovation_gate and nis > CHI2_999[len(rows)]:
            return False
        if rows[0] == 0 and self._bin_update:
            y, S_inv, PHt = self._as_bin(obs, z, rows, y, S_inv, PHt)
        f.update(y, S_inv, PHt)
        self._watch_nis(nis / len(rows))
        return True

    def _R_of(self, obs: BearingObservation) -> FloatArray:
        """R of the frame: a bearing averaged over n frames (``angle_frames``) has 1/n of the
        angle and height variances."""
        n = obs.angle_frames
        R = self._R_mean.get(n)
        if R is None:
            if n < 1:
                raise ValueError(f"angle_frames: must be >= 1, got {n!r}")
            R = self._R_full.copy()
            R[1:, 1:] /= n
            if len(self._R_mean) < 64:
                self._R_mean[n] = R
        return R

    def _as_bin(self, obs: BearingObservation, z: FloatArray, rows: tuple[int, ...], y: FloatArray,
                S_inv: FloatArray, PHt: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The innovation of a datalink range that passed the gate (on the bin's q^2/12
        variance), turned into the bin's information given the prediction
        (:func:`~auslun_core.estimation.model.quantized_range_equivalent`): the range row's
        residual and variance replaced.  On the constant-velocity filter S^-1 is corrected by
        Sherman-Morrison (R changes in one diagonal entry, P H^T not at all); the IMM's models
        take the measurement again."""
        f = self.filter
        assert f is not None
        noise = self.params.noise
        r00 = float(self._R_full[0, 0])
        reading = float(z[0])
        eq = model.quantized_range_equivalent(reading - float(y[0]), f.first_innovation_variance - r00, reading,
                                              noise.datalink_quantum_m, noise.range_sigma_m**2)
        if eq is None:
            return y, S_inv, PHt
        z_eq, var = eq
        if not isinstance(f, CVFilter):
            z = z.copy()
            z[0] = z_eq
            y, S_inv, PHt, _ = f.innovation(z, rows, obs.uav_position_m, obs.R_L_C, self._R_of(obs), var)
            return y, S_inv, PHt
        y = y.copy()
        y[0] += z_eq - reading
        d = var - r00
        col = S_inv[:, 0]
        S_inv = S_inv - np.outer(col, col) * (d / (1.0 + d * float(S_inv[0, 0])))
        return y, S_inv, PHt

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
                f.inflate(mean)
                w.clear()
                self._extra["nis_inflations"] += 1

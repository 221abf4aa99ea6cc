"""What a track consumes, is configured by and produces: the camera frame as the estimator
sees it (:class:`BearingObservation`), the estimator's options (:class:`TrackerParams`, the
paper's defaults and the integrity checks beyond it), and the estimate after a frame
(:class:`TrackEstimate`).

Pure: numpy and the estimation model and gates only.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np

from auslun_core.estimation import model
from auslun_core.estimation.ekf import ellipse_xy
from auslun_core.estimation.gating import FrameCue, GateParams, RangeSource
from auslun_core.estimation.imm import IMMParams
from auslun_core.estimation.turn import TurnParams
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
        angle_frames: how many frames the bearing averages (1: one frame's).  A mean of n
            frames' independent bearings and UAV heights has 1/n of one frame's angle and
            height variances, and the estimator fuses it so (:func:`mean_bearing`): the n
            frames' information in one update.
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
    angle_frames: int = 1

    def range_for(self, source: RangeSource) -> float | None:
        return self.laser_range_m if source is RangeSource.LASER else self.datalink_range_m

    def cue(self, source: RangeSource) -> FrameCue:
        return FrameCue(self.detected, self.confidence, self.u, self.v, self.settled, self.range_for(source))


def mean_bearing(frames: list[BearingObservation]) -> BearingObservation:
    """One bearing-only observation standing for several frames' bearings of one vessel: the
    mean of their lines of sight in L, expressed in the newest frame's camera, from the mean
    of the frames' UAV positions (whose height is the water-plane pseudo-measurement's), at
    the mean of the frames' times (where a vessel moving steadily is on that mean line of
    sight; at the newest frame's time the estimate would lag its motion by half the
    window), with ``angle_frames`` = n: the estimator gives its angles and
    its height 1/n of one frame's variances, the n frames' information in one update.  No
    ranges (they are fused frame by frame).

    Meant for a short window (a fraction of a second) of a slow vessel seen from a hovering
    UAV: over 0.5 s a 1 m/s target moves 0.5 m, 0.03 deg at 1 km against the 0.71 deg
    bearing sigma, so that the mean stands for the line of sight at the mean time.  The frames
    must be in time order, each with a detection."""
    if not frames:
        raise ValueError("frames: at least one observation is needed")
    if len(frames) == 1:
        return frames[0]
    lx = ly = lz = 0.0  # the sum of the unit lines of sight in L, on floats (a few per refresh)
    p_u = np.zeros(3)
    for o in frames:
        if not o.detected:
            raise ValueError("frames: every observation must have a detection")
        (a0, a1, a2), (b0, b1, b2), (c0, c1, c2) = o.R_L_C.tolist()
        ta, te = math.tan(o.alpha_rad), -math.tan(o.epsilon_rad)
        dx, dy, dz = a0 + a1 * ta + a2 * te, b0 + b1 * ta + b2 * te, c0 + c1 * ta + c2 * te  # R_L_C [1, ta, te]
        r = 1.0 / math.sqrt(dx * dx + dy * dy + dz * dz)
        lx, ly, lz = lx + dx * r, ly + dy * r, lz + dz * r
        p_u += o.uav_position_m
    newest = frames[-1]
    (a0, a1, a2), (b0, b1, b2), (c0, c1, c2) = newest.R_L_C.tolist()
    px, py, pz = a0 * lx + b0 * ly + c0 * lz, a1 * lx + b1 * ly + c1 * lz, a2 * lx + b2 * ly + c2 * lz  # R^T los
    t_mean = sum(o.t_s for o in frames) / len(frames)
    return replace(newest, t_s=t_mean, uav_position_m=p_u / len(frames),
                   alpha_rad=math.atan2(py, px),
                   epsilon_rad=-math.atan2(pz, px),
                   laser_range_m=None, datalink_range_m=None,
                   angle_frames=sum(o.angle_frames for o in frames))


@dataclass(frozen=True)
class TrackerParams:
    """Estimator options.

    Attributes:
        source: range modality of the track.
        schedule: ``paper`` or ``async``.
        model_quantization: add q^2/12 to the datalink range variance.
        quantized_bins: with ``model_quantization``, a datalink range that passed the gate (on
            the q^2/12 variance) is fused as what its bin says given the prediction
            (:func:`~auslun_core.estimation.model.quantized_range_equivalent`): while the range
            barely moves, 10 m bins repeat the same reading and their errors are one error, not
            independent ones; counted as independent, they made the radial velocity look known
            when it was not, and a datalink outage in a turn then carried it off (harsh-far).
        innovation_gate: chi-square test (p = 0.999) on the normalised innovation.
        max_consecutive_rejects: frames in a row with nothing fused after which a confirmed
            track is re-initialised from the next gated bearing-range frame.
        max_bearing_rejects: frames in a row whose bearing was refused (while ranges still
            agreed) after which a confirmed track is re-initialised: a bearing-outlier burst
            shorter than this (5 s at 10 Hz) is ridden out on the ranges.
        confirm_updates: bearing updates after which a new track is confirmed; until then
            ``tentative_max_rejects`` bearing rejections in a row re-initialise it (a track
            started on an outlier frame is replaced within a second).
        bearing_reinit: a track that refuses consistent bearings in a row
            (``tentative_max_rejects`` of them while tentative, ``confirmed_bearing_reinit``
            once confirmed, while young) is started again on them at its own predicted range, without
            waiting for a ranged frame: a track started on two frames of one bearing-outlier
            burst, or a young track an outlier burst dragged sideways while its ranges still
            agree.  Undone when the bearings after it are refused by the new track and accepted
            by the one before (the restart was onto a consistent burst).
        confirmed_bearing_reinit, young_track_s: see ``bearing_reinit``: 20 frames (2 s at
            10 Hz, longer than the chain's 1.5 s outlier bursts, whose bearings do not agree
            with each other anyway), and only while the track is younger than
            ``young_track_s``: a young track's velocity is still near its prior and a burst
            drags it sideways, while a mature track that refuses consistent bearings is more
            likely looking at a wrong object, ridden out on its ranges.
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
        imm: the stationary + constant-velocity IMM (:mod:`auslun_core.estimation.imm`) in
            place of the one constant-velocity model, whose sigma_a (``noise``) it keeps for
            its moving mode; None: the one constant-velocity filter (with ``turn``: the USV's).
        turn: without ``imm``, the turn rate as a seventh state of the constant-velocity
            filter (:mod:`auslun_core.estimation.turn`): a vessel turning while only its
            bearings are fused is predicted along its turn, not along the tangent; None: the
            paper's constant-velocity model.
    """

    source: RangeSource = RangeSource.DATALINK
    schedule: Schedule = "async"
    model_quantization: bool = True
    quantized_bins: bool = True
    innovation_gate: bool = True
    max_consecutive_rejects: int = 20
    max_bearing_rejects: int = 50
    confirm_updates: int = 5
    tentative_max_rejects: int = 3
    bearing_reinit: bool = True
    confirmed_bearing_reinit: int = 20
    young_track_s: float = 20.0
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
    imm: IMMParams | None = None
    turn: TurnParams | None = field(default_factory=TurnParams)

    def __post_init__(self) -> None:
        if self.schedule not in ("paper", "async"):
            raise ValueError(f"schedule: must be 'paper' or 'async', got {self.schedule!r}")
        for name in ("max_consecutive_rejects", "max_bearing_rejects", "tentative_max_rejects",
                     "confirmed_bearing_reinit"):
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
        for name in ("young_track_s", "divergence_ranges", "reinit_holdoff_s", "reacquire_gap_s", "nis_window"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name}: must be >= 0, got {getattr(self, name)!r}")

    def paper_faithful(self) -> TrackerParams:
        """The paper's estimator: pairs only, the datalink as a sigma_rho sensor, no
        innovation gate, a track started on the first gated frame, no integrity checks (the
        measurement gates are kept as configured)."""
        return replace(self, schedule="paper", model_quantization=False, quantized_bins=False, innovation_gate=False,
                       init_frames=1, bearing_reinit=False, divergence_ranges=0, reacquire_gap_s=0.0, nis_window=0,
                       speed_constraint=False, turn=None)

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
        moving_probability: with the stationary + constant-velocity IMM
            (:attr:`TrackerParams.imm`), the probability that the vessel moves; else None.
    """

    t_s: float
    x: FloatArray
    P: FloatArray
    updated: bool
    reason: str
    event: str | None = None
    moving_probability: float | None = None

    @property
    def valid(self) -> bool:
        return math.isfinite(self.x[0])

    @functools.cached_property
    def position_sigma_m(self) -> float:
        """Horizontal position sigma sqrt(P_xx + P_yy) (m): the confidence shown to guidance
        (asked several times per frame: computed once)."""
        return math.sqrt(max(float(self.P[0, 0] + self.P[1, 1]), 0.0)) if self.valid else math.inf

    def ellipse(self, k_sigma: float = 1.0) -> tuple[float, float, float]:
        return ellipse_xy(self.P, k_sigma)


def carried(est: TrackEstimate, t_s: float) -> FloatArray:
    """The estimate's state with its position carried from its time to ``t_s`` at its velocity
    (an estimate a fraction of a second old, compared or steered on at ``t_s``; its velocity
    and covariance kept)."""
    dt = t_s - est.t_s
    if dt == 0.0:
        return est.x
    x = est.x.copy()
    x[:3] += x[3:6] * dt
    return x


__all__ = ["BearingObservation", "Schedule", "TrackEstimate", "TrackerParams", "carried", "mean_bearing"]

"""Measurement gates (eqs. target_measurement_condition and usv_measurement_condition) and
the chi-square innovation gate.

C_t (non-cooperative target, laser range):  c_t >= tau_c, |(u, v)| <= tau_a, pod settled
(chi_p chi_y chi_phi = 1), laser return present.
C_v (cooperative USV, datalink range):  c_v >= tau_c, |(u, v)| <= tau_a, datalink range present.

Centring is physics for the laser (it ranges along the optical axis) but not for the
datalink, whose range does not depend on where the USV sits in the image: by default it is
required for laser ranges only.  ``paper_literal()`` gives the paper's set (centring on
datalink frames too).  A frame whose bearing is good but that fails the range terms can
still feed a bearing-only update in the asynchronous schedule.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from enum import StrEnum

from auslun_core import params


class Reason(StrEnum):
    """Why a frame did not give a bearing-range update."""

    ACCEPTED = "accepted"
    NO_DETECTION = "no_detection"
    LOW_CONFIDENCE = "low_confidence"
    OFF_CENTRE = "off_centre"
    NOT_SETTLED = "not_settled"
    NO_RANGE = "no_range"
    OUTLIER = "outlier"  # rejected by the chi-square innovation gate


class RangeSource(StrEnum):
    """The range modality of a track: chosen by what the vessel is, not by a flag."""

    LASER = "laser"  # non-cooperative target
    DATALINK = "datalink"  # cooperative USV


@dataclass(frozen=True)
class GateParams:
    """Each term of the measurement condition is a parameter (thresholds: :mod:`auslun_core.params`).

    Attributes:
        confidence_min: tau_c.
        centre_tolerance: tau_a, on the normalised image radius sqrt(u^2 + v^2).
        centring_for_laser, centring_for_datalink: require centring for that range source.
        settled_for_laser, settled_for_datalink: require the pod at its command (chi flags).
        settled_for_bearing: require the pod settled for a bearing-only update.
    """

    confidence_min: float = params.CONFIDENCE_MIN
    centre_tolerance: float = params.CENTRE_TOLERANCE
    centring_for_laser: bool = True
    centring_for_datalink: bool = False
    settled_for_laser: bool = True
    settled_for_datalink: bool = False
    settled_for_bearing: bool = False

    def __post_init__(self) -> None:
        if not 0.0 <= self.confidence_min <= 1.0:
            raise ValueError(f"confidence_min: must be in [0, 1], got {self.confidence_min!r}")
        if not (math.isfinite(self.centre_tolerance) and self.centre_tolerance > 0):
            raise ValueError(f"centre_tolerance: must be > 0, got {self.centre_tolerance!r}")

    def paper_literal(self) -> GateParams:
        """The paper's C_v: centring required on datalink frames too."""
        return replace(self, centring_for_datalink=True)


@dataclass(frozen=True)
class FrameCue:
    """What a gate needs from one camera frame.

    Attributes:
        detected: a detection of the tracked vessel in this frame.
        confidence: detector confidence or template score in [0, 1].
        u, v: normalised tracking point (right, down).
        settled: pod pitch, yaw and FOV at their commands (chi_p chi_y chi_phi).
        range_m: the range that arrived with this frame for this track's source (None: none).
    """

    detected: bool
    confidence: float
    u: float
    v: float
    settled: bool
    range_m: float | None


def bearing_gate(cue: FrameCue, p: GateParams) -> Reason:
    """Is the bearing of this frame usable?  ACCEPTED or the first failing term."""
    if not cue.detected or not (math.isfinite(cue.u) and math.isfinite(cue.v)):
        return Reason.NO_DETECTION
    if not (cue.confidence >= p.confidence_min):
        return Reason.LOW_CONFIDENCE
    if p.settled_for_bearing and not cue.settled:
        return Reason.NOT_SETTLED
    return Reason.ACCEPTED


def range_gate(cue: FrameCue, source: RangeSource, p: GateParams) -> Reason:
    """The full condition C_t (laser) or C_v (datalink): ACCEPTED or the first failing term."""
    r = bearing_gate(cue, p)
    if r is not Reason.ACCEPTED:
        return r
    laser = source is RangeSource.LASER
    if (p.centring_for_laser if laser else p.centring_for_datalink) and math.hypot(cue.u, cue.v) > p.centre_tolerance:
        return Reason.OFF_CENTRE
    if (p.settled_for_laser if laser else p.settled_for_datalink) and not cue.settled:
        return Reason.NOT_SETTLED
    if cue.range_m is None or not math.isfinite(cue.range_m) or cue.range_m <= 0:
        return Reason.NO_RANGE
    return Reason.ACCEPTED


#: chi-square quantiles at 0.999 for 1..4 degrees of freedom (innovation gate).
CHI2_999 = {1: 10.828, 2: 13.816, 3: 16.266, 4: 18.467}

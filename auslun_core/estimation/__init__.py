"""Modality-aware gated bearing-range estimation (paper section "Vision-Ranging Localization"):
one constant-velocity track per vessel, fed by camera frames whose bearing, and range when
the measurement condition holds, come from the laser (target) or the datalink (USV).

Split along the math: :mod:`.model` (transition and measurement models, direct conversion,
the paper's noise), :mod:`.gating` (measurement conditions C_t / C_v and the chi-square
gate), :mod:`.ekf` (the filter step), :mod:`.turn` (the same filter with the vessel's turn
rate as a seventh state, the default without an IMM), :mod:`.imm` (the stationary +
constant-velocity IMM), :mod:`.initiation` (track integrity: how a track starts, when it has
run away), :mod:`.track` (the frame, the options and the estimate of a track),
:mod:`.tracker` (the track lifecycle that composes them),
:mod:`.baselines` (the two non-recursive baselines), :mod:`.pcrlb` (the posterior
Cramer-Rao bound).

Pure: frames in, estimates out; no clock, no I/O, no module-level state; radians, metres,
seconds, local ENU.  May import numpy, filterpy (not used at run time today:
:func:`.model.process_noise` is filterpy's Q in closed form) and the core's
:mod:`auslun_core.frames`, :mod:`auslun_core.types` and :mod:`auslun_core.params`; never
:mod:`auslun_core.sim` (the simulated measurement chain feeds it, not the other way round),
:mod:`auslun_core.supervision`, :mod:`auslun_core.drivers`, :mod:`auslun_core.cli` or
``gcs_server``.
"""

from auslun_core.estimation.baselines import DirectConversion, MeanFilter
from auslun_core.estimation.gating import GateParams, RangeSource, Reason
from auslun_core.estimation.model import NoiseParams
from auslun_core.estimation.track import BearingObservation, TrackerParams, TrackEstimate
from auslun_core.estimation.tracker import VesselTracker

__all__ = [
    "BearingObservation",
    "DirectConversion",
    "GateParams",
    "MeanFilter",
    "NoiseParams",
    "RangeSource",
    "Reason",
    "TrackEstimate",
    "TrackerParams",
    "VesselTracker",
]

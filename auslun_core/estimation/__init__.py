"""Modality-aware gated bearing-range estimation (paper section "Vision-Ranging Localization").

Split along the math: :mod:`.model` (transition and measurement models, direct conversion),
:mod:`.gating` (measurement conditions C_t / C_v and the chi-square gate), :mod:`.ekf` (the
filter step), :mod:`.tracker` (track lifecycle and the baselines), :mod:`.pcrlb` (the bound).
"""

from auslun_core.estimation.gating import GateParams, RangeSource, Reason
from auslun_core.estimation.model import NoiseParams
from auslun_core.estimation.tracker import (
    BearingObservation,
    DirectConversion,
    MeanFilter,
    TrackerParams,
    TrackEstimate,
    VesselTracker,
)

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

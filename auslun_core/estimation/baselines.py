"""The paper's two non-recursive baselines behind the recursive estimator's ``step(obs)``
interface: direct bearing-range conversion of each gated frame, and the running mean of those
conversions (the paper's mean filter).

Pure: imports the estimation model, gates and track types only.
"""

from __future__ import annotations

from collections import Counter

import numpy as np

from auslun_core.estimation.gating import Reason, range_gate
from auslun_core.estimation.track import BearingObservation, TrackerParams, TrackEstimate
from auslun_core.estimation.tracker import initial_state
from auslun_core.types import FloatArray

_NAN6 = np.full(6, np.nan)
_NAN66 = np.full((6, 6), np.nan)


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


__all__ = ["DirectConversion", "MeanFilter"]

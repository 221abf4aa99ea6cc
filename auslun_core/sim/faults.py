"""Fault processes of the simulated world: the seeded random faults drawn over a run
(:class:`FaultRate`, a Poisson process of fault starts per kind) and the timeline that says
which fault interval holds at a tick (:class:`FaultTimeline`).

The fault kinds and the scheduled intervals of a scenario are in
:mod:`auslun_core.sim.scenario`; :class:`~auslun_core.sim.world.World` keeps one timeline per
kind.  Every random draw uses the ``numpy.random.Generator`` passed in.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from auslun_core.sim.scenario import FaultKind, FaultSpec


@dataclass(frozen=True)
class FaultRate:
    """Random faults of one kind: a Poisson process of ``rate_hz`` starts, each ``duration_s`` long."""

    kind: FaultKind
    rate_hz: float
    duration_s: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "kind", FaultKind(self.kind))
        if not (math.isfinite(self.rate_hz) and self.rate_hz >= 0):
            raise ValueError(f"rate_hz: must be a finite number >= 0, got {self.rate_hz!r}")
        if not (math.isfinite(self.duration_s) and self.duration_s > 0):
            raise ValueError(f"duration_s: must be a finite number > 0, got {self.duration_s!r}")


def default_fault_rates() -> tuple[FaultRate, ...]:
    """The measurement-chain simulator's rates: detector dropout bursts and outlier-bearing bursts."""
    return (FaultRate(FaultKind.DETECTOR_DROPOUT, 1.0 / 60.0, 2.0),
            FaultRate(FaultKind.OUTLIER_BEARING, 1.0 / 45.0, 1.5))


def draw_random_faults(rates: Iterable[FaultRate], duration_s: float, rng: np.random.Generator) -> list[FaultSpec]:
    """Fault intervals starting before ``duration_s``, kind by kind in the order of ``rates``
    (exponential gaps between starts)."""
    out: list[FaultSpec] = []
    for fr in rates:
        if fr.rate_hz <= 0:
            continue
        t = 0.0
        while True:
            t += rng.exponential(1.0 / fr.rate_hz)
            if t >= duration_s:
                break
            out.append(FaultSpec(fr.kind, t, fr.duration_s))
    return out


class FaultTimeline:
    """Fault intervals of one kind with an O(1) "which one is active" for increasing times."""

    def __init__(self) -> None:
        self.intervals: list[tuple[float, float]] = []
        self._lo, self._hi, self._idx = math.inf, -math.inf, -1

    def add(self, t0: float, t1: float) -> None:
        self.intervals.append((t0, t1))
        self._lo, self._hi = math.inf, -math.inf  # invalidate the cache

    def active(self, t: float) -> int:
        """Index of the first interval holding ``t`` (half-open), -1 if none."""
        if self._lo <= t < self._hi:
            return self._idx
        idx, lo, hi = -1, -math.inf, math.inf
        for k, (a, b) in enumerate(self.intervals):
            if idx < 0 and a <= t < b:
                idx = k
            for edge in (a, b):
                if edge <= t:
                    lo = max(lo, edge)
                else:
                    hi = min(hi, edge)
        self._lo, self._hi, self._idx = lo, hi, idx
        return idx

"""Pod time-sharing in GUIDE: when the pod leaves the USV to look at the target again.

A drifting target's estimate is predicted while the pod guides the USV, and its covariance
grows with the motion model.  A revisit is due when the predicted uncertainty matters to the
guidance, or at the latest every ``max_interval_s``:

* the predicted horizontal sigma exceeds ``sigma_fraction`` of the USV's distance to go (and
  ``sigma_min_m``): the heading error it causes is about sigma / distance rad, so 5 % is
  3 deg, small against the USV's own heading noise, and it shrinks as the USV closes in;
* ``max_interval_s`` (T_revisit) since GUIDE started or the last revisit ended: 60 s, in
  which a 0.5 m/s drift estimated to 0.3 m/s moves the prediction about 20 m off;
* or sooner, when the last revisit found the target further from its prediction than
  ``sigma_min_m`` (:func:`next_interval_s`): a correction c after a prediction of T s says the
  motion model lags the vessel (a turn its sigma does not show), and the next interval is
  T sqrt(sigma_min_m / c), so that a correction growing with the square of time, as a turn's
  does, stays within ``sigma_min_m``; it grows back the same way when the corrections are
  small;
* never twice within ``min_interval_s`` (hysteresis), never during a recovery or a recovery
  test (the scheduler runs in GUIDE only, and not while USV detections are masked); once the
  USV is within ``close_m`` of the target only the uncertainty rule applies (its floor
  ``sigma_min_m`` then decides): the USV's LiDAR is about to take over, unless the target is
  not where it is thought to be.  60 m: at 120 m, a target drifting in a slow turn was last
  ranged up to 90 s before the handoff, while a constant-velocity prediction drifts off a
  turn unseen by its own sigma (Yas, drifting 0.3-1 m/s and turning 0.2 deg/s, 60 seeds:
  handoff error p95 11.8 m at 120 m, 9.3 m at 60 m, the same median mission time, 0.1 more
  revisits per mission).

A revisit is sized so that the USV's absence from view does not start a USV recovery: at most
``find_s`` to find the target at its predicted bearing, ``search_s`` of local search around
it if it is not there (the target-loss branch of the paper, made local), ``track_s`` on it for
``updates`` laser-gated updates, then ``return_s`` to find the USV again at its predicted
position before the recovery takes over.  ``give_up_after`` revisits in a row that find
nothing declare the target lost: the remaining search plan resumes.  Pure: time comes in as
arguments.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field


@dataclass(frozen=True)
class RevisitParams:
    """When and how long the pod revisits the target during GUIDE (module docstring; s, m).

    Attributes:
        enabled: schedule revisits at all.
        max_interval_s: T_revisit, the longest time between revisits.
        min_interval_s: the shortest.
        sigma_fraction, sigma_min_m: a revisit is due when the predicted target sigma exceeds
            both this fraction of the USV's distance to go and this many metres.
        close_m: below this estimated USV-to-target distance, no revisit by the interval rule.
        find_s: time to find the target at its predicted position before the local search.
        search_s: the local search's length (expanded FOV, spiral around the prediction).
        updates: laser-gated target updates that complete a revisit.
        track_s: the longest time on the target once it is first found.
        lost_s: a target out of view this long while tracked is looked for at its prediction
            again (within ``track_s``).
        return_s: time to find the USV again before its recovery starts.
        adaptive_interval: shorten the interval after a large correction (:func:`next_interval_s`).
        give_up_after: revisits in a row that do not find the target (its prediction and the
            local search around it) after which the target is lost: the track is dropped, the
            USV waits, and the remaining search plan resumes (the paper's target-loss branch
            in full); 0: never.  Two: one miss may be a dropout, two mean the prediction has
            left the target (a track moved onto a look-alike or by a bearing burst runs off at
            the velocity it thinks it saw).
    """

    enabled: bool = True
    max_interval_s: float = 60.0
    min_interval_s: float = 20.0
    sigma_fraction: float = 0.05
    sigma_min_m: float = 10.0
    close_m: float = 60.0
    find_s: float = 6.0
    search_s: float = 20.0
    updates: int = 3
    track_s: float = 15.0
    lost_s: float = 2.0
    return_s: float = 8.0
    adaptive_interval: bool = True
    give_up_after: int = 2

    def __post_init__(self) -> None:
        for name in ("max_interval_s", "find_s", "track_s", "return_s", "sigma_fraction", "lost_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"revisit.{name}: must be > 0, got {getattr(self, name)!r}")
        for name in ("min_interval_s", "sigma_min_m", "close_m", "search_s"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"revisit.{name}: must be >= 0, got {getattr(self, name)!r}")
        if self.give_up_after < 0:
            raise ValueError(f"revisit.give_up_after: must be >= 0, got {self.give_up_after!r}")
        if self.updates < 1:
            raise ValueError(f"revisit.updates: must be >= 1, got {self.updates!r}")
        if self.min_interval_s > self.max_interval_s:
            raise ValueError(f"revisit.min_interval_s: must be <= max_interval_s ({self.max_interval_s:g}), "
                             f"got {self.min_interval_s!r}")


def next_interval_s(interval_s: float, horizon_s: float, correction_m: float, p: RevisitParams) -> float:
    """The interval to the next revisit after one that moved the target's estimate by
    ``correction_m`` after ``horizon_s`` of prediction (module docstring): ``horizon_s``
    sqrt(``sigma_min_m`` / correction) when the correction exceeds ``sigma_min_m``, else the
    current ``interval_s`` grown by that factor; within [``min_interval_s``,
    ``max_interval_s``].  Unchanged without ``adaptive_interval``."""
    if not p.adaptive_interval or not (math.isfinite(correction_m) and horizon_s > 0):
        return interval_s
    factor = math.sqrt(p.sigma_min_m / max(correction_m, 1e-6))
    base = horizon_s if correction_m > p.sigma_min_m else interval_s
    return min(max(base * factor, p.min_interval_s), p.max_interval_s)


def revisit_due(t_s: float, since_s: float, target_sigma_m: float, distance_m: float,
                p: RevisitParams, interval_s: float | None = None) -> str | None:
    """Why a revisit is due now (the reason for the event), or None.

    Args:
        t_s: now.
        since_s: when GUIDE started or the last revisit ended.
        target_sigma_m: the predicted target's horizontal sigma.
        distance_m: the estimated USV-to-target distance.
        interval_s: the interval rule's current interval (:func:`next_interval_s`); None:
            ``max_interval_s``.
    """
    interval = p.max_interval_s if interval_s is None else interval_s
    if not p.enabled:
        return None
    elapsed = t_s - since_s
    if elapsed < p.min_interval_s or not math.isfinite(distance_m):
        return None
    need = max(p.sigma_min_m, p.sigma_fraction * distance_m)
    if target_sigma_m > need:
        return (f"predicted target sigma {target_sigma_m:.0f} m exceeds {need:.0f} m "
                f"({100 * p.sigma_fraction:.0f} % of the USV's {distance_m:.0f} m to go, at least "
                f"{p.sigma_min_m:g} m)")
    if elapsed >= interval and distance_m >= p.close_m:
        if interval < p.max_interval_s:
            return (f"{elapsed:.0f} s since the target was last seen (T_revisit {interval:.0f} s, shortened from "
                    f"{p.max_interval_s:g} s: the last revisit found it off its prediction)")
        return f"{elapsed:.0f} s since the target was last seen (T_revisit {p.max_interval_s:g} s)"
    return None


@dataclass
class RevisitRecord:
    """One revisit for the record (times in s, distances in m)."""

    t_start: float
    reason: str
    t_found: float | None = None
    updates: int = 0
    searched: bool = False
    correction_m: float | None = None  # how far the updates moved the target from its prediction
    t_back: float | None = None  # when the pod was back on the USV (or the recovery started)
    outcome: str | None = None  # "updated" | "not found" | "no update"
    phases: list[tuple[float, str]] = field(default_factory=list)

    @property
    def usv_out_of_view_s(self) -> float | None:
        return None if self.t_back is None else self.t_back - self.t_start


__all__ = ["RevisitParams", "RevisitRecord", "next_interval_s", "revisit_due"]

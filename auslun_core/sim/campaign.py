"""Monte Carlo campaigns: many seeded missions, pooled into the statistics the paper names as
missing (completion rate with a Wilson interval, recovery success, time to handoff, target
localization error).

Runs are independent (one seed each, ``base_seed + i``): the result of a run depends only on
its seed, so the statistics are identical whatever runs them.  Pure: :func:`run_one` is the
unit of work; the process pool and the Dask cluster that run many of them are at the
command-line edge (:mod:`auslun_core.cli.campaign_exec`).

A campaign may make the target drift (``target_drift_m_s``: a speed uniform in [0, max] m/s,
a uniform heading, per seed; see :func:`~auslun_core.sim.scenario.load_scenario`): the start
positions and the traffic are those of the stationary campaign on the same seeds.  Each
run's result records the setting and the target's drawn velocity (``target_velocity_m_s``).
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from auslun_core.sim.runner import run_mission
from auslun_core.sim.scenario import load_scenario


@dataclass(frozen=True)
class RunSpec:
    """One campaign run (picklable: a scenario source, not a scenario object)."""

    scenario: str
    seed: int
    recovery_test_after_guide_s: float | None = 20.0
    recovery_test_duration_s: float = 8.0
    target_drift_m_s: float | None = None  # m/s; None: the target moves as the scenario says


def campaign_specs(scenario: str, runs: int, base_seed: int = 1,
                   recovery_test_after_guide_s: float | None = 20.0,
                   target_drift_m_s: float | None = None) -> list[RunSpec]:
    """The runs of a campaign: seeds ``base_seed``, ``base_seed + 1``, ..."""
    return [RunSpec(scenario, base_seed + i, recovery_test_after_guide_s, target_drift_m_s=target_drift_m_s)
            for i in range(runs)]


def run_one(spec: RunSpec) -> dict[str, Any]:
    """One campaign run (the workers' entry point): one mission, its result as a plain dict (with
    events, the drift setting ``target_drift_m_s`` and the target's velocity at t = 0
    ``target_velocity_m_s`` as [vx, vy] in m/s)."""
    # named scenarios draw their target and traffic from the run's seed (a drift from a stream of its own)
    scenario = load_scenario(spec.scenario, rng=np.random.default_rng([spec.seed, 1]),
                             target_drift_m_s=spec.target_drift_m_s)
    res = run_mission(scenario, spec.seed, recovery_test_after_guide_s=spec.recovery_test_after_guide_s,
                      recovery_test_duration_s=spec.recovery_test_duration_s)
    out = res.to_dict(with_events=True)
    out["target_drift_m_s"] = spec.target_drift_m_s
    out["target_velocity_m_s"] = [float(v) for v in scenario.target_velocity_m_s]
    return out


def wilson_interval(successes: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (95 % by default)."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def summarise(results: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """The campaign's statistics from its runs' results (with their drift setting: the one value
    of ``target_drift_m_s`` of the runs, or the sorted distinct values if they differ)."""
    n = len(results)
    done = [r for r in results if r["outcome"] == "handoff"]
    recs = [rc for r in results for rc in r["recoveries"]]
    rec_ok = sum(1 for rc in recs if rc["success"])
    tth = np.array([r["time_to_handoff_s"] for r in done if r["time_to_handoff_s"] is not None])
    err = np.array([r["target_error_m"] for r in results if r["target_error_m"] is not None])
    failures = Counter(_failure(r) for r in results if r["outcome"] != "handoff")
    drifts = sorted({r.get("target_drift_m_s") for r in results}, key=lambda v: -1.0 if v is None else v)
    return {
        "runs": n,
        "target_drift_m_s": drifts[0] if len(drifts) == 1 else (drifts or None),
        "completion_rate": len(done) / n if n else math.nan,
        "completion_ci95": list(wilson_interval(len(done), n)),
        "recovery_success_rate": rec_ok / len(recs) if recs else None,
        "recoveries": len(recs),
        "recovery_ci95": list(wilson_interval(rec_ok, len(recs))) if recs else None,
        "time_to_handoff_s": {"median": float(np.median(tth)) if len(tth) else None,
                              "p95": float(np.percentile(tth, 95)) if len(tth) else None},
        "target_error_m": {"mean": float(err.mean()) if len(err) else None,
                           "p95": float(np.percentile(err, 95)) if len(err) else None},
        "revisits": _revisit_stats(results),
        "outcomes": dict(Counter(r["outcome"] for r in results)),
        "failures": dict(failures),
    }


def _revisit_stats(results: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """What the target revisits cost: per mission, their number and the time the USV was out of
    the pod's view for them (s); and the share that updated the target."""
    counts = np.array([len(r.get("revisits", [])) for r in results], dtype=float)
    away = np.array([sum(v["usv_out_of_view_s"] or 0.0 for v in r.get("revisits", [])) for r in results])
    every = [v for r in results for v in r.get("revisits", [])]
    updated = sum(1 for v in every if v.get("outcome") == "updated")
    return {"per_mission_mean": float(counts.mean()) if len(counts) else None,
            "per_mission_max": int(counts.max()) if len(counts) else None,
            "usv_out_of_view_s_mean": float(away.mean()) if len(away) else None,
            "usv_out_of_view_s_p95": float(np.percentile(away, 95)) if len(away) else None,
            "updated_share": updated / len(every) if every else None}


def _failure(r: dict[str, Any]) -> str:
    """What the events say about a run that did not hand off: the mode it ended in."""
    last = r["modes"][-1]["mode"] if r["modes"] else "?"
    return f"{r['outcome']} in {last}"

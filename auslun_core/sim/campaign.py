"""Monte Carlo campaigns: many seeded missions, pooled into the statistics the paper names as
missing (completion rate with a Wilson interval, recovery success, time to handoff, target
localization error).

Runs are independent (one seed each, ``base_seed + i``) and run in worker processes; the
result of a run depends only on its seed, so the statistics are identical whatever the
worker count or engine.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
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


def run_one(spec: RunSpec) -> dict[str, Any]:
    """Worker entry point: one mission, its result as a plain dict (with events)."""
    # named scenarios draw their target and traffic from the run's seed
    scenario = load_scenario(spec.scenario, rng=np.random.default_rng([spec.seed, 1]))
    res = run_mission(scenario, spec.seed, recovery_test_after_guide_s=spec.recovery_test_after_guide_s,
                      recovery_test_duration_s=spec.recovery_test_duration_s)
    return res.to_dict(with_events=True)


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
    """The campaign's statistics from its runs' results."""
    n = len(results)
    done = [r for r in results if r["outcome"] == "handoff"]
    recs = [rc for r in results for rc in r["recoveries"]]
    rec_ok = sum(1 for rc in recs if rc["success"])
    tth = np.array([r["time_to_handoff_s"] for r in done if r["time_to_handoff_s"] is not None])
    err = np.array([r["target_error_m"] for r in results if r["target_error_m"] is not None])
    failures = Counter(_failure(r) for r in results if r["outcome"] != "handoff")
    return {
        "runs": n,
        "completion_rate": len(done) / n if n else math.nan,
        "completion_ci95": list(wilson_interval(len(done), n)),
        "recovery_success_rate": rec_ok / len(recs) if recs else None,
        "recoveries": len(recs),
        "recovery_ci95": list(wilson_interval(rec_ok, len(recs))) if recs else None,
        "time_to_handoff_s": {"median": float(np.median(tth)) if len(tth) else None,
                              "p95": float(np.percentile(tth, 95)) if len(tth) else None},
        "target_error_m": {"mean": float(err.mean()) if len(err) else None,
                           "p95": float(np.percentile(err, 95)) if len(err) else None},
        "outcomes": dict(Counter(r["outcome"] for r in results)),
        "failures": dict(failures),
    }


def _failure(r: dict[str, Any]) -> str:
    """What the events say about a run that did not hand off: the mode it ended in."""
    last = r["modes"][-1]["mode"] if r["modes"] else "?"
    return f"{r['outcome']} in {last}"


def run_campaign(
    scenario: str,
    runs: int,
    *,
    base_seed: int = 1,
    workers: int = 1,
    recovery_test_after_guide_s: float | None = 20.0,
    progress: Callable[[], None] | None = None,
    engine: str = "local",
    scheduler: str | None = None,
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """Run ``runs`` missions of ``scenario``; returns (summary, per-run results in seed order)."""
    specs = [RunSpec(scenario, base_seed + i, recovery_test_after_guide_s) for i in range(runs)]
    if engine == "dask":
        results = _dask_map(specs, scheduler, progress)
    elif workers <= 1:
        results = []
        for s in specs:
            results.append(run_one(s))
            if progress:
                progress()
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            results = []
            for r in pool.map(run_one, specs, chunksize=max(1, runs // (workers * 8))):
                results.append(r)
                if progress:
                    progress()
    return summarise(results), results


def _dask_map(specs: Iterable[RunSpec], scheduler: str | None,
              progress: Callable[[], None] | None) -> list[dict[str, Any]]:
    try:
        from dask.distributed import Client
    except ImportError as exc:  # pragma: no cover - depends on the optional extra
        raise RuntimeError("the dask engine needs the optional extra: pip install 'auslun[dask]'") from exc
    specs = list(specs)
    if scheduler:
        client = Client(scheduler)
    else:  # a local cluster on this machine (loopback only)
        client = Client(processes=True, n_workers=2, threads_per_worker=1, host="127.0.0.1",
                        dashboard_address=None)
    try:
        futures = client.map(run_one, specs, pure=False)
        out = []
        for f in futures:  # in submission order: seed order
            out.append(f.result())
            if progress:
                progress()
        return out
    finally:
        client.close()

"""How ``auslun campaign`` runs its missions: in this process, in a process pool, or on a Dask
cluster, with a progress callback per finished run.

The campaign itself (one seeded run, the statistics) is pure and lives in
:mod:`auslun_core.sim.campaign`; only the parallel execution is here, at the command-line
edge.  Results come back in seed order whatever the engine or the worker count, so the
statistics are identical.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor
from typing import Any

from auslun_core.sim.campaign import RunSpec, campaign_specs, run_one, summarise


def run_campaign(
    scenario: str,
    runs: int,
    *,
    base_seed: int = 1,
    workers: int = 1,
    recovery_test_after_guide_s: float | None = 20.0,
    target_drift_m_s: float | None = None,
    progress: Callable[[], None] | None = None,
    engine: str = "local",
    scheduler: str | None = None,
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """Run ``runs`` missions of ``scenario``; returns (summary, per-run results in seed order).

    ``engine`` "local" runs them here (``workers`` 1) or in a process pool of ``workers``;
    "dask" on the cluster at ``scheduler`` (None: a local cluster on loopback).
    ``target_drift_m_s`` (m/s): every run's target drifts at a speed uniform in [0, it] with a
    random heading drawn from its seed (None: as the scenario says)."""
    specs = campaign_specs(scenario, runs, base_seed, recovery_test_after_guide_s, target_drift_m_s)
    if engine == "dask":
        results = _dask_map(specs, scheduler, progress)
    elif workers <= 1:
        results = _serial_map(specs, progress)
    else:
        results = _pool_map(specs, workers, progress)
    return summarise(results), results


def _serial_map(specs: list[RunSpec], progress: Callable[[], None] | None) -> list[dict[str, Any]]:
    results = []
    for s in specs:
        results.append(run_one(s))
        if progress:
            progress()
    return results


def _pool_map(specs: list[RunSpec], workers: int, progress: Callable[[], None] | None) -> list[dict[str, Any]]:
    with ProcessPoolExecutor(max_workers=workers) as pool:
        results = []
        for r in pool.map(run_one, specs, chunksize=max(1, len(specs) // (workers * 8))):
            results.append(r)
            if progress:
                progress()
    return results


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

"""``auslun bench estimate``: Monte Carlo evidence for the estimator.

Seeded synthetic runs of the measurement chain (straight and curved USV runs 0.2-1.5 km
from a 7.5 m hover, paper noise, datalink quantization, dropouts, outlier bearings) are
replayed through each estimator configuration; errors are horizontal position errors
against the truth on every frame with an estimate.  The PCRLB of each configuration uses the
frames that configuration's schedule and gates would fuse, minus the injected outliers.
:func:`ekf_rate` times the EKF with the wall clock, which is why this lives at the
command-line edge and nothing in the core imports it.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from auslun_core.cli.common import emit, machine_description
from auslun_core.estimation import model
from auslun_core.estimation.gating import RangeSource, Reason, bearing_gate, range_gate
from auslun_core.estimation.pcrlb import pcrlb
from auslun_core.estimation.tracker import (
    BearingObservation,
    DirectConversion,
    Estimator,
    MeanFilter,
    TrackerParams,
    VesselTracker,
)
from auslun_core.measlog import observations, write_log
from auslun_core.sim.measurement_chain import ChainParams, SimulatedRun, simulate_run
from auslun_core.types import FloatArray


@dataclass(frozen=True)
class Config:
    """One estimator under test."""

    name: str
    kind: str  # "ekf", "direct" or "mean"
    params: TrackerParams

    def make(self) -> Estimator:
        if self.kind == "direct":
            return DirectConversion(self.params)
        if self.kind == "mean":
            return MeanFilter(self.params)
        return VesselTracker(self.params)


def default_configs(source: RangeSource = RangeSource.DATALINK) -> list[Config]:
    ours = TrackerParams(source=source)
    return [
        Config("async", "ekf", ours),
        Config("paper schedule", "ekf", replace(ours, schedule="paper")),
        Config("paper-faithful", "ekf", ours.paper_faithful()),
        Config("async, paper gates", "ekf", replace(ours, gates=ours.gates.paper_literal())),
        Config("direct", "direct", ours),
        Config("mean filter", "mean", ours),
    ]


@dataclass
class ConfigResult:
    """Pooled figures of one configuration (metres)."""

    name: str
    mean_m: float
    p95_m: float
    rmse_m: float
    pcrlb_rmse_m: float
    worst_run_ratio: float
    nees_x: float
    nees_y: float
    beyond_3sigma: float
    updates: int
    frames: int
    rejected: dict[str, int] = field(default_factory=dict)
    reinitialisations: int = 0

    @property
    def ratio(self) -> float:
        return self.rmse_m / self.pcrlb_rmse_m if self.pcrlb_rmse_m > 0 else math.nan

    def to_dict(self) -> dict[str, Any]:
        d = dict(self.__dict__)
        d["rmse_over_pcrlb"] = self.ratio
        return d


def fused_rows(obs: Sequence[BearingObservation], outlier: NDArray[np.bool_], params: TrackerParams
               ) -> list[tuple[int, ...] | None]:
    """The measurement rows a schedule would fuse per frame, without the injected outliers."""
    rows: list[tuple[int, ...] | None] = []
    for o, bad in zip(obs, outlier, strict=True):
        cue = o.cue(params.source)
        if bad:
            rows.append(None)
        elif range_gate(cue, params.source, params.gates) is Reason.ACCEPTED:
            rows.append(model.FULL)
        elif params.schedule == "async" and bearing_gate(cue, params.gates) is Reason.ACCEPTED:
            rows.append(model.BEARING_ONLY)
        else:
            rows.append(None)
    return rows


def simulate_runs(seed: int, n_runs: int, chain: ChainParams | None = None,
                  source: str = "datalink") -> list[SimulatedRun]:
    """``n_runs`` runs alternating straight and curved, from one seed."""
    rng = np.random.default_rng(seed)
    motions = ("straight", "curved") if source == "datalink" else ("stationary",)
    if chain is None and source == "laser":
        # the target is tracked by the alignment loop: the pod settles on it (paper's dwell)
        chain = ChainParams(pointing_sigma_rad=math.radians(0.01), pod_lag_s=0.5)
    return [simulate_run(rng, motion=motions[i % len(motions)], source=source, params=chain)  # type: ignore[arg-type]
            for i in range(n_runs)]


def evaluate(runs: Sequence[SimulatedRun], configs: Sequence[Config],
             progress: Callable[[], None] | None = None) -> list[ConfigResult]:
    """Replay every run through every configuration; pooled figures per configuration."""
    acc: dict[str, dict[str, Any]] = {
        c.name: {"err": [], "ex": [], "ey": [], "sx": [], "sy": [], "bound": [], "ratios": [], "updates": 0,
                 "frames": 0, "rejected": {}, "reinit": 0}
        for c in configs
    }
    for run in runs:
        obs = list(observations(run.columns))
        truth = np.column_stack([run.truth_xyz_m, run.truth_v_m_s])
        bounds: dict[tuple[str, bool, bool], FloatArray] = {}
        for c in configs:
            est = c.make()
            ests = [est.step(o) for o in obs]
            a = acc[c.name]
            X = np.array([e.x for e in ests])
            valid = np.isfinite(X[:, 0])
            ex = X[valid, 0] - truth[valid, 0]
            ey = X[valid, 1] - truth[valid, 1]
            P = np.array([e.P for e in ests])[valid]
            a["err"].append(np.hypot(ex, ey))
            a["ex"].append(ex)
            a["ey"].append(ey)
            a["sx"].append(np.sqrt(P[:, 0, 0]))
            a["sy"].append(np.sqrt(P[:, 1, 1]))
            a["updates"] += sum(e.updated for e in ests)
            a["frames"] += len(ests)
            for k, v in est.counters.items():
                if k not in ("accepted", "bearing_only", "frames", "reinitialisations") and v:
                    a["rejected"][k] = a["rejected"].get(k, 0) + v
            a["reinit"] += est.counters.get("reinitialisations", 0)
            p = c.params
            key = (p.schedule if c.kind == "ekf" else "paper", p.quantized, p.gates.centring_for_datalink)
            if key not in bounds:
                bp = replace(p, schedule=key[0], model_quantization=True)
                bounds[key] = pcrlb(truth, obs, fused_rows(obs, run.outlier, bp), bp)
            B = bounds[key][valid]
            bvar = B[:, 0, 0] + B[:, 1, 1]
            ok = np.isfinite(bvar)
            a["bound"].append(np.where(ok, bvar, np.nan))
            e2 = ex**2 + ey**2
            if ok.any():
                a["ratios"].append(math.sqrt(np.mean(e2[ok]) / np.mean(bvar[ok])))
        if progress is not None:
            progress()
    results = []
    for c in configs:
        a = acc[c.name]
        err = np.concatenate(a["err"])
        ex, ey = np.concatenate(a["ex"]), np.concatenate(a["ey"])
        sx, sy = np.concatenate(a["sx"]), np.concatenate(a["sy"])
        bound = np.concatenate(a["bound"])
        ok = np.isfinite(bound)
        has_sigma = np.isfinite(sx) & np.isfinite(sy) & (sx > 0) & (sy > 0)
        zx, zy = ex[has_sigma] / sx[has_sigma], ey[has_sigma] / sy[has_sigma]
        results.append(ConfigResult(
            name=c.name,
            mean_m=float(err.mean()),
            p95_m=float(np.percentile(err, 95)),
            rmse_m=float(math.sqrt(np.mean(err[ok] ** 2))),
            pcrlb_rmse_m=float(math.sqrt(np.mean(bound[ok]))),
            worst_run_ratio=float(max(a["ratios"])) if a["ratios"] else math.nan,
            nees_x=float(np.mean(zx**2)) if len(zx) else math.nan,
            nees_y=float(np.mean(zy**2)) if len(zy) else math.nan,
            beyond_3sigma=float(np.mean((np.abs(zx) > 3) | (np.abs(zy) > 3))) if len(zx) else math.nan,
            updates=int(a["updates"]),
            frames=int(a["frames"]),
            rejected=a["rejected"],
            reinitialisations=int(a["reinit"]),
        ))
    return results


def ekf_rate(runs: Sequence[SimulatedRun], params: TrackerParams | None = None) -> float:
    """EKF updates per second of tracker time on this core."""
    obs = [o for run in runs for o in observations(run.columns)]
    tracker_updates = 0
    elapsed = 0.0
    start = 0
    for run in runs:
        n = len(run.columns["t"])
        tr = VesselTracker(params or TrackerParams())
        chunk = obs[start : start + n]
        start += n
        t0 = time.perf_counter()
        for o in chunk:
            tracker_updates += tr.step(o).updated
        elapsed += time.perf_counter() - t0
    return tracker_updates / elapsed if elapsed > 0 else math.nan


def cmd_bench_estimate(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    runs = simulate_runs(args.seed, args.runs)
    if args.write_logs:
        out = Path(args.write_logs)
        out.mkdir(parents=True, exist_ok=True)
        for i, run in enumerate(runs):
            write_log(out / f"run_{args.seed}_{i:03d}_{run.motion}.csv", run.columns)
    configs = default_configs()
    with tqdm(total=len(runs), desc="bench estimate", unit="run", file=sys.stderr, disable=args.no_progress) as bar:
        results = evaluate(runs, configs, progress=lambda: bar.update(1))
    rate = ekf_rate(runs[: min(len(runs), 6)])
    direct = next(r for r in results if r.name == "direct")
    machine = machine_description()
    if args.plot:
        _plot(args.plot, runs, configs)
    if args.json:
        emit(json.dumps({"machine": machine, "seed": args.seed, "runs": len(runs), "ekf_updates_per_s": rate,
                          "results": [r.to_dict() for r in results]}, indent=2, default=float))
        return 0
    head = ("| Estimator | Mean (m) | p95 (m) | RMSE (m) | PCRLB (m) | RMSE/PCRLB | worst run | vs direct (mean) "
            "| NEES x / y | > 3 sigma |")
    emit(head)
    emit("|---|---|---|---|---|---|---|---|---|---|")
    for r in results:
        red = 100 * (1 - r.mean_m / direct.mean_m)
        emit(f"| {r.name} | {r.mean_m:.2f} | {r.p95_m:.2f} | {r.rmse_m:.2f} | {r.pcrlb_rmse_m:.2f} | {r.ratio:.2f} "
              f"| {r.worst_run_ratio:.2f} | {red:+.1f} % | {_fmt_nees(r.nees_x)} / {_fmt_nees(r.nees_y)} "
              f"| {100 * r.beyond_3sigma:.1f} % |")
    emit(f"\n{len(runs)} seeded runs (seed {args.seed}), straight and curved, 0.2-1.5 km from a 7.5 m hover; "
          f"EKF {rate:,.0f} updates/s on one core. Machine: {machine}.")
    ours = results[0]
    emit("async frame accounting: " + ", ".join(f"{k} {v}" for k, v in sorted(ours.rejected.items()))
          + f"; re-initialisations {ours.reinitialisations}")
    if args.plot:
        emit(f"figure written to {args.plot}")
    return 0


def _fmt_nees(v: float) -> str:
    return f"{v:.2f}" if v < 100 else f"{v:.0f}"


def _plot(path: str, runs: list[Any], configs: list[Any]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 5))
    run = runs[1] if len(runs) > 1 else runs[0]
    obs = list(observations(run.columns))
    t = run.columns["t"]
    for c in configs:
        if c.name in ("async, paper gates", "mean filter"):
            continue
        est = c.make()
        X = np.array([est.step(o).x for o in obs])
        err = np.hypot(X[:, 0] - run.truth_xyz_m[:, 0], X[:, 1] - run.truth_xyz_m[:, 1])
        ax1.plot(t, err, lw=0.9, label=c.name)
    ax1.set_xlabel("t (s)")
    ax1.set_ylabel("horizontal position error (m)")
    ax1.set_title(f"one {run.motion} run")
    ax1.set_ylim(0, None)
    ax1.legend(fontsize=8)
    res = evaluate(runs, configs)
    names = [r.name for r in res]
    ax2.bar(range(len(res)), [r.rmse_m for r in res], color="#4c72b0", label="RMSE")
    ax2.scatter(range(len(res)), [r.pcrlb_rmse_m for r in res], color="#d62728", zorder=3, label="PCRLB")
    ax2.set_xticks(range(len(res)), names, rotation=25, ha="right", fontsize=8)
    ax2.set_yscale("log")
    ax2.set_ylabel("pooled horizontal RMSE (m)")
    ax2.set_title(f"{len(runs)} seeded runs")
    ax2.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def add_parsers(bench_sub: Any) -> None:
    """Register ``auslun bench estimate`` on the ``bench`` sub-command parsers."""
    b = bench_sub.add_parser("estimate", help="Monte Carlo evidence for the estimator",
                             description="Seeded synthetic runs: errors, PCRLB, NEES of each estimator.")
    b.add_argument("--runs", type=int, default=40, help="number of seeded runs (default 40)")
    b.add_argument("--seed", type=int, default=2026, help="seed of the run generator (default 2026)")
    b.add_argument("--write-logs", metavar="DIR", help="also write the runs as logs for `auslun estimate`")
    b.add_argument("--plot", metavar="FILE.png", help="write a figure: one run's errors, pooled RMSE vs PCRLB")
    b.add_argument("--json", action="store_true", help="print JSON")
    b.add_argument("--no-progress", action="store_true", help="no progress bar")
    b.set_defaults(func=cmd_bench_estimate)

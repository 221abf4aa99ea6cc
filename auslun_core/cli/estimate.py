"""``auslun estimate`` (replay a measurement log) and ``auslun bench estimate`` (Monte Carlo
evidence).  Part of the command-line edge: prints, degrees, exit code 2 on bad input."""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from auslun_core.cli.common import CliError, emit
from auslun_core.estimation import DirectConversion, MeanFilter, RangeSource, TrackerParams, VesselTracker
from auslun_core.estimation.tracker import Estimator, TrackEstimate
from auslun_core.measlog import LogError, observations, read_log, write_estimates, write_log


def _params(args: argparse.Namespace) -> TrackerParams:
    p = TrackerParams(source=RangeSource(args.target), schedule=args.mode)
    if args.paper_faithful:
        p = p.paper_faithful()
    if args.no_quantization:
        p = replace(p, model_quantization=False)
    if args.no_innovation_gate:
        p = replace(p, innovation_gate=False)
    if args.paper_gates:
        p = replace(p, gates=p.gates.paper_literal())
    if args.accel_sigma is not None:
        if not (math.isfinite(args.accel_sigma) and args.accel_sigma > 0):
            raise CliError(f"--accel-sigma: must be a number > 0, got {args.accel_sigma}")
        p = replace(p, noise=replace(p.noise, accel_sigma_m_s2=args.accel_sigma))
    return p


def _estimator(args: argparse.Namespace, p: TrackerParams) -> Estimator:
    if args.baseline == "direct":
        return DirectConversion(p)
    if args.baseline == "mean":
        return MeanFilter(p)
    return VesselTracker(p)


def cmd_estimate(args: argparse.Namespace) -> int:
    try:
        cols = read_log(args.log)
    except LogError as exc:
        raise CliError(str(exc)) from exc
    p = _params(args)
    est = _estimator(args, p)
    estimates: list[TrackEstimate] = [est.step(o) for o in observations(cols)]
    if args.output:
        write_estimates(args.output, estimates)
    counters = est.counters
    events = [{"t": e.t_s, "event": e.event} for e in estimates if e.event]
    summary: dict[str, Any] = {
        "log": str(args.log),
        "estimator": args.baseline or f"ekf ({p.schedule})",
        "range_source": p.source.value,
        "frames": counters.get("frames", len(estimates)),
        "accepted": counters.get("accepted", 0),
        "bearing_only": counters.get("bearing_only", 0),
        "rejected": {k: v for k, v in counters.items()
                     if k not in ("frames", "accepted", "bearing_only", "reinitialisations")},
        "reinitialisations": counters.get("reinitialisations", 0),
        "events": events,
    }
    last = next((e for e in reversed(estimates) if e.valid), None)
    if last is not None:
        summary["final"] = {"t": last.t_s, "x": float(last.x[0]), "y": float(last.x[1]), "z": float(last.x[2]),
                            "sigma_xy_m": last.position_sigma_m}
    if "true_x" in cols and "true_y" in cols:
        err = [math.hypot(e.x[0] - tx, e.x[1] - ty) for e, tx, ty in zip(estimates, cols["true_x"], cols["true_y"],
                                                                          strict=True) if e.valid]
        if err:
            a = np.asarray(err)
            summary["error_vs_truth_m"] = {"mean": float(a.mean()), "p95": float(np.percentile(a, 95)),
                                           "rmse": float(math.sqrt(np.mean(a**2)))}
    if args.json:
        emit(json.dumps(summary, indent=2))
        return 0
    emit(f"{summary['estimator']}, {p.source.value} range: {summary['frames']} frames, "
          f"{summary['accepted']} bearing-range updates, {summary['bearing_only']} bearing-only updates")
    for k, v in sorted(summary["rejected"].items()):
        emit(f"  {k:<16} {v}")
    emit(f"  re-initialisations {summary['reinitialisations']}")
    for ev in events:
        emit(f"  t = {ev['t']:.1f} s: {ev['event']}")
    if "final" in summary:
        f = summary["final"]
        emit(f"final estimate at t = {f['t']:.1f} s: ({f['x']:.1f}, {f['y']:.1f}, {f['z']:.1f}) m, "
              f"horizontal sigma {f['sigma_xy_m']:.1f} m")
    if "error_vs_truth_m" in summary:
        e = summary["error_vs_truth_m"]
        emit(f"error vs truth columns: mean {e['mean']:.2f} m, p95 {e['p95']:.2f} m, RMSE {e['rmse']:.2f} m")
    if args.output:
        emit(f"estimates written to {args.output}")
    return 0


# ----------------------------------------------------------------------------- bench
def cmd_bench_estimate(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from auslun_core.cli.bench.estimation import default_configs, ekf_rate, evaluate, simulate_runs
    from auslun_core.cli.common import machine_description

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

    from auslun_core.cli.bench.estimation import evaluate
    from auslun_core.measlog import observations as obs_of

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 5))
    run = runs[1] if len(runs) > 1 else runs[0]
    obs = list(obs_of(run.columns))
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


def add_parsers(sub: Any, bench_sub: Any) -> None:
    e = sub.add_parser("estimate", help="replay a measurement log through the estimator",
                       description="Replay a measurement log (CSV, one row per camera frame) through the gated "
                                   "bearing-range estimator or a baseline; write the estimates.")
    e.add_argument("log", help="measurement log CSV (columns in the README)")
    e.add_argument("-o", "--output", metavar="EST.csv", help="write one estimate row per frame")
    e.add_argument("--mode", choices=["paper", "async"], default="async",
                   help="update schedule: paper = bearing-range pairs only; async (default) = also bearing-only")
    e.add_argument("--target", choices=["laser", "datalink"], default="datalink",
                   help="range source of the track: laser (non-cooperative target) or datalink (USV, default)")
    e.add_argument("--baseline", choices=["direct", "mean"], help="run a baseline instead of the EKF")
    e.add_argument("--paper-faithful", action="store_true",
                   help="the paper's estimator: paper schedule, no quantization term, no innovation gate")
    e.add_argument("--no-quantization", action="store_true", help="do not model the datalink quantization")
    e.add_argument("--no-innovation-gate", action="store_true", help="no chi-square innovation gate")
    e.add_argument("--paper-gates", action="store_true", help="require centring on datalink frames too")
    e.add_argument("--accel-sigma", type=float, metavar="M_S2",
                   help="process noise sigma_a (default 1.0 m/s^2, the paper's; smaller suits a stationary target)")
    e.add_argument("--json", action="store_true", help="print the counters as JSON")
    e.set_defaults(func=cmd_estimate)

    b = bench_sub.add_parser("estimate", help="Monte Carlo evidence for the estimator",
                             description="Seeded synthetic runs: errors, PCRLB, NEES of each estimator.")
    b.add_argument("--runs", type=int, default=40, help="number of seeded runs (default 40)")
    b.add_argument("--seed", type=int, default=2026, help="seed of the run generator (default 2026)")
    b.add_argument("--write-logs", metavar="DIR", help="also write the runs as logs for `auslun estimate`")
    b.add_argument("--plot", metavar="FILE.png", help="write a figure: one run's errors, pooled RMSE vs PCRLB")
    b.add_argument("--json", action="store_true", help="print JSON")
    b.add_argument("--no-progress", action="store_true", help="no progress bar")
    b.set_defaults(func=cmd_bench_estimate)

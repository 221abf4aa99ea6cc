"""``auslun estimate``: replay a measurement log through the estimator or a baseline.  Part of
the command-line edge: prints, degrees, exit code 2 on bad input."""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import replace
from typing import Any

import numpy as np

from auslun_core.cli.common import CliError, emit
from auslun_core.estimation import DirectConversion, MeanFilter, RangeSource, TrackerParams, VesselTracker
from auslun_core.estimation.imm import IMMParams
from auslun_core.estimation.tracker import INTEGRITY_COUNTERS, Estimator, TrackEstimate
from auslun_core.measlog import LogError, observations, read_log, write_estimates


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
    if args.motion == "cv":
        p = replace(p, turn=None)
    elif args.motion == "imm":
        p = replace(p, imm=IMMParams())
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
        "rejected": {k: v for k, v in counters.items() if k not in ("frames", "accepted", "bearing_only", *INTEGRITY)},
        "reinitialisations": counters.get("reinitialisations", 0),
        "integrity": {k: counters.get(k, 0) for k in INTEGRITY if k != "reinitialisations"},
        "events": events,
    }
    last = next((e for e in reversed(estimates) if e.valid), None)
    if last is not None:
        summary["final"] = {"t": last.t_s, "x": float(last.x[0]), "y": float(last.x[1]), "z": float(last.x[2]),
                            "vx": float(last.x[3]), "vy": float(last.x[4]), "sigma_xy_m": last.position_sigma_m,
                            "moving_probability": last.moving_probability}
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
    emit(f"  re-initialisations {summary['reinitialisations']}; "
         + ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in summary["integrity"].items()))
    for ev in events:
        emit(f"  t = {ev['t']:.1f} s: {ev['event']}")
    if "final" in summary:
        f = summary["final"]
        moving = "" if f["moving_probability"] is None else f", moving with probability {f['moving_probability']:.2f}"
        emit(f"final estimate at t = {f['t']:.1f} s: ({f['x']:.1f}, {f['y']:.1f}, {f['z']:.1f}) m, "
             f"velocity ({f['vx']:.2f}, {f['vy']:.2f}) m/s, horizontal sigma {f['sigma_xy_m']:.1f} m{moving}")
    if "error_vs_truth_m" in summary:
        e = summary["error_vs_truth_m"]
        emit(f"error vs truth columns: mean {e['mean']:.2f} m, p95 {e['p95']:.2f} m, RMSE {e['rmse']:.2f} m")
    if args.output:
        emit(f"estimates written to {args.output}")
    return 0


#: track-integrity counters (not frame outcomes): re-initialisations and how they came, the
#: provisional ranges after an outage, covariance inflations, speed pseudo-measurements
INTEGRITY = INTEGRITY_COUNTERS


def add_parsers(sub: Any) -> None:
    """Register ``auslun estimate`` (its benchmark is in :mod:`auslun_core.cli.bench.estimation`)."""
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
    e.add_argument("--motion", choices=["ct", "cv", "imm"], default="ct",
                   help="motion model: ct = constant velocity with the turn rate as a seventh state (default, "
                        "the USV's in the mission); cv = the paper's 6-state constant-velocity model; imm = a "
                        "stationary + constant-velocity IMM (the mission's target adds a manoeuvring mode)")
    e.add_argument("--json", action="store_true", help="print the counters as JSON")
    e.set_defaults(func=cmd_estimate)


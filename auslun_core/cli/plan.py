"""``auslun plan``: the annular pod search of a mission, as a table or JSON, with the optional
fixed-sector baseline and the plan figure.  Part of the command-line edge (prints, degrees,
exit code 2 on bad input)."""

from __future__ import annotations

import argparse
import json
import math
from typing import Any

from auslun_core.cli.common import emit
from auslun_core.mission import CASE_NAMES, load_mission
from auslun_core.planning.report import jsonable, plan_report


def _fmt_intervals(sweeps: list[dict[str, Any]]) -> str:
    chains: dict[int, list[dict[str, Any]]] = {}
    for s in sweeps:
        chains.setdefault(s["chain"], []).append(s)
    parts = [f"{c[0]['yaw_start_deg']:.2f} -> {c[-1]['yaw_end_deg']:.2f}" for c in chains.values()]
    return ", ".join(parts)


def plan_table(doc: dict[str, Any], title: str) -> list[str]:
    """The lines of one plan's table (a plan document or its ``baseline``)."""
    lines = [title]
    lines.append(f"{'ring':>4}  {'range_m':>8}  {'pitch_deg':>9}  {'hfov_deg':>13}  {'segs':>4}  {'time_s':>7}  "
                 "yaw intervals (deg, flown order)")
    for i, r in enumerate(doc["rings"], 1):
        hf = [s["hfov_deg"] for s in r["sweeps"]]
        hfov = f"{min(hf):.2f}" if max(hf) - min(hf) < 1e-9 else f"{min(hf):.2f}-{max(hf):.2f}"
        rng = "horizon" if math.isinf(r["range_m"]) else f"{r['range_m']:.1f}"
        lines.append(f"{i:>4}  {rng:>8}  {r['pitch_deg']:>9.3f}  {hfov:>13}  {len(r['sweeps']):>4}  "
                     f"{r['time_s']:>7.1f}  {_fmt_intervals(r['sweeps'])}")
    lines.append(f"scan {doc['scan_time_s']:.1f} s + repositioning {doc['reposition_time_s']:.1f} s "
                 f"= total {doc['total_time_s']:.1f} s")
    lines.append(f"true-footprint coverage {100 * doc['coverage_fraction']:.3f} % "
                 f"(uncovered {doc['uncovered_area_m2']:.1f} m2), "
                 f"below gamma_w {100 * doc['undetectable_fraction']:.3f} %, "
                 f"redundant area {doc['redundant_area_m2'] / 1e6:.3f} km2")
    return lines


def cmd_plan(args: argparse.Namespace) -> int:
    mission = load_mission(args.mission)
    report = plan_report(mission, args.strategy, args.baseline)
    doc = report.document
    if args.plot:
        from auslun_core.cli.plotting import plot_plan

        plot_plan(report.plan, args.plot, baseline=report.baseline)
    if args.json:
        emit(json.dumps(jsonable(doc), indent=2))
        return 0
    emit("\n".join(plan_table(doc, f"{mission.name} — {doc['strategy']} plan, "
                                   f"UAV at ({', '.join(f'{v:g}' for v in mission.uav_position_m)}) m")))
    if report.baseline is not None:
        b, c = doc["baseline"], doc["comparison"]
        emit()
        emit("\n".join(plan_table(b, "fixed-sector baseline (same rings, pitches and HFOVs as the fixed-HFOV plan, "
                                     "each ring over the whole sector)")))
        emit(f"\nAUSLUN vs baseline: total time -{c['time_reduction_pct']:.1f} %, "
             f"redundant area -{c['redundant_area_reduction_pct']:.1f} %")
    for w in doc["warnings"]:
        emit(f"warning: {w}")
    if args.plot:
        emit(f"figure written to {args.plot}")
    return 0


def add_parsers(sub: Any) -> None:
    """Register ``auslun plan`` (its benchmark is in :mod:`auslun_core.cli.bench.plan`)."""
    p = sub.add_parser("plan", help="plan the annular pod search of a mission",
                       description="Plan the far-to-near annular pod search of a mission and report "
                                   "true-footprint coverage, detectability and times.")
    p.add_argument("mission", help=f"mission JSON file, or a shipped case: {', '.join(CASE_NAMES)}")
    p.add_argument("--baseline", action="store_true", help="also plan the fixed-sector baseline and compare")
    p.add_argument("--strategy", choices=["auto", "fixed", "zoom"], default="auto",
                   help="fixed: one HFOV per ring; zoom: zoom-aware sweeps; auto (default): the faster")
    p.add_argument("--json", action="store_true", help="print one JSON object (degrees) instead of the table")
    p.add_argument("--plot", metavar="FILE.png", help="write the paper-style plan figure")
    p.set_defaults(func=cmd_plan)

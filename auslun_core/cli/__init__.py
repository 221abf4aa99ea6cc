"""The ``auslun`` command.

    auslun plan MISSION [--baseline] [--strategy auto|fixed|zoom] [--json] [--plot FILE.png]
    auslun bench plan [MISSION ...] [--repeat N] [--json] [--markdown] [--plot-dir DIR]
    auslun estimate LOG.csv [-o EST.csv] [--mode paper|async] [--target laser|datalink] [--baseline direct|mean]
    auslun bench estimate [--runs N] [--seed S] [--json] [--write-logs DIR] [--plot FILE.png]

MISSION is a mission JSON file or the name of a shipped case (yas, corridor, bay).
Degrees at this edge; exit code 2 on bad input, with a message naming the field.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
from pathlib import Path
from typing import Any

from auslun_core import __version__
from auslun_core.cli.common import EXIT_BAD_INPUT, CliError, emit
from auslun_core.mission import CASE_NAMES, Mission, MissionError, load_mission

log = logging.getLogger("auslun")

# ----------------------------------------------------------------------------- plan
def _plan_document(mission: Mission, strategy: str, with_baseline: bool) -> dict[str, Any]:
    from auslun_core.planning.coverage import evaluate_plan
    from auslun_core.planning.rings import RingPlanner, SectorBaseline

    plan = RingPlanner(strategy).plan(mission)  # type: ignore[arg-type]
    doc = plan.to_dict()
    doc.update(evaluate_plan(plan).to_dict())
    if with_baseline:
        fixed = plan if plan.strategy == "fixed" else RingPlanner("fixed").plan(mission)
        base = SectorBaseline().plan(mission, fixed)
        bdoc = base.to_dict()
        bdoc.update(evaluate_plan(base).to_dict())
        doc["baseline"] = bdoc
        doc["comparison"] = {
            "time_reduction_pct": 100.0 * (1.0 - plan.total_time_s / base.total_time_s),
            "scan_time_reduction_pct": 100.0 * (1.0 - plan.scan_time_s / base.scan_time_s),
            "redundant_area_reduction_pct": 100.0 * (1.0 - doc["redundant_area_m2"] / bdoc["redundant_area_m2"])
            if bdoc["redundant_area_m2"] > 0 else 0.0,
        }
        doc["_baseline_plan"] = base
    doc["_plan"] = plan
    return doc


def _fmt_intervals(sweeps: list[dict[str, Any]]) -> str:
    chains: dict[int, list[dict[str, Any]]] = {}
    for s in sweeps:
        chains.setdefault(s["chain"], []).append(s)
    parts = [f"{c[0]['yaw_start_deg']:.2f} -> {c[-1]['yaw_end_deg']:.2f}" for c in chains.values()]
    return ", ".join(parts)


def _plan_table(doc: dict[str, Any], title: str) -> list[str]:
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
    doc = _plan_document(mission, args.strategy, args.baseline)
    plan = doc.pop("_plan")
    base = doc.pop("_baseline_plan", None)
    if doc.get("baseline") is not None:
        doc["baseline"].pop("_plan", None)
    if args.plot:
        from auslun_core.cli.plotting import plot_plan

        plot_plan(plan, args.plot, baseline=base)
    if args.json:
        emit(json.dumps(_jsonable(doc), indent=2))
        return 0
    emit("\n".join(_plan_table(doc, f"{mission.name} — {doc['strategy']} plan, "
                                     f"UAV at ({', '.join(f'{v:g}' for v in mission.uav_position_m)}) m")))
    if base is not None:
        b, c = doc["baseline"], doc["comparison"]
        emit()
        emit("\n".join(_plan_table(b, "fixed-sector baseline (same rings, pitches and HFOVs as the fixed-HFOV plan, "
                                       "each ring over the whole sector)")))
        emit(f"\nAUSLUN vs baseline: total time -{c['time_reduction_pct']:.1f} %, "
              f"redundant area -{c['redundant_area_reduction_pct']:.1f} %")
    for w in doc["warnings"]:
        emit(f"warning: {w}")
    if args.plot:
        emit(f"figure written to {args.plot}")
    return 0


def _jsonable(o: Any) -> Any:
    if isinstance(o, dict):
        return {k: _jsonable(v) for k, v in o.items()}
    if isinstance(o, list | tuple):
        return [_jsonable(v) for v in o]
    if isinstance(o, float) and not math.isfinite(o):
        return None
    return o


# ----------------------------------------------------------------------------- bench
def cmd_bench_plan(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from auslun_core.cli.bench.plan import plan_benchmark
    from auslun_core.cli.common import machine_description

    sources = args.missions or list(CASE_NAMES)
    missions = [(Path(s).stem if s not in CASE_NAMES else s, load_mission(s)) for s in sources]
    with tqdm(total=len(missions), desc="bench plan", unit="case", file=sys.stderr,
              disable=args.no_progress) as bar:
        rows = plan_benchmark(missions, repeat=args.repeat, metrics_repeat=args.metrics_repeat,
                              strategy=args.strategy, progress=lambda _l: bar.update(1))
    if args.plot_dir:
        from auslun_core.cli.plotting import plot_plan
        from auslun_core.planning.rings import RingPlanner, SectorBaseline

        out = Path(args.plot_dir)
        out.mkdir(parents=True, exist_ok=True)
        for label, m in missions:
            plan = RingPlanner(args.strategy).plan(m)
            plot_plan(plan, out / f"plan_{label}.png", baseline=SectorBaseline().plan(m))
    machine = machine_description()
    if args.json:
        emit(json.dumps(_jsonable({"machine": machine, "rows": [r.to_dict() for r in rows]}), indent=2))
        return 0
    if args.markdown:
        emit("| Case | Area (km²) | Rings (ours / paper) | Total time, ours (s) | Fixed-HFOV rings (s) "
              "| Baseline (s) | Paper A / base (s) | Time red. ours / paper (%) | Redundant-area red. ours / paper (%) "
              "| Coverage (%) |")
        emit("|---|---|---|---|---|---|---|---|---|---|")
        for r in rows:
            p = r.paper or {}
            emit(f"| {r.name} | {r.area_km2:.2f} | {r.rings} / {p.get('rings', '–')} | {r.total_time_s:.1f} "
                  f"| {r.fixed_total_time_s:.1f} | {r.baseline_total_time_s:.1f} "
                  f"| {p.get('scan_time_s', '–')} / {p.get('baseline_scan_time_s', '–')} "
                  f"| {r.time_reduction_pct:.1f} / {p.get('time_reduction_pct', '–')} "
                  f"| {r.area_reduction_pct:.1f} / {p.get('area_reduction_pct', '–')} "
                  f"| {100 * r.coverage_fraction:.2f} |")
        emit(f"\nMachine: {machine}. Plan {', '.join(f'{r.case} {r.plan_ms:.1f} ms' for r in rows)}; "
              f"metrics {', '.join(f'{r.case} {r.metrics_ms:.0f} ms' for r in rows)} (medians).")
        return 0
    emit(f"{'case':<10} {'rings':>5} {'total_s':>8} {'fixed_s':>8} {'base_s':>8} {'paper_s':>8} "
          f"{'time_red%':>9} {'area_red%':>9} {'cover%':>8} {'below_g%':>8} {'plan_ms':>8} {'metrics_ms':>10}")
    for r in rows:
        p = r.paper or {}
        paper_s = f"{p['scan_time_s']:.1f}" if "scan_time_s" in p else "-"
        emit(f"{r.case:<10} {r.rings:>5} {r.total_time_s:>8.1f} {r.fixed_total_time_s:>8.1f} "
              f"{r.baseline_total_time_s:>8.1f} {paper_s:>8} {r.time_reduction_pct:>9.1f} {r.area_reduction_pct:>9.1f} "
              f"{100 * r.coverage_fraction:>8.3f} {100 * r.undetectable_fraction:>8.3f} {r.plan_ms:>8.2f} "
              f"{r.metrics_ms:>10.1f}")
    emit(f"machine: {machine}; medians of {args.repeat} plans and {args.metrics_repeat} metric evaluations")
    return 0


# ----------------------------------------------------------------------------- parser
def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="auslun",
        description="AUSLUN ground-control station: pod-search planning and bearing-range estimation "
                    "for a fixed-hover UAV.",
    )
    ap.add_argument("--version", action="version", version=f"auslun {__version__}")
    ap.add_argument("-v", "--verbose", action="store_true", help="log debug messages to stderr")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")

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

    b = sub.add_parser("bench", help="benchmarks that print figures", description="Benchmarks that print figures.")
    bsub = b.add_subparsers(dest="bench", required=True, metavar="BENCH")
    bp = bsub.add_parser("plan", help="plan the shipped cases (or given missions) and time it",
                         description="Plan each mission N times: median time per plan and per metrics "
                                     "evaluation, and the comparison with the baseline and the paper's table.")
    bp.add_argument("missions", nargs="*", help=f"mission files or case names (default: {' '.join(CASE_NAMES)})")
    bp.add_argument("--repeat", type=int, default=20, help="plans per mission (default 20)")
    bp.add_argument("--metrics-repeat", type=int, default=3, help="metric evaluations per mission (default 3)")
    bp.add_argument("--strategy", choices=["auto", "fixed", "zoom"], default="auto")
    bp.add_argument("--json", action="store_true", help="print JSON")
    bp.add_argument("--markdown", action="store_true", help="print the README's comparison table")
    bp.add_argument("--plot-dir", metavar="DIR", help="also write plan_<case>.png figures into DIR")
    bp.add_argument("--no-progress", action="store_true", help="no progress bar")
    bp.set_defaults(func=cmd_bench_plan)
    from auslun_core.cli.estimate import add_parsers
    from auslun_core.cli.mission import add_parsers as add_mission_parsers
    from auslun_core.cli.serve import add_parsers as add_serve_parsers

    add_parsers(sub, bsub)
    add_mission_parsers(sub, bsub)
    add_serve_parsers(sub, bsub)
    from auslun_core.cli.bench.vision import add_parser as add_vision_parser

    add_vision_parser(bsub)
    return ap


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    for name in ("repeat", "metrics_repeat", "runs", "workers"):
        if getattr(args, name, 1) is not None and getattr(args, name, 1) < 1:
            parser.error(f"--{name.replace('_', '-')}: must be >= 1")
    try:
        return int(args.func(args))
    except MissionError as exc:
        emit(f"error: {exc}", err=True)
        return EXIT_BAD_INPUT
    except CliError as exc:
        emit(f"error: {exc}", err=True)
        return EXIT_BAD_INPUT



"""``auslun bench plan``: the planner's figures anyone can rerun.

``plan_benchmark`` plans each mission repeatedly (median wall time per plan and per
metrics evaluation) and compares the result with the fixed-HFOV plan, the fixed-sector
baseline and, for the shipped cases, the paper's table (tab:polygon_search_results).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

from auslun_core.cli.common import emit, machine_description
from auslun_core.mission import CASE_NAMES, Mission, load_mission
from auslun_core.planning.baseline import SectorBaseline
from auslun_core.planning.coverage import evaluate_plan
from auslun_core.planning.report import jsonable
from auslun_core.planning.rings import RingPlanner


@dataclass(frozen=True)
class PlanBenchRow:
    """One mission's figures (times in s, areas in m^2, wall times in ms)."""

    case: str
    name: str
    area_km2: float
    rings: int
    total_time_s: float
    scan_time_s: float
    reposition_time_s: float
    fixed_total_time_s: float
    baseline_total_time_s: float
    coverage_fraction: float
    undetectable_fraction: float
    redundant_area_m2: float
    baseline_redundant_area_m2: float
    plan_ms: float
    metrics_ms: float
    paper: dict[str, Any] | None

    @property
    def time_reduction_pct(self) -> float:
        return 100.0 * (1.0 - self.total_time_s / self.baseline_total_time_s)

    @property
    def area_reduction_pct(self) -> float:
        return 100.0 * (1.0 - self.redundant_area_m2 / self.baseline_redundant_area_m2)

    def to_dict(self) -> dict[str, Any]:
        d = dict(self.__dict__)
        d["time_reduction_pct"] = self.time_reduction_pct
        d["area_reduction_pct"] = self.area_reduction_pct
        return d


def _median_ms(fn: Callable[[], object], repeat: int) -> float:
    times = []
    for _ in range(max(repeat, 1)):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times)


def plan_benchmark(
    missions: Iterable[tuple[str, Mission]],
    *,
    repeat: int = 20,
    metrics_repeat: int = 3,
    strategy: str = "auto",
    progress: Callable[[str], None] | None = None,
) -> list[PlanBenchRow]:
    """Plan and evaluate each ``(label, mission)``; see the module docstring."""
    rows = []
    for label, mission in missions:
        planner = RingPlanner(strategy)  # type: ignore[arg-type]
        planner.plan(mission)  # warm-up
        plan_ms = _median_ms(partial(planner.plan, mission), repeat)
        plan = planner.plan(mission)
        fixed = RingPlanner("fixed").plan(mission)
        base = SectorBaseline().plan(mission, fixed)
        metrics_ms = _median_ms(partial(evaluate_plan, plan), metrics_repeat)
        mp, mb = evaluate_plan(plan), evaluate_plan(base)
        paper = mission.extra.get("paper_result")
        rows.append(PlanBenchRow(
            case=label, name=mission.name, area_km2=mp.polygon_area_m2 / 1e6, rings=len(plan.rings),
            total_time_s=plan.total_time_s, scan_time_s=plan.scan_time_s,
            reposition_time_s=plan.reposition_time_s, fixed_total_time_s=fixed.total_time_s,
            baseline_total_time_s=base.total_time_s, coverage_fraction=mp.coverage_fraction,
            undetectable_fraction=mp.undetectable_fraction, redundant_area_m2=mp.redundant_area_m2,
            baseline_redundant_area_m2=mb.redundant_area_m2, plan_ms=plan_ms, metrics_ms=metrics_ms,
            paper=dict(paper) if isinstance(paper, dict) else None,
        ))
        if progress is not None:
            progress(label)
    return rows


def _markdown(rows: list[PlanBenchRow], machine: str) -> None:
    """The README's comparison table."""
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


def _table(rows: list[PlanBenchRow], machine: str, repeat: int, metrics_repeat: int) -> None:
    emit(f"{'case':<10} {'rings':>5} {'total_s':>8} {'fixed_s':>8} {'base_s':>8} {'paper_s':>8} "
         f"{'time_red%':>9} {'area_red%':>9} {'cover%':>8} {'below_g%':>8} {'plan_ms':>8} {'metrics_ms':>10}")
    for r in rows:
        p = r.paper or {}
        paper_s = f"{p['scan_time_s']:.1f}" if "scan_time_s" in p else "-"
        emit(f"{r.case:<10} {r.rings:>5} {r.total_time_s:>8.1f} {r.fixed_total_time_s:>8.1f} "
             f"{r.baseline_total_time_s:>8.1f} {paper_s:>8} {r.time_reduction_pct:>9.1f} {r.area_reduction_pct:>9.1f} "
             f"{100 * r.coverage_fraction:>8.3f} {100 * r.undetectable_fraction:>8.3f} {r.plan_ms:>8.2f} "
             f"{r.metrics_ms:>10.1f}")
    emit(f"machine: {machine}; medians of {repeat} plans and {metrics_repeat} metric evaluations")


def _plot_all(missions: list[tuple[str, Mission]], strategy: str, plot_dir: str) -> None:
    from auslun_core.cli.plotting import plot_plan

    out = Path(plot_dir)
    out.mkdir(parents=True, exist_ok=True)
    for label, m in missions:
        plan = RingPlanner(strategy).plan(m)  # type: ignore[arg-type]
        plot_plan(plan, out / f"plan_{label}.png", baseline=SectorBaseline().plan(m))


def cmd_bench_plan(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    sources = args.missions or list(CASE_NAMES)
    missions = [(Path(s).stem if s not in CASE_NAMES else s, load_mission(s)) for s in sources]
    with tqdm(total=len(missions), desc="bench plan", unit="case", file=sys.stderr,
              disable=args.no_progress) as bar:
        rows = plan_benchmark(missions, repeat=args.repeat, metrics_repeat=args.metrics_repeat,
                              strategy=args.strategy, progress=lambda _l: bar.update(1))
    if args.plot_dir:
        _plot_all(missions, args.strategy, args.plot_dir)
    machine = machine_description()
    if args.json:
        emit(json.dumps(jsonable({"machine": machine, "rows": [r.to_dict() for r in rows]}), indent=2))
    elif args.markdown:
        _markdown(rows, machine)
    else:
        _table(rows, machine, args.repeat, args.metrics_repeat)
    return 0


def add_parsers(bench_sub: Any) -> None:
    """Register ``auslun bench plan`` on the ``bench`` sub-command parsers."""
    bp = bench_sub.add_parser("plan", help="plan the shipped cases (or given missions) and time it",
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

"""Benchmarks behind ``auslun bench``: figures anyone can rerun.

``plan_benchmark`` plans each mission repeatedly (median wall time per plan and per
metrics evaluation) and compares the result with the fixed-HFOV plan, the fixed-sector
baseline and, for the shipped cases, the paper's table (tab:polygon_search_results).
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from functools import partial
from typing import Any

from auslun_core.mission import Mission
from auslun_core.planning.coverage import evaluate_plan
from auslun_core.planning.rings import RingPlanner, SectorBaseline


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

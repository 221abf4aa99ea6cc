"""The plan document: a mission's plan, its metrics and, optionally, the fixed-sector
baseline and the comparison with it, as one plain dict (degrees, metres, seconds).

This is what ``auslun plan --json`` prints and what ``POST /api/plan`` answers; both build it
here.  Pure: no files, no printing.  :func:`jsonable` turns the document into what JSON can
carry (non-finite floats, such as a horizon ring's infinite range, become null).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from auslun_core.mission import Mission
from auslun_core.planning.baseline import SectorBaseline
from auslun_core.planning.coverage import evaluate_plan
from auslun_core.planning.plan import ScanPlan
from auslun_core.planning.rings import RingPlanner


@dataclass(frozen=True)
class PlanReport:
    """The plan and baseline objects (for figures) with their document."""

    plan: ScanPlan
    baseline: ScanPlan | None
    document: dict[str, Any]


def _comparison(plan: ScanPlan, base: ScanPlan, doc: dict[str, Any], bdoc: dict[str, Any]) -> dict[str, float]:
    """Reductions of the plan against the baseline, in percent."""
    return {
        "time_reduction_pct": 100.0 * (1.0 - plan.total_time_s / base.total_time_s),
        "scan_time_reduction_pct": 100.0 * (1.0 - plan.scan_time_s / base.scan_time_s),
        "redundant_area_reduction_pct": 100.0 * (1.0 - doc["redundant_area_m2"] / bdoc["redundant_area_m2"])
        if bdoc["redundant_area_m2"] > 0 else 0.0,
    }


def plan_report(mission: Mission, strategy: str = "auto", with_baseline: bool = False) -> PlanReport:
    """Plan ``mission`` with ``strategy`` (auto, fixed or zoom) and evaluate it; with
    ``with_baseline`` also the fixed-sector baseline on the fixed-HFOV plan's rings and the
    comparison (document keys ``baseline`` and ``comparison``)."""
    plan = RingPlanner(strategy).plan(mission)  # type: ignore[arg-type]
    doc = plan.to_dict()
    doc.update(evaluate_plan(plan).to_dict())
    base = None
    if with_baseline:
        fixed = plan if plan.strategy == "fixed" else RingPlanner("fixed").plan(mission)
        base = SectorBaseline().plan(mission, fixed)
        bdoc = base.to_dict()
        bdoc.update(evaluate_plan(base).to_dict())
        doc["baseline"] = bdoc
        doc["comparison"] = _comparison(plan, base, doc, bdoc)
    return PlanReport(plan, base, doc)


def plan_document(mission: Mission, strategy: str = "auto", with_baseline: bool = False) -> dict[str, Any]:
    """The document of :func:`plan_report` (not yet :func:`jsonable`)."""
    return plan_report(mission, strategy, with_baseline).document


def jsonable(o: Any) -> Any:
    """``o`` with tuples as lists and non-finite floats as None, for strict JSON."""
    if isinstance(o, dict):
        return {k: jsonable(v) for k, v in o.items()}
    if isinstance(o, list | tuple):
        return [jsonable(v) for v in o]
    if isinstance(o, float) and not math.isfinite(o):
        return None
    return o

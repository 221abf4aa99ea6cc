"""The pure search planner (paper section "FOV-Aware Pod Search"): from a mission (polygon,
hover point, search and pod parameters) to the pod's ring-by-ring command sequence, and what
that sequence really covers.

Modules, along the math:

* :mod:`.polar`: the polygon seen from the hover point, range intervals along bearing rays;
* :mod:`.rays`: per-ray state of the far-to-near construction (detection and overlap
  constraints, a piece's pitch and band);
* :mod:`.rings`: :class:`RingPlanner`, the polygon-aware planner (fixed, zoom-aware, auto);
* :mod:`.baseline`: :class:`SectorBaseline`, the fixed-sector raster of the paper's comparison;
* :mod:`.plan`: :class:`ScanPlan` and its rings, sweeps and segments, their times, the plan
  contract :func:`check_plan` and the range-from-pitch relation :func:`ground_range_m`;
* :mod:`.coverage`: plan metrics from the true camera footprints (:func:`evaluate_plan`);
* :mod:`.report`: the plan document the CLI and the server give out.

Pure: no clock, no I/O, no module-level state; radians inside.  May import numpy, shapely and
the core's geometry modules (:mod:`auslun_core.camera`, :mod:`~auslun_core.frames`,
:mod:`~auslun_core.mission`, :mod:`~auslun_core.params`, :mod:`~auslun_core.types`); nothing from
:mod:`auslun_core.supervision`, :mod:`auslun_core.sim`, :mod:`auslun_core.drivers`,
:mod:`auslun_core.cli` or ``gcs_server``.
"""

from auslun_core.planning.baseline import SectorBaseline
from auslun_core.planning.coverage import PlanMetrics, evaluate_plan, segment_coverage
from auslun_core.planning.plan import Ring, ScanPlan, Segment, Sweep, check_plan, ground_range_m, ground_ranges_m
from auslun_core.planning.polar import PolarProfile
from auslun_core.planning.rays import detection_limit_m, max_hfov_for_range_rad
from auslun_core.planning.rings import STRATEGIES, PlanningError, RingPlanner, Strategy, plan_search

__all__ = [
    "STRATEGIES",
    "PlanMetrics",
    "PlanningError",
    "PolarProfile",
    "Ring",
    "RingPlanner",
    "ScanPlan",
    "SectorBaseline",
    "Segment",
    "Strategy",
    "Sweep",
    "check_plan",
    "detection_limit_m",
    "evaluate_plan",
    "ground_range_m",
    "ground_ranges_m",
    "max_hfov_for_range_rad",
    "plan_search",
    "segment_coverage",
]

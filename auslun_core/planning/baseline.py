"""The baseline the paper compares the planner with: "a fixed-sector angular raster scan with
matched pitch rings and dwell time" (Table tab:simulation_parameters, the planning cases).

It takes the rings of the one-HFOV-per-ring plan of :class:`~auslun_core.planning.rings.RingPlanner`
(same pitches, HFOVs, overlap eta and in-view time T_s) and sweeps each one over the whole
admissible yaw sector, from one sector edge to the other, alternating direction ring to ring,
whatever part of the sector the polygon occupies.  The difference in time and redundant
coverage between the two is what the polygon-aware yaw intervals save.

Radians inside; the result is a :class:`~auslun_core.planning.plan.ScanPlan` of strategy
``baseline``.
"""

from __future__ import annotations

import math

from auslun_core.mission import Mission
from auslun_core.planning.plan import Ring, ScanPlan, Segment, Sweep
from auslun_core.planning.rings import RingPlanner

__all__ = ["SectorBaseline"]


class SectorBaseline:
    """The fixed-sector angular raster of the paper's comparison: the rings, pitches, HFOVs,
    overlap and in-view time of the one-HFOV-per-ring plan, each ring swept over the whole
    admissible sector (pod centre from one sector edge to the other)."""

    def plan(self, mission: Mission, reference: ScanPlan | None = None) -> ScanPlan:
        """The baseline of ``mission``; ``reference`` is the fixed-strategy plan to take the
        rings from (planned here when it is None or of another strategy)."""
        ref = reference
        if ref is None or ref.strategy != "fixed":
            ref = RingPlanner("fixed").plan(mission)
        s = mission.search
        c = s.yaw_center_rad
        half = min(s.yaw_span_rad, 2 * math.pi) / 2
        rings = []
        for k, ring in enumerate(ref.rings):
            main = ring.main_segment
            a, b = (c - half, c + half) if k % 2 == 0 else (c + half, c - half)
            seg = Segment(a, b, main.pitch_rad, main.hfov_rad, main.rate_rad_s, main.far_range_m)
            rings.append(Ring((Sweep((seg,)),)))
        return ScanPlan(mission, tuple(rings), "baseline", ref.warnings)

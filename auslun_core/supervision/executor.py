"""Executes a :class:`~auslun_core.planning.rings.ScanPlan` on the pod, and remembers where it
stopped so that a target loss resumes the *remaining* plan.

Each segment is a slew to its start (pitch, yaw, HFOV at the pod's max rate) followed by the
sweep to its end yaw at the sweep rate HFOV / T_s.  Progress is judged by the pod's own
at-command flags (chi), never by the noisy angle feedback; a phase only counts as done on a
tick after its command was issued.  The sweep's nominal yaw is integrated from the command
time so that an interruption knows how far the sweep got.

Plan yaws are absolute (local frame); pod yaw is relative to the UAV body, so the executor
subtracts the body yaw given at each call.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from auslun_core.observation import PodCommand, PodFeedback
from auslun_core.planning.rings import ScanPlan, Segment


@dataclass
class _Cursor:
    index: int = 0
    phase: str = "slew"  # "slew" | "sweep"
    phase_t0: float = math.nan
    issued: bool = False
    resume_yaw_rad: float | None = None  # start the current segment's sweep here instead


class ScanExecutor:
    """Turns a scan plan into pod commands, tick by tick.

    Args:
        plan: the plan (absolute yaws, radians).
        rate_limit_rad_s: pod slew rate.
    """

    def __init__(self, plan: ScanPlan, rate_limit_rad_s: float) -> None:
        self.plan = plan
        self.segments: list[Segment] = plan.segments
        self.rate_limit_rad_s = rate_limit_rad_s
        self.cursor = _Cursor()
        self.passes = 0
        self._total_time = sum(s.time_s for s in self.segments) or 1.0
        self._done_time = 0.0

    @property
    def complete(self) -> bool:
        return self.cursor.index >= len(self.segments)

    @property
    def progress(self) -> float:
        """Fraction of the plan's scan time flown (0..1)."""
        return min(1.0, self._done_time / self._total_time)

    def restart(self) -> None:
        """Fly the whole plan again (after a complete pass without a detection)."""
        self.cursor = _Cursor()
        self._done_time = 0.0
        self.passes += 1

    def interrupt(self, t_s: float) -> None:
        """Stop here; the next :meth:`command` resumes this segment from the yaw the sweep
        had reached, backed off by half an image so nothing is skipped."""
        c = self.cursor
        if self.complete:
            return
        seg = self.segments[c.index]
        if c.phase == "sweep" and c.issued:
            yaw = self._sweep_yaw(seg, t_s)
            back = 0.5 * seg.hfov_rad * (1.0 if seg.yaw_end_rad >= seg.yaw_start_rad else -1.0)
            lo, hi = sorted((seg.yaw_start_rad, seg.yaw_end_rad))
            c.resume_yaw_rad = min(max(yaw - back, lo), hi)
        c.phase, c.issued, c.phase_t0 = "slew", False, math.nan

    def pointing(self, t_s: float, body_yaw_rad: float) -> tuple[float, float, float] | None:
        """Where the plan has the pod now (pitch, yaw relative to the body, HFOV) during a
        sweep (the nominal sweep yaw); None during a slew, when only the feedback knows."""
        c = self.cursor
        if self.complete or c.phase != "sweep" or not c.issued:
            return None
        seg = self.segments[c.index]
        return seg.pitch_rad, self._sweep_yaw(seg, t_s) - body_yaw_rad, seg.hfov_rad

    def _start_yaw(self, seg: Segment) -> float:
        r = self.cursor.resume_yaw_rad
        return seg.yaw_start_rad if r is None else r

    def _sweep_yaw(self, seg: Segment, t_s: float) -> float:
        start = self._start_yaw(seg)
        d = 1.0 if seg.yaw_end_rad >= start else -1.0
        yaw = start + d * seg.rate_rad_s * max(t_s - self.cursor.phase_t0, 0.0)
        return min(yaw, seg.yaw_end_rad) if d > 0 else max(yaw, seg.yaw_end_rad)

    def command(self, t_s: float, fb: PodFeedback, body_yaw_rad: float) -> PodCommand | None:
        """The pod command for this tick; None once the plan is complete."""
        c = self.cursor
        while not self.complete:
            seg = self.segments[c.index]
            if c.phase == "slew":
                if c.issued and fb.settled:
                    c.phase, c.issued, c.phase_t0 = "sweep", False, t_s
                    continue
                c.issued = True
                return self._cmd(seg.pitch_rad, self._start_yaw(seg), seg.hfov_rad, self.rate_limit_rad_s,
                                 body_yaw_rad)
            if c.issued and fb.at_yaw and self._sweep_yaw(seg, t_s) == seg.yaw_end_rad:
                self._done_time += seg.time_s
                self.cursor = _Cursor(index=c.index + 1)
                c = self.cursor
                continue
            if not c.issued:
                c.issued, c.phase_t0 = True, t_s
            return self._cmd(seg.pitch_rad, seg.yaw_end_rad, seg.hfov_rad, seg.rate_rad_s, body_yaw_rad)
        return None

    @staticmethod
    def _cmd(pitch: float, yaw_abs: float, hfov: float, rate: float, body_yaw_rad: float) -> PodCommand:
        # not wrapped: a sweep across +-180 deg stays continuous for the pod
        return PodCommand(pitch, yaw_abs - body_yaw_rad, hfov, rate, laser_on=False)

"""Paper-style figure of a search plan (matplotlib, PNG).

Panel 1 shows the combined plan: polygon, the planned annular footprint of every segment
(between the ground hits of its image's bottom and top edges, clipped at the polygon's
farthest range where the top edge is at or above the horizon), the active yaw sweeps as red
arcs at each ring's centre range, and the UAV.  One panel per ring follows.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from auslun_core.camera import vfov_from_hfov
from auslun_core.planning.plan import ScanPlan, Segment

_RING_COLOURS = ("#4c72b0", "#55a868", "#8172b2", "#ccb974", "#64b5cd", "#dd8452", "#937860")


def _edges_m(plan: ScanPlan, seg: Segment, clip_m: float) -> tuple[float, float, float]:
    h = plan.mission.altitude_m
    v = vfov_from_hfov(seg.hfov_rad, plan.mission.pod.aspect_ratio)
    near = 0.0 if seg.pitch_rad + v / 2 >= math.pi / 2 else h / math.tan(seg.pitch_rad + v / 2)
    far = clip_m if seg.pitch_rad - v / 2 <= 0 else min(clip_m, h / math.tan(seg.pitch_rad - v / 2))
    centre = clip_m if seg.pitch_rad <= 0 else min(clip_m, h / math.tan(seg.pitch_rad))
    return near, far, centre


def _annulus(ax: Any, cx: float, cy: float, r0: float, r1: float, a0: float, a1: float, **kw: Any) -> None:
    t = np.linspace(a0, a1, max(8, int(abs(a1 - a0) / math.radians(0.5))))
    xs = np.concatenate([cx + r1 * np.cos(t), cx + r0 * np.cos(t[::-1])])
    ys = np.concatenate([cy + r1 * np.sin(t), cy + r0 * np.sin(t[::-1])])
    ax.fill(xs, ys, **kw)


def _draw(ax: Any, plan: ScanPlan, rings: list[int], clip_m: float, title: str) -> None:
    m = plan.mission
    cx, cy = m.uav_xy_m
    poly = np.asarray(m.polygon_xy_m + (m.polygon_xy_m[0],))
    for i in rings:
        colour = _RING_COLOURS[i % len(_RING_COLOURS)]
        for k, seg in enumerate(plan.rings[i].segments):
            near, far, centre = _edges_m(plan, seg, clip_m)
            a0, a1 = sorted((seg.yaw_start_rad, seg.yaw_end_rad))
            _annulus(ax, cx, cy, near, far, a0, a1, color=colour, alpha=0.25, lw=0,
                     label=f"ring {i + 1} footprint" if k == 0 else None)
            t = np.linspace(a0, a1, max(4, int((a1 - a0) / math.radians(0.25))))
            ax.plot(cx + centre * np.cos(t), cy + centre * np.sin(t), color="#d62728", lw=1.6,
                    label="active yaw sweep" if (i == rings[0] and k == 0) else None)
    ax.plot(poly[:, 0], poly[:, 1], color="black", lw=1.4, label="search polygon")
    ax.plot([cx], [cy], marker="^", color="black", ms=9, ls="none", label="UAV")
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=10)
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    pad = 0.08 * clip_m
    xs = np.concatenate([poly[:, 0], [cx]])
    ys = np.concatenate([poly[:, 1], [cy]])
    ax.set_xlim(xs.min() - pad, xs.max() + pad)
    ax.set_ylim(ys.min() - pad, ys.max() + pad)
    ax.grid(True, lw=0.3, alpha=0.5)


def plot_plan(plan: ScanPlan, path: str | Path, *, baseline: ScanPlan | None = None) -> Path:
    """Write the figure of ``plan`` (and, if given, the baseline's totals in the title) to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    m = plan.mission
    cx, cy = m.uav_xy_m
    v = np.asarray(m.polygon_xy_m) - np.array([cx, cy])
    clip_m = 1.02 * float(np.hypot(v[:, 0], v[:, 1]).max())
    n = len(plan.rings)
    fig, axes = plt.subplots(1, n + 1, figsize=(5.2 * (n + 1), 5.2), squeeze=False)
    head = f"{m.name}: {n} ring(s), {plan.total_time_s:.1f} s ({plan.strategy})"
    if baseline is not None:
        head += f"; fixed-sector baseline {baseline.total_time_s:.1f} s"
    _draw(axes[0][0], plan, list(range(n)), clip_m, head)
    axes[0][0].legend(loc="best", fontsize=7)
    for i, ring in enumerate(plan.rings):
        main = ring.main_segment
        _draw(axes[0][i + 1], plan, [i], clip_m,
              f"ring {i + 1}: pitch {math.degrees(main.pitch_rad):.2f} deg, HFOV {math.degrees(main.hfov_rad):.2f} deg"
              f"{' (narrowest)' if len(ring.segments) > 1 else ''}, {ring.time_s:.1f} s")
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out

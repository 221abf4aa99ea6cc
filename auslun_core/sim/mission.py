"""One simulated mission: the world, its drivers and the supervisor ticked faster than real
time; the outcome and the figures the campaign pools.

The loop is the same shell the server runs in real time: advance the world one frame,
observe through the drivers, step the supervisor, apply its actions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..drivers.sim import sim_driver_set
from ..planning import RingPlanner
from ..supervisor import TERMINAL_MODES, Mode, OperatorCommand, Supervisor, SupervisorParams
from .scenario import Scenario
from .world import World, WorldParams


@dataclass
class MissionResult:
    """What one run produced (times in s, distances in m)."""

    scenario: str
    seed: int
    outcome: str  # "handoff" | "timeout" | "aborted"
    time_to_handoff_s: float | None
    target_error_m: float | None
    min_usv_target_distance_m: float
    modes: list[dict[str, Any]]
    recoveries: list[dict[str, Any]]
    estimator: dict[str, Any]
    events: list[dict[str, Any]] = field(default_factory=list)
    sim_time_s: float = 0.0
    history: dict[str, list[Any]] = field(default_factory=dict)

    def to_dict(self, with_events: bool = False) -> dict[str, Any]:
        d = {k: v for k, v in self.__dict__.items() if k not in ("events", "history")}
        if with_events:
            d["events"] = self.events
        return d


def _counters(c: dict[str, int]) -> dict[str, Any]:
    fused = ("accepted", "bearing_only", "range_only")
    accepted = sum(c.get(k, 0) for k in fused)
    rejected = {k: v for k, v in c.items() if k not in (*fused, "frames") and v}
    return {"accepted": accepted, "bearing_range": c.get("accepted", 0), "bearing_only": c.get("bearing_only", 0),
            "range_only": c.get("range_only", 0), "rejected": rejected}


def run_mission(
    scenario: Scenario,
    seed: int,
    *,
    trigger_recovery_at_s: float | None = None,
    recovery_test_after_guide_s: float | None = None,
    recovery_test_duration_s: float = 8.0,
    frame_rate_hz: float = 10.0,
    world_params: WorldParams | None = None,
    keep_history: bool = False,
) -> MissionResult:
    """Fly one mission of ``scenario`` with ``seed`` until HANDOFF is complete, an abort, or
    the scenario's time limit.

    A forced visual-loss test (the operator's "recovery test": USV detections masked for
    ``recovery_test_duration_s``) is triggered at ``trigger_recovery_at_s`` (mission time) or
    ``recovery_test_after_guide_s`` after the first entry into GUIDE.
    """
    rng = np.random.default_rng(seed)
    world = World(scenario, world_params or WorldParams(), rng)
    drivers = sim_driver_set(world)
    plan = RingPlanner("auto").plan(scenario.mission)
    m = scenario.mission
    sup = Supervisor(plan, SupervisorParams(
        dock_xy_m=(float(scenario.dock_xy_m[0]), float(scenario.dock_xy_m[1])),
        dock_radius_m=float(scenario.dock_radius_m),
        hfov_min_rad=m.pod.zoom.hfov_min_rad, hfov_max_rad=m.pod.zoom.hfov_max_rad,
        aspect_ratio=m.pod.aspect_ratio, pod_rate_rad_s=m.pod.max_rate_rad_s,
        yaw_center_rad=m.search.yaw_center_rad, yaw_span_rad=min(m.search.yaw_span_rad, 2 * math.pi),
        in_view_time_s=m.search.in_view_time_s,
    ))
    dt = 1.0 / frame_rate_hz
    events: list[dict[str, Any]] = []
    modes: list[dict[str, Any]] = [{"t": 0.0, "mode": sup.mode.value, "reason": "initial"}]
    min_dist = math.inf
    handoff_t: float | None = None
    triggered = False
    hist: dict[str, list[Any]] = {k: [] for k in ("t", "pitch_deg", "yaw_deg", "hfov_deg", "mode", "usv_xy")}
    mode_index = {mode: i for i, mode in enumerate(Mode)}
    pending: tuple[OperatorCommand, ...] = (OperatorCommand("start"),)
    while world.t_s < scenario.duration_s:
        world.advance(dt)
        obs = drivers.observe()
        cmds = pending
        pending = ()
        if (recovery_test_after_guide_s is not None and trigger_recovery_at_s is None
                and sup.mode is Mode.GUIDE):
            trigger_recovery_at_s = obs.t_s + recovery_test_after_guide_s
        if trigger_recovery_at_s is not None and not triggered and obs.t_s >= trigger_recovery_at_s:
            triggered = True
            cmds = cmds + (OperatorCommand("recovery_test", recovery_test_duration_s),)
        actions = sup.step(obs, cmds)
        drivers.apply(actions.pod, actions.usv)
        for ev in actions.events:
            rec = {"t": ev.t_s, "kind": ev.kind, "reason": ev.reason, **ev.data}
            events.append(rec)
            if ev.kind == "mode":
                modes.append({"t": ev.t_s, "mode": ev.data["to"], "reason": ev.reason})
                if ev.data["to"] == Mode.HANDOFF.value and handoff_t is None:
                    handoff_t = ev.t_s
        min_dist = min(min_dist, world.distance_usv_target_m)
        if keep_history:
            hist["t"].append(obs.t_s)
            hist["pitch_deg"].append(math.degrees(world.pod_pitch_rad))
            hist["yaw_deg"].append(math.degrees(world.pod_yaw_rad))
            hist["hfov_deg"].append(math.degrees(world.pod_hfov_rad))
            hist["mode"].append(mode_index[sup.mode])
            hist["usv_xy"].append(tuple(float(v) for v in np.asarray(world.usv_position_m)[:2]))
        if sup.mode in TERMINAL_MODES:
            break
    outcome = "handoff" if sup.mode is Mode.DONE else "aborted" if sup.mode is Mode.ABORTED else "timeout"
    tgt = sup.target_estimate
    err = None
    if tgt is not None and tgt.valid:
        err = float(np.hypot(*(tgt.x[:2] - np.asarray(world.target_position_m)[:2])))
    return MissionResult(
        scenario=scenario.name, seed=seed, outcome=outcome, time_to_handoff_s=handoff_t, target_error_m=err,
        min_usv_target_distance_m=float(min_dist),
        modes=modes,
        recoveries=[{"t_start": r.t_start, "t_end": r.t_end, "kind": r.kind, "success": r.success}
                    for r in sup.recoveries],
        estimator={"target": {**_counters(sup.target.counters), "laser_ambiguous": sup.laser_ambiguous},
                   "usv": _counters(sup.usv.counters)},
        events=events, sim_time_s=world.t_s, history=hist if keep_history else {},
    )

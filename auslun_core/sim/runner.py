"""One simulated mission: the world, its drivers and the supervisor ticked faster than real
time; the outcome and the figures the campaign pools.

The loop is the same shell the server runs in real time: advance the world one frame,
observe through the drivers, step the supervisor, apply its actions.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from auslun_core.planning.rings import RingPlanner
from auslun_core.sim.drivers import sim_driver_set
from auslun_core.sim.scenario import Scenario
from auslun_core.sim.world import World, WorldParams
from auslun_core.supervision.run import counters, handoff_time, record_events
from auslun_core.supervision.supervisor import TERMINAL_MODES, Mode, OperatorCommand, Supervisor, SupervisorParams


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
    link: dict[str, Any] = field(default_factory=dict)  # a mission over MAVLink: wall time, detector figures

    def to_dict(self, with_events: bool = False) -> dict[str, Any]:
        d = {k: v for k, v in self.__dict__.items() if k not in ("events", "history")}
        if with_events:
            d["events"] = self.events
        return d


def supervisor_for(scenario: Scenario) -> Supervisor:
    """The supervisor of a scenario's mission: its plan, the dock region, the pod limits."""
    m = scenario.mission
    return Supervisor(RingPlanner("auto").plan(m), SupervisorParams(
        dock_xy_m=(float(scenario.dock_xy_m[0]), float(scenario.dock_xy_m[1])),
        dock_radius_m=float(scenario.dock_radius_m),
        hfov_min_rad=m.pod.zoom.hfov_min_rad, hfov_max_rad=m.pod.zoom.hfov_max_rad,
        aspect_ratio=m.pod.aspect_ratio, pod_rate_rad_s=m.pod.max_rate_rad_s,
        yaw_center_rad=m.search.yaw_center_rad, yaw_span_rad=min(m.search.yaw_span_rad, 2 * math.pi),
        in_view_time_s=m.search.in_view_time_s,
    ))


class SimulatedMission:
    """One mission in the simulated world, advanced one frame per :meth:`tick`: the shell the
    batch runner and the server's real-time runtime share.

    Args:
        scenario: the world to fly in.
        seed: seed of the world's random draws.
        frame_rate_hz: camera/supervisor rate.
        world_params: world model parameters.
        keep_history: record pod angles, mode and USV track per frame (for plots).
    """

    def __init__(self, scenario: Scenario, seed: int, *, frame_rate_hz: float = 10.0,
                 world_params: WorldParams | None = None, keep_history: bool = False) -> None:
        self.scenario = scenario
        self.seed = seed
        self.world = World(scenario, world_params or WorldParams(), np.random.default_rng(seed))
        self.drivers = sim_driver_set(self.world)
        self.supervisor = supervisor_for(scenario)
        self.plan = self.supervisor.plan
        self.dt_s = 1.0 / frame_rate_hz
        self.events: list[dict[str, Any]] = []
        self.modes: list[dict[str, Any]] = [{"t": 0.0, "mode": self.supervisor.mode.value, "reason": "initial"}]
        self.min_distance_m = math.inf
        self.handoff_t: float | None = None
        self.keep_history = keep_history
        self.history: dict[str, list[Any]] = {k: [] for k in ("t", "pitch_deg", "yaw_deg", "hfov_deg", "mode",
                                                              "usv_xy")}
        self._mode_index = {mode: i for i, mode in enumerate(Mode)}
        self._pending: list[OperatorCommand] = [OperatorCommand("start")]

    @property
    def t_s(self) -> float:
        return self.world.t_s

    @property
    def done(self) -> bool:
        return self.supervisor.mode in TERMINAL_MODES or self.world.t_s >= self.scenario.duration_s

    def command(self, cmd: OperatorCommand) -> None:
        """Queue an operator command for the next tick."""
        self._pending.append(cmd)

    def tick(self) -> list[dict[str, Any]]:
        """Advance one frame; returns the events of this tick."""
        world, sup = self.world, self.supervisor
        world.advance(self.dt_s)
        obs = self.drivers.observe()
        cmds = tuple(self._pending)
        self._pending.clear()
        actions = sup.step(obs, cmds)
        self.drivers.apply(actions.pod, actions.usv)
        new = record_events(actions.events, self.modes)
        if self.handoff_t is None:
            self.handoff_t = handoff_time(new)
        self.events.extend(new)
        self.min_distance_m = min(self.min_distance_m, world.distance_usv_target_m)
        if self.keep_history:
            h = self.history
            h["t"].append(obs.t_s)
            h["pitch_deg"].append(math.degrees(world.pod_pitch_rad))
            h["yaw_deg"].append(math.degrees(world.pod_yaw_rad))
            h["hfov_deg"].append(math.degrees(world.pod_hfov_rad))
            h["mode"].append(self._mode_index[sup.mode])
            h["usv_xy"].append(tuple(float(v) for v in np.asarray(world.usv_position_m)[:2]))
        return new

    @property
    def outcome(self) -> str:
        mode = self.supervisor.mode
        return "handoff" if mode is Mode.DONE else "aborted" if mode is Mode.ABORTED else "timeout"

    def target_error_m(self) -> float | None:
        tgt = self.supervisor.target_estimate
        if tgt is None or not tgt.valid:
            return None
        return float(np.hypot(*(tgt.x[:2] - np.asarray(self.world.target_position_m)[:2])))

    def result(self) -> MissionResult:
        sup = self.supervisor
        return MissionResult(
            scenario=self.scenario.name, seed=self.seed, outcome=self.outcome, time_to_handoff_s=self.handoff_t,
            target_error_m=self.target_error_m(), min_usv_target_distance_m=float(self.min_distance_m),
            modes=self.modes,
            recoveries=[asdict(r) for r in sup.recoveries],
            estimator={"target": {**counters(sup.target.counters), "laser_ambiguous": sup.laser_ambiguous},
                       "usv": counters(sup.usv.counters)},
            events=self.events, sim_time_s=self.world.t_s, history=self.history if self.keep_history else {},
        )

    def summary(self) -> dict[str, Any]:
        """The run summary the server stores (:meth:`result` as a dict, without events)."""
        return self.result().to_dict()

    def state(self) -> dict[str, Any]:
        """The live state (degrees at this edge) for the server's stream and the scene."""
        w, sup = self.world, self.supervisor
        snap = sup.snapshot()
        fb = w.pod_feedback
        tgt, usv = snap["target"], snap["usv"]
        dist = None
        if tgt is not None and usv is not None:
            dist = math.hypot(tgt["x_m"] - usv["x_m"], tgt["y_m"] - usv["y_m"])
        uav = np.asarray(w.uav_position_m)
        return {
            "t_s": w.t_s, "mode": snap["mode"], "plan_progress": snap["plan_progress"],
            "pod": {"pitch_deg": math.degrees(fb.pitch_rad), "yaw_deg": math.degrees(fb.yaw_rad),
                    "hfov_deg": math.degrees(fb.hfov_rad)},
            "uav": {"x_m": float(uav[0]), "y_m": float(uav[1]), "z_m": float(uav[2])},
            "target": tgt, "usv": usv, "usv_target_distance_m": dist, "navigation": snap["navigation"],
            "truth": {"target_xy_m": [float(v) for v in np.asarray(w.target_position_m)[:2]],
                      "usv_xy_m": [float(v) for v in np.asarray(w.usv_position_m)[:2]]},
        }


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
    sim = SimulatedMission(scenario, seed, frame_rate_hz=frame_rate_hz, world_params=world_params,
                           keep_history=keep_history)
    triggered = False
    while not sim.done:
        if (recovery_test_after_guide_s is not None and trigger_recovery_at_s is None
                and sim.supervisor.mode is Mode.GUIDE):
            trigger_recovery_at_s = sim.t_s + sim.dt_s + recovery_test_after_guide_s
        if trigger_recovery_at_s is not None and not triggered and sim.t_s + sim.dt_s >= trigger_recovery_at_s:
            triggered = True
            sim.command(OperatorCommand("recovery_test", recovery_test_duration_s))
        sim.tick()
    return sim.result()

"""One simulated mission: the simulator clock around the one mission run
(:class:`~auslun_core.supervision.run.MissionRun`), faster than real time; the outcome and the
figures the campaign pools.

The simulator supplies the drivers (over its world) and the clock (advance the world one
frame, then step the run on the drivers' observation); the run does the rest, exactly as on a
real link or in the server.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from auslun_core.planning.rings import RingPlanner
from auslun_core.sim.drivers import sim_driver_set
from auslun_core.sim.scenario import Scenario
from auslun_core.sim.world import World, WorldParams
from auslun_core.supervision.modes import Mode, OperatorCommand, OperatorKind
from auslun_core.supervision.run import MissionResult, MissionRun
from auslun_core.supervision.supervisor import Supervisor, SupervisorParams, tracker_params


def supervisor_for(scenario: Scenario) -> Supervisor:
    """The supervisor of a scenario's mission: its plan, the dock region, the pod limits, and
    the estimators of its vessel classes."""
    m = scenario.mission
    target, usv = tracker_params(m.vessels)
    return Supervisor(RingPlanner("auto").plan(m), SupervisorParams(
        dock_xy_m=(float(scenario.dock_xy_m[0]), float(scenario.dock_xy_m[1])),
        dock_radius_m=float(scenario.dock_radius_m),
        hfov_min_rad=m.pod.zoom.hfov_min_rad, hfov_max_rad=m.pod.zoom.hfov_max_rad,
        aspect_ratio=m.pod.aspect_ratio, pod_rate_rad_s=m.pod.max_rate_rad_s,
        yaw_center_rad=m.search.yaw_center_rad, yaw_span_rad=min(m.search.yaw_span_rad, 2 * math.pi),
        in_view_time_s=m.search.in_view_time_s, usv_cruise_speed_m_s=m.vessels.usv_cruise_speed_m_s,
    ), target_tracker=target, usv_tracker=usv)


class Simulator:
    """The simulator's clock around the one :class:`~auslun_core.supervision.run.MissionRun`:
    each :meth:`tick` advances the world one frame, then steps the run on the drivers'
    observation.  The batch runner and the server's real-time runtime share it.

    Args:
        scenario: the world to fly in.
        seed: seed of the world's random draws.
        frame_rate_hz: camera/supervisor rate.
        world_params: world model parameters.
        keep_history: record the true pod angles, mode and USV track per frame (for plots).
    """

    def __init__(self, scenario: Scenario, seed: int, *, frame_rate_hz: float = 10.0,
                 world_params: WorldParams | None = None, keep_history: bool = False) -> None:
        self.scenario = scenario
        self.seed = seed
        self.world = World(scenario, world_params or WorldParams(), np.random.default_rng(seed))
        self.run = MissionRun(sim_driver_set(self.world), supervisor_for(scenario), duration_s=scenario.duration_s,
                              t0_s=0.0, truth=self.world, scenario=scenario.name, seed=seed)
        self.dt_s = 1.0 / frame_rate_hz
        self.keep_history = keep_history
        self.history: dict[str, list[Any]] = {k: [] for k in ("t", "pitch_deg", "yaw_deg", "hfov_deg", "mode",
                                                              "usv_xy")}
        self._mode_index = {mode: i for i, mode in enumerate(Mode)}

    @property
    def t_s(self) -> float:
        return self.world.t_s

    @property
    def done(self) -> bool:
        return self.run.done

    @property
    def supervisor(self) -> Supervisor:
        return self.run.supervisor

    def command(self, cmd: OperatorCommand) -> None:
        """Queue an operator command for the next tick."""
        self.run.command(cmd)

    def tick(self) -> list[dict[str, Any]]:
        """Advance the world one frame and step the run on it; returns the events of this tick."""
        world = self.world
        world.advance(self.dt_s)
        new = self.run.step(self.run.drivers.observe())
        if self.keep_history:
            h = self.history
            h["t"].append(world.t_s)
            h["pitch_deg"].append(math.degrees(world.pod_pitch_rad))
            h["yaw_deg"].append(math.degrees(world.pod_yaw_rad))
            h["hfov_deg"].append(math.degrees(world.pod_hfov_rad))
            h["mode"].append(self._mode_index[self.run.supervisor.mode])
            h["usv_xy"].append(tuple(float(v) for v in np.asarray(world.usv_position_m)[:2]))
        return new

    def result(self) -> MissionResult:
        res = self.run.result()
        if self.keep_history:
            res.history = self.history
        return res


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
    sim = Simulator(scenario, seed, frame_rate_hz=frame_rate_hz, world_params=world_params,
                           keep_history=keep_history)
    triggered = False
    while not sim.done:
        if (recovery_test_after_guide_s is not None and trigger_recovery_at_s is None
                and sim.supervisor.mode is Mode.GUIDE):
            trigger_recovery_at_s = sim.t_s + sim.dt_s + recovery_test_after_guide_s
        if trigger_recovery_at_s is not None and not triggered and sim.t_s + sim.dt_s >= trigger_recovery_at_s:
            triggered = True
            sim.command(OperatorCommand(OperatorKind.RECOVERY_TEST, recovery_test_duration_s))
        sim.tick()
    return sim.result()

"""A mission flown through any driver set whose clock is not ours (MAVLink): the supervisor is
stepped once per new camera frame the drivers report.

The in-process simulator advances its world and then observes (:class:`~auslun_core.sim.runner.SimulatedMission`);
here the vehicle keeps its own time and :meth:`LinkMission.poll` only acts when the detector's
frame time has moved on (it looks at the frame time before observing, because an observation
consumes the laser and datalink reports that arrived since the last one: polled between frames
they would be lost).  Both are driven by the same supervisor, and both give the same live
state (degrees at this edge) for the server's stream and the scene, except that a real link has
no ground truth.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict
from typing import Any

import numpy as np

from auslun_core.drivers.base import DriverSet
from auslun_core.observation import Event, Observation
from auslun_core.supervision.supervisor import TERMINAL_MODES, Mode, OperatorCommand, Supervisor


def counters(c: dict[str, int]) -> dict[str, Any]:
    """A tracker's frame counters as the run summary reports them (fused updates by kind, rejections)."""
    fused = ("accepted", "bearing_only", "range_only")
    accepted = sum(c.get(k, 0) for k in fused)
    rejected = {k: v for k, v in c.items() if k not in (*fused, "frames") and v}
    return {"accepted": accepted, "bearing_range": c.get("accepted", 0), "bearing_only": c.get("bearing_only", 0),
            "range_only": c.get("range_only", 0), "rejected": rejected}


def record_events(events: Sequence[Event], modes: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One tick's events as the run's records (``t``, ``kind``, ``reason`` and the event's data);
    mode changes are also appended to ``modes`` (``t``, ``mode``, ``reason``)."""
    out = []
    for ev in events:
        out.append({"t": ev.t_s, "kind": ev.kind, "reason": ev.reason, **ev.data})
        if ev.kind == "mode":
            modes.append({"t": ev.t_s, "mode": ev.data["to"], "reason": ev.reason})
    return out


def handoff_time(records: Sequence[dict[str, Any]]) -> float | None:
    """The time of the first change to HANDOFF among event records, None if there is none."""
    return next((float(r["t"]) for r in records if r["kind"] == "mode" and r.get("to") == Mode.HANDOFF.value), None)


class LinkMission:
    """One mission over ``drivers`` with ``supervisor`` (see the module docstring).

    Args:
        drivers: the link's drivers (their time stamps are the vehicle's clock, s).
        supervisor: a fresh supervisor for the mission (its plan is the mission's plan).
        duration_s: mission time limit, counted from the first frame seen (s).
    """

    def __init__(self, drivers: DriverSet, supervisor: Supervisor, *, duration_s: float = math.inf) -> None:
        if not duration_s > 0:
            raise ValueError(f"duration_s: must be > 0, got {duration_s!r}")
        self.drivers = drivers
        self.supervisor = supervisor
        self.plan = supervisor.plan
        self.duration_s = duration_s
        self.events: list[dict[str, Any]] = []
        self.modes: list[dict[str, Any]] = [{"t": 0.0, "mode": supervisor.mode.value, "reason": "initial"}]
        self.handoff_t: float | None = None
        self.frames = 0
        self.t0_s: float | None = None  # vehicle time of the first frame
        self._last_t = -math.inf
        self._obs: Observation | None = None
        self._pending: list[OperatorCommand] = [OperatorCommand("start")]
        self._timed_out = False

    @property
    def t_s(self) -> float:
        """Time of the latest frame on the vehicle's clock, as in the events (0 before it)."""
        return 0.0 if self._obs is None else float(self._obs.t_s)

    @property
    def done(self) -> bool:
        return self.supervisor.mode in TERMINAL_MODES or self._timed_out

    def command(self, cmd: OperatorCommand) -> None:
        """Queue an operator command for the next frame."""
        self._pending.append(cmd)

    def poll(self) -> list[dict[str, Any]] | None:
        """Observe; if a new frame arrived, step the supervisor, send its commands and return
        this frame's events (possibly none); None when there was no new frame."""
        t_frame, _ = self.drivers.detector.detections()  # peek: observing consumes the laser and datalink
        if t_frame <= self._last_t:
            return None
        obs = self.drivers.observe()
        if obs.t_s <= self._last_t:  # pragma: no cover - the frame cannot go back between the two calls
            return None
        self._last_t = obs.t_s
        if self.t0_s is None:
            self.t0_s = obs.t_s
        self._obs = obs
        self.frames += 1
        cmds = tuple(self._pending)
        self._pending.clear()
        actions = self.supervisor.step(obs, cmds)
        self.drivers.apply(actions.pod, actions.usv)
        new = record_events(actions.events, self.modes)
        if self.handoff_t is None:
            self.handoff_t = handoff_time(new)
        self.events.extend(new)
        if obs.t_s - self.t0_s >= self.duration_s and self.supervisor.mode not in TERMINAL_MODES:
            self._timed_out = True
        return new

    @property
    def outcome(self) -> str:
        mode = self.supervisor.mode
        return "handoff" if mode is Mode.DONE else "aborted" if mode is Mode.ABORTED else "timeout"

    def summary(self) -> dict[str, Any]:
        """The run summary the server stores; the keys of
        :meth:`auslun_core.sim.runner.MissionResult.to_dict` where a real link can fill them
        (no truth: ``target_error_m`` and ``min_usv_target_distance_m`` are None)."""
        sup = self.supervisor
        return {"scenario": None, "seed": None, "outcome": self.outcome, "time_to_handoff_s": self.handoff_t,
                "target_error_m": None, "min_usv_target_distance_m": None, "modes": self.modes,
                "recoveries": [asdict(r) for r in sup.recoveries],
                "estimator": {"target": counters(sup.target.counters), "usv": counters(sup.usv.counters)},
                "sim_time_s": self.t_s, "frames": self.frames}

    def state(self) -> dict[str, Any]:
        """The live state (degrees at this edge): what the drivers report and the supervisor
        estimates; ``truth`` is None (a real link has none)."""
        snap = self.supervisor.snapshot()
        tgt, usv = snap["target"], snap["usv"]
        dist = None
        if tgt is not None and usv is not None:
            dist = math.hypot(tgt["x_m"] - usv["x_m"], tgt["y_m"] - usv["y_m"])
        obs = self._obs
        pod = uav = None
        if obs is not None:
            fb = obs.pod
            pod = {"pitch_deg": math.degrees(fb.pitch_rad), "yaw_deg": math.degrees(fb.yaw_rad),
                   "hfov_deg": math.degrees(fb.hfov_rad)}
            p = np.asarray(obs.uav_position_m, dtype=float)
            uav = {"x_m": float(p[0]), "y_m": float(p[1]), "z_m": float(p[2])}
        return {"t_s": self.t_s, "mode": snap["mode"], "plan_progress": snap["plan_progress"], "pod": pod,
                "uav": uav, "target": tgt, "usv": usv, "usv_target_distance_m": dist,
                "navigation": snap["navigation"], "truth": None,
                "link": {"ok": None if obs is None else bool(obs.link_ok), "frames": self.frames}}


__all__ = ["LinkMission", "counters", "handoff_time", "record_events"]

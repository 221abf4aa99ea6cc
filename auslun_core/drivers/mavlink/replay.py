"""Replay of a recorded MAVLink run: the GCS side (the MAVLink drivers, the estimators and the
supervisor) re-run offline on the packets of the run's ``.tlog`` (:mod:`~auslun_core.drivers.mavlink.tlog`),
with no socket and no thread, so that a field run can be studied and a fix tested on it.

What the replay needs besides the tlog is the run's manifest (:class:`RunManifest`, the JSON the
server writes beside the tlog as ``DATA/runs/<run id>.json``): the scenario spec the run was
built from (its mission, with the supervisor's parameters, the dock and the time limit), the
seed, the wall time the run started at, the GCS's MAVLink address, the zoom lens, where the
detections came from, what the pod's zoom had learnt of the camera before the run, and the
operator's commands with the step that took each.  Decision: a separate JSON rather than
non-standard packets at the start of the tlog, since the tlog then stays what every tool
expects, and the manifest holds things no MAVLink message carries (a mission, operator commands).

How it reproduces the run
=========================
* The clock.  The GCS's decisions on wall time (heartbeat time-outs, re-sends, the pod's chi
  flags against its last command, the zoom's rounds) read :meth:`MavlinkLink.now`, which here
  is the time stamp of the record being replayed; the vehicle clock comes from the messages, as
  on the live link.  The link's service round (what its receive thread runs between bursts of
  packets) runs before each received packet with a later stamp than the last round's.
* The steps.  The supervisor steps where the live one did: at each step record of the tlog (the
  GCS wrote one every time its run loop observed a new frame), after the packets received before
  it.  A tlog without step records (``RunManifest.step_records`` false) is polled as the
  server's run loop polls (:data:`POLL_PERIOD_S`), which is only near the live run: a packet
  replayed into another observation than it went into live (a laser return, a datalink range)
  can take the run another way.
* Detections.  Onboard detections (DEBUG_FLOAT_ARRAY ``auslun_det`` from the camera) are decoded
  again from the tlog by the same driver.  On a video link the template detector's output is not
  in the link: it is taken from the step records (:class:`RecordedDetections`); the video itself
  (``DATA/runs/<run id>.ts``) is for people to look at, not re-detected.
* What the GCS sent goes nowhere (:meth:`ReplayLink.send` drops it): the vehicle's answers are
  in the tlog, as the vehicle gave them to the live commands.  The operator's commands are queued
  again before the first step at or after the time of the step that took them.

Limits: the replay is open loop: the vehicle in the tlog moved the pod and the USV as the live
commands asked, so a change that makes the GCS command otherwise is studied on what the camera
saw then, which holds only until the pod would have looked elsewhere.  The replay starts its
drivers afresh on the tlog's prelude (the last seconds of traffic before the run,
:data:`~auslun_core.drivers.mavlink.tlog.PRELUDE_S`); the camera's zoom answers known before the
run are restored from the manifest, the zoom's learnt RANGE map is not; the operator taking the
gimbal back (an action on the pod, not on the run) is not replayed; a run the server did not
finish (a crash) has the operator's commands of its manifest's last writing.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from auslun_core.drivers.mavlink.driverset import mavlink_driver_set
from auslun_core.drivers.mavlink.link import LinkParams, MavlinkLink
from auslun_core.drivers.mavlink.pod import MavlinkPod
from auslun_core.drivers.mavlink.tlog import LINK_LOCAL, LINK_SENT, is_step_message, step_of
from auslun_core.lens import named_lens
from auslun_core.observation import Detection
from auslun_core.sim.runner import supervisor_for
from auslun_core.sim.scenario import scenario_from_dict
from auslun_core.supervision.modes import OperatorCommand
from auslun_core.supervision.run import MissionResult, MissionRun, TrackState

log = logging.getLogger(__name__)

RUN_MANIFEST_FORMAT = "auslun-run/1"
#: without step records: the run is polled when this much wall time has passed since the last
#: poll, as the server's run loop polls a MAVLink run (``gcs_server.runtime.MAVLINK_POLL_S``)
POLL_PERIOD_S = 0.005
DETECTION_SOURCES = ("onboard", "video")


# ------------------------------------------------------------------------------------ run manifest
def command_to_dict(cmd: OperatorCommand) -> dict[str, Any]:
    """An operator command as JSON (SI units, radians, as the core has it)."""
    d: dict[str, Any] = {"kind": cmd.kind.value}
    for name in ("duration_s", "identity", "line_of_sight", "radius_rad", "pitch_rate_rad_s", "yaw_rate_rad_s",
                 "hfov_rate_rad_s", "pitch_rad", "yaw_rad", "hfov_rad", "reason"):
        v = getattr(cmd, name)
        d[name] = list(v) if isinstance(v, tuple) else v
    return d


def command_from_dict(d: Mapping[str, Any]) -> OperatorCommand:
    """The operator command of :func:`command_to_dict` (ValueError naming the field)."""
    if not isinstance(d, Mapping):
        raise ValueError("expected a JSON object")
    kw = dict(d)
    los = kw.get("line_of_sight")
    if los is not None:
        kw["line_of_sight"] = tuple(float(x) for x in los)
    try:
        return OperatorCommand(**kw)
    except TypeError as exc:
        raise ValueError(str(exc)) from exc


@dataclass(frozen=True)
class RunManifest:
    """What a replay of a run needs besides its tlog (module docstring); JSON with :meth:`to_dict`.

    Attributes:
        run_id: the run's id.
        scenario: the scenario spec the run was built from (with ``mission`` and ``target``),
            as :func:`~auslun_core.sim.scenario.scenario_from_dict` takes it.
        seed: the run's seed (its scenario's draws).
        started_unix_s: the wall time (s since 1970, the tlog's clock) the run started at.
        gcs_id: the GCS's (sysid, compid) on the link.
        lens: the server's zoom lens (``pod`` or a shipped record), where the mission names none.
        detections: ``onboard`` (the camera's, in the tlog) or ``video`` (the GCS's template
            detector, in the step records).
        step_records: the tlog has a step record per step.
        zoom: the zoom types the camera had accepted and refused before the run.
        commands: the operator's commands: (time of the step that took it, command).
        recorded: the live run's ``modes`` and ``outcome``, once it ended (None before).
    """

    run_id: str
    scenario: dict[str, Any]
    seed: int
    started_unix_s: float
    gcs_id: tuple[int, int]
    lens: str = "pod"
    detections: str = "onboard"
    step_records: bool = True
    zoom: dict[str, list[int]] = field(default_factory=lambda: {"accepted": [], "refused": []})
    commands: tuple[tuple[float, OperatorCommand], ...] = ()
    recorded: dict[str, Any] | None = None

    def to_dict(self) -> dict[str, Any]:
        return {"format": RUN_MANIFEST_FORMAT, "run_id": self.run_id, "scenario": self.scenario, "seed": self.seed,
                "started_unix_s": self.started_unix_s, "gcs_id": list(self.gcs_id), "lens": self.lens,
                "detections": self.detections, "step_records": self.step_records,
                "zoom": {k: list(v) for k, v in self.zoom.items()},
                "commands": [{"t_s": t, "command": command_to_dict(c)} for t, c in self.commands],
                "recorded": self.recorded}

    @classmethod
    def from_dict(cls, d: Any) -> RunManifest:
        """Raises:
            ValueError: a missing or bad field (the message names it)."""
        if not isinstance(d, Mapping):
            raise ValueError("run manifest: expected a JSON object")
        if d.get("format") != RUN_MANIFEST_FORMAT:
            raise ValueError(f"format: expected {RUN_MANIFEST_FORMAT!r}, got {d.get('format')!r}")
        for name, kind in (("run_id", str), ("scenario", Mapping), ("seed", int), ("started_unix_s", (int, float)),
                           ("lens", str), ("detections", str)):
            if not isinstance(d.get(name), kind) or isinstance(d.get(name), bool):
                raise ValueError(f"{name}: missing or of the wrong type")
        if not math.isfinite(float(d["started_unix_s"])):
            raise ValueError("started_unix_s: must be finite")
        if d["detections"] not in DETECTION_SOURCES:
            raise ValueError(f"detections: must be one of {', '.join(DETECTION_SOURCES)}, got {d['detections']!r}")
        gid = d.get("gcs_id")
        if not (isinstance(gid, list) and len(gid) == 2 and all(isinstance(x, int) and 1 <= x <= 255 for x in gid)):
            raise ValueError(f"gcs_id: expected [sysid, compid], each 1-255, got {gid!r}")
        zoom = d.get("zoom") or {}
        if not (isinstance(zoom, Mapping) and all(isinstance(zoom.get(k, []), list) for k in ("accepted", "refused"))):
            raise ValueError("zoom: expected {accepted: [...], refused: [...]}")
        commands = []
        for i, c in enumerate(d.get("commands") or []):
            try:
                commands.append((float(c["t_s"]), command_from_dict(c["command"])))
            except (KeyError, TypeError, ValueError) as exc:
                raise ValueError(f"commands[{i}]: {exc}") from exc
        recorded = d.get("recorded")
        if recorded is not None and not (isinstance(recorded, Mapping) and isinstance(recorded.get("modes"), list)):
            raise ValueError("recorded: expected {modes: [...], outcome: ...}")
        return cls(run_id=d["run_id"], scenario=dict(d["scenario"]), seed=int(d["seed"]),
                   started_unix_s=float(d["started_unix_s"]), gcs_id=(int(gid[0]), int(gid[1])), lens=d["lens"],
                   detections=d["detections"], step_records=bool(d.get("step_records", True)),
                   zoom={"accepted": [int(x) for x in zoom.get("accepted", [])],
                         "refused": [int(x) for x in zoom.get("refused", [])]},
                   commands=tuple(sorted(commands, key=lambda tc: tc[0])),
                   recorded=None if recorded is None else dict(recorded))


# ------------------------------------------------------------------------------------ the link
class ReplayLink(MavlinkLink):
    """A :class:`MavlinkLink` over a ``.tlog`` file: no socket, no thread; :meth:`feed` gives it
    the packets and their time stamps, which are also its :meth:`now`.  What the drivers send is
    counted and dropped."""

    #: the receive loop's longest wait for a packet (s): its service round runs at least this often
    SERVICE_PERIOD_S = 0.05
    #: a silence longer than this many periods runs one round, not one per period
    MAX_SILENT_ROUNDS = 200

    def __init__(self, path: Path | str, params: LinkParams | None = None) -> None:
        self._now = -math.inf
        self._round_t = -math.inf
        self.dropped_sends = 0
        super().__init__(str(path), params)  # pymavlink opens the file as its log reader

    def now(self) -> float:
        return self._now

    def send(self, fn: Callable[[Any], None]) -> None:
        self.dropped_sends += 1

    def records(self) -> Iterator[tuple[float, int, Any]]:
        """The tlog's records in order: (time stamp s, link id, message), BAD_DATA skipped."""
        while True:
            msg = self._conn.recv_match()
            if msg is None:
                return
            if msg.get_type() != "BAD_DATA":
                yield float(msg._timestamp), int(getattr(msg, "_link", 0)), msg

    @property
    def percent(self) -> float:
        """How far through the file the reader is (0-100)."""
        return float(getattr(self._conn, "percent", 0.0))

    def feed(self, t_s: float, msg: Any, *, service: bool = True) -> None:
        """Dispatch ``msg`` received at wall time ``t_s`` (after a service round when ``service``
        and the clock has moved on since the last one, or :data:`SERVICE_PERIOD_S` passed)."""
        self.advance(t_s, service=service)
        self._dispatch(msg)

    def advance(self, t_s: float, *, service: bool = True) -> None:
        """Move the clock to ``t_s`` (never back) and run the service rounds that fall due."""
        self._now = max(self._now, t_s)
        if not service:
            return
        if self._round_t == -math.inf or self._now - self._round_t > self.MAX_SILENT_ROUNDS * self.SERVICE_PERIOD_S:
            self._round_t = self._now - self.SERVICE_PERIOD_S  # the first packet, or a long silence: no backlog
        while self._now - self._round_t >= self.SERVICE_PERIOD_S:  # a silent link: the loop's time-outs
            self._round_t += self.SERVICE_PERIOD_S
            self._service_round(min(self._round_t, self._now))
        if self._now > self._round_t:
            self._round_t = self._now
            self._service_round(self._now)

    def _service_round(self, now: float) -> None:
        saved, self._now = self._now, now
        try:
            for svc in self._services:
                try:
                    svc(now)
                except Exception:  # as the live loop: a service must not stop the link
                    log.exception("mavlink service failed in the replay")
        finally:
            self._now = saved

    def _run(self) -> None:
        return  # no receive thread: the replay feeds the packets


class RecordedDetections:
    """The detector driver of a video run's replay: the GCS's own detections of each frame it
    stepped on, from the tlog's step records (DEBUG_FLOAT_ARRAY ``auslun_stp``)."""

    def __init__(self, link: MavlinkLink) -> None:
        self._link = link
        self._frame: tuple[float, tuple[Detection, ...]] | None = None
        self.frames = 0
        self.rejected = 0
        link.add_handler(self._on_msg)

    def detections(self) -> tuple[float, tuple[Detection, ...]]:
        return self._frame if self._frame is not None else (0.0, ())

    def _on_msg(self, msg: Any) -> None:
        if not is_step_message(msg, self._link.sysid):
            return
        try:
            self._frame = step_of(msg)
        except ValueError as exc:
            self.rejected += 1
            log.debug("step record dropped: %s", exc)
            return
        self.frames += 1


# ------------------------------------------------------------------------------------ the replay
@dataclass
class ReplayResult:
    """What a replay produced: the run's result (``modes``, ``outcome``, estimator counters, as
    ``auslun simulate`` gives them), the last estimates, and what it read.

    Attributes:
        result: the replayed run's record.
        estimates: the last target and USV estimates (L, m), None where there is none.
        frames: steps taken.
        records: the tlog's records by kind (``received``, ``sent``, ``local``).
        step_records: step records met after the run's start.
        step_mismatches: step records at which the drivers did not have that frame (onboard
            detections: the recorded frame time and the one decoded again differ).
        tlog_span_s: wall time from the tlog's first record to its last read.
        started: the run's start was in the tlog.
        ended: the replayed run ended (DONE, ABORTED or its time limit) before the tlog did; if
            not, its ``outcome`` says ``timeout`` only because the record stops there.
    """

    result: MissionResult
    estimates: dict[str, dict[str, Any] | None]
    frames: int
    records: dict[str, int]
    step_records: int
    step_mismatches: int
    tlog_span_s: float
    started: bool
    ended: bool

    def to_dict(self) -> dict[str, Any]:
        d = self.result.to_dict(with_events=False)
        d.update(frames=self.frames, estimates=self.estimates,
                 replay={"records": self.records, "step_records": self.step_records,
                         "step_mismatches": self.step_mismatches, "tlog_span_s": self.tlog_span_s,
                         "ended": self.ended})
        return d


def timeline_differences(replayed: list[Mapping[str, Any]],
                         recorded: list[Mapping[str, Any]]) -> dict[str, Any]:
    """How a replayed mode timeline compares with the recorded one (each a list of ``{t, mode,
    reason}``, the initial entry of either left out): ``same_modes`` (the same modes in the same
    order), and where they are, each change's time difference (replayed minus recorded, s) and the
    largest one in magnitude."""
    a = [m for m in replayed if m.get("reason") != "initial"]
    b = [m for m in recorded if m.get("reason") != "initial"]
    same = [m["mode"] for m in a] == [m["mode"] for m in b]
    dts = [float(x["t"]) - float(y["t"]) for x, y in zip(a, b, strict=False)] if same else []
    return {"same_modes": same, "dt_s": dts, "max_abs_dt_s": max((abs(d) for d in dts), default=0.0) if same
            else None}


def _estimate(ts: TrackState | None) -> dict[str, Any] | None:
    if ts is None:
        return None
    return {"x_m": ts.position_m[0], "y_m": ts.position_m[1], "z_m": ts.position_m[2],
            "sigma_xy_m": ts.sigma_xy_m, "vx_m_s": ts.velocity_m_s[0], "vy_m_s": ts.velocity_m_s[1],
            "measured_t_s": ts.measured_t_s}


#: the drivers that ask the vehicle for message rates and say so when it does not answer
_REQUESTING_LOGGERS = ("auslun_core.drivers.mavlink.sensors", "auslun_core.drivers.mavlink.pod")


class _NoUnansweredRequests(logging.Filter):
    """Drops the drivers' notes on their rate requests left unanswered or refused: in a replay
    the requests go nowhere (the vehicle's answers to the live ones came before the tlog, or are
    matched to the live requests), so such a note would say nothing of the vehicle."""

    def filter(self, record: logging.LogRecord) -> bool:
        msg = str(record.msg)
        return not (msg.startswith("the autopilot did not take") or "refused the interval" in msg)


def replay_run(tlog: Path | str, manifest: RunManifest, *,
               progress: Callable[[float], None] | None = None) -> ReplayResult:
    """Re-run the GCS side of ``manifest``'s run on ``tlog`` (module docstring).

    ``progress(percent)`` is called now and then with how far through the file it is.

    Raises:
        ValueError: a file with no MAVLink record, or a manifest whose scenario does not load.
        OSError: the file cannot be read.
    """
    if not Path(tlog).is_file():  # pymavlink would take any other name for a serial port
        raise OSError(f"{tlog}: no such file")
    scen = scenario_from_dict(dict(manifest.scenario), np.random.default_rng([manifest.seed, 1]))
    lens = named_lens(manifest.lens)
    link = ReplayLink(tlog, LinkParams(sysid=manifest.gcs_id[0], compid=manifest.gcs_id[1]))
    quiet = [(name, _NoUnansweredRequests()) for name in _REQUESTING_LOGGERS]
    for name, flt in quiet:
        logging.getLogger(name).addFilter(flt)
    try:
        detector = RecordedDetections(link) if manifest.detections == "video" else None
        drivers = mavlink_driver_set(link, detector, lens=lens)
        pod = drivers.pod
        if isinstance(pod, MavlinkPod):
            pod.zoom.assume_answers(manifest.zoom.get("accepted", []), manifest.zoom.get("refused", []))
            pod.use_lens(scen.mission.pod.lens if scen.mission.pod.lens is not None else lens)
        run: MissionRun | None = None
        pending = list(manifest.commands)
        counts = {"received": 0, "sent": 0, "local": 0}
        marks = mismatches = 0
        first_t: float | None = None
        last_t = 0.0
        last_poll = -math.inf

        def new_run() -> MissionRun:
            return MissionRun(drivers, supervisor_for(scen), duration_s=scen.duration_s, real_link=True,
                              scenario=scen.name, seed=manifest.seed)

        def step(t_mark: float | None) -> None:
            nonlocal mismatches
            assert run is not None
            t_frame, _ = drivers.detector.detections()
            while pending and pending[0][0] <= t_frame + 1e-9:
                run.command(pending.pop(0)[1])
            frames = run.frames
            run.poll()
            if t_mark is not None and (run.frames == frames or abs(run.t_s - t_mark) > 1e-6):
                mismatches += 1
                log.debug("step record of frame %.6f s: the drivers had the frame of %.6f s (%s)", t_mark, t_frame,
                          "stepped" if run.frames > frames else "not stepped")

        for n, (t, link_id, msg) in enumerate(link.records()):
            if run is not None and run.done:
                break
            if first_t is None:
                first_t = t
            last_t = t
            if progress is not None and n % 2000 == 0:
                progress(link.percent)
            if run is None and t >= manifest.started_unix_s:
                run = new_run()
            if link_id == LINK_SENT:
                counts["sent"] += 1
                continue
            if link_id == LINK_LOCAL:
                counts["local"] += 1
                if is_step_message(msg, link.sysid):
                    link.feed(t, msg, service=False)
                    if run is not None:
                        marks += 1
                        if manifest.step_records:
                            step(msg.time_usec / 1e6)
                continue
            counts["received"] += 1
            if run is not None and not manifest.step_records and t - last_poll >= POLL_PERIOD_S:
                link.advance(t)  # the run loop's poll, before this packet came
                last_poll = t
                step(None)
                if run.done:
                    break
            link.feed(t, msg)
        else:
            if run is not None and not manifest.step_records and not run.done:
                step(None)  # the last poll, after the last packet
        if progress is not None:
            progress(100.0)
        if first_t is None:
            raise ValueError(f"{tlog}: no MAVLink record in it (not a .tlog?)")
        if run is None:  # the tlog ends before the run started: nothing stepped
            run = new_run()
        state = run.state()
        return ReplayResult(result=run.result(), estimates={"target": _estimate(state.target),
                                                            "usv": _estimate(state.usv)},
                            frames=run.frames, records=counts, step_records=marks, step_mismatches=mismatches,
                            tlog_span_s=last_t - first_t, started=run.frames > 0, ended=run.done)
    finally:
        link.close()
        for name, flt in quiet:
            logging.getLogger(name).removeFilter(flt)


__all__ = ["DETECTION_SOURCES", "RUN_MANIFEST_FORMAT", "RecordedDetections", "ReplayLink", "ReplayResult",
           "RunManifest", "command_from_dict", "command_to_dict", "replay_run", "timeline_differences"]

"""The mission runner of the server: one active run at a time, against the selected link,
persisted as it goes, and published as live state.

The server drives the one :class:`~auslun_core.supervision.run.MissionRun`; only the drivers
and the clock differ by link:

* ``--link sim``: the simulator clock (:class:`~auslun_core.sim.runner.Simulator`:
  advance the world one frame, step the run), paced in real time times the speed factor.
* ``--link mavlink``: the drivers of the server's :class:`~gcs_server.vehicle.VehicleLink` and
  their frame clock (:meth:`~auslun_core.supervision.run.MissionRun.poll`): the vehicle keeps its
  own time, and the run steps on each new camera frame (polled every ``MAVLINK_POLL_S`` while
  none has come).  The world is the vehicle's:
  of a run's scenario only ``usv.dock`` (where the USV is searched for) and ``duration_s`` apply.
  With a video stream, the run's mission must have its target and USV templates (409 otherwise);
  they are loaded into the detector at the start.

Each operator command accepted is also an event of the run, of kind ``command``, with its
``action``, the caller's ``role`` and ``client`` address (:meth:`Runtime.command_event`, the one
place they are recorded).

The core decides; this shell only paces the steps, queues operator commands, writes events
as they happen, telemetry once per mission second and the compact state for the replay
(``RECORD_RATE_HZ`` per mission second, at most ``RECORD_MAX_STATES`` per run: past that the
record is thinned to half and recorded at half the rate), and keeps the latest state for the
stream: a :class:`~gcs_server.schemas.StateMessage` (degrees) made from the run's
:class:`~auslun_core.supervision.run.RunState` (SI units), kept as its JSON-ready dict.
A MAVLink run also keeps its files in ``DATA/runs/`` (:mod:`gcs_server.records`): the link's
.tlog, the manifest ``auslun replay`` needs, and the video where it is received.
Nothing here blocks the event loop for longer than one tick.

When a write of the run's record fails (a full disk: :class:`~gcs_server.store.StorageHealth`),
the run is aborted with a ``storage`` event saying why, as an operator's abort would: a run whose
record cannot be kept cannot be replayed or audited, and an operator who learns it from the
stream and ``/api/health`` decides what comes next (decision; the issue leaves continuing or
stopping open, and stopping is the state the supervisor knows how to leave the vehicles in).
"""

from __future__ import annotations

import asyncio
import logging
import math
import sqlite3
import time
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from auslun_core.drivers.mavlink.replay import RunManifest
from auslun_core.mission import Mission
from auslun_core.observation import Identity
from auslun_core.sim.runner import Simulator, supervisor_for
from auslun_core.sim.scenario import scenario_from_dict
from auslun_core.supervision.modes import (
    RESUMABLE_MODES,
    TARGET_DESIGNATION_MODES,
    USV_DESIGNATION_MODES,
    Mode,
    OperatorCommand,
    OperatorKind,
)
from auslun_core.supervision.run import VIDEO_DESIGNATION_TOL_S, FrameUnknown, MissionRun
from gcs_server.access import current_actor
from gcs_server.records import run_files, write_manifest
from gcs_server.schemas import StateMessage
from gcs_server.settings import Settings
from gcs_server.store import BackgroundWriter, Store
from gcs_server.vehicle import VehicleLink

log = logging.getLogger(__name__)

MAVLINK_POLL_S = 0.005  # wall time between polls of the MAVLink drivers while no new frame has come
RECORD_RATE_HZ = 4.0  # recorded states per mission second, for the replay
#: manual pod commands from one client less than this apart (s) are one action: one ``command`` event
POD_STREAM_GAP_S = 2.0
RECORD_MAX_STATES = 20_000  # a run's record is thinned to half (and its rate halved) when it reaches this
#: the keys of the state message a replay needs (the rest is the stream's: wall time, recent events...)
RECORD_KEYS = ("t_s", "mode", "plan_progress", "scan", "pod", "uav", "uav_attitude", "target", "usv",
               "usv_target_distance_m", "navigation", "truth", "link")


class RunConflict(Exception):
    """A second start, or a command that does not fit the run's state (HTTP 409)."""


class NoSuchRun(Exception):
    """Unknown run id (HTTP 404)."""


def idle_state() -> dict[str, Any]:
    """The state message while no run is active."""
    return StateMessage.idle(time.time()).model_dump()


class _Active:
    """The active run and its clock: ``advance()`` steps it once if it can (its events, or None
    when the link has no new frame yet); ``paced``: the server paces it in real time (the
    simulator), else the vehicle does."""

    def __init__(self, run: MissionRun, advance: Callable[[], list[dict[str, Any]] | None], paced: bool) -> None:
        self.run, self.advance, self.paced = run, advance, paced


class Runtime:
    """Owns the active run.

    Args:
        store: persistence.
        settings: link, speed.
        on_state: called with each new state (for the scene); must be quick.
        vehicle: the MAVLink vehicle link (needed with ``settings.link == "mavlink"``).
    """

    def __init__(self, store: Store, settings: Settings, on_state: Callable[[dict[str, Any]], None] | None = None,
                 vehicle: VehicleLink | None = None):
        self.store = store
        self.settings = settings
        self.on_state = on_state
        self.vehicle = vehicle
        self.active_run: _Active | None = None
        self.run_id: str | None = None
        self.simulator: Simulator | None = None  # the active (or last) run's simulator; None on MAVLink
        self.state: dict[str, Any] = idle_state()
        self._task: asyncio.Task[None] | None = None
        self._starting = False  # a start is building its run (in a worker thread)
        self._unsaved_ends: dict[str, tuple[str, str | None, dict[str, Any]]] = {}  # runs whose end the store refused
        self._recent: list[dict[str, Any]] = []
        self.plan_doc: dict[str, Any] | None = None
        self.mission_doc: dict[str, Any] | None = None
        self.writer = BackgroundWriter()
        #: the template detector's templates of the active run on a video link (the mission's,
        #: an identity's replaced by the operator's crop on a designation); empty otherwise
        self.run_templates: dict[Identity, list[NDArray[np.uint8]]] = {}
        #: the manifest of the active (or last) MAVLink run, for its replay (gcs_server.records)
        self.run_manifest: RunManifest | None = None
        self._pod_stream: tuple[str | None, float] | None = None  # (client, wall time) of the last pod command

    @property
    def active(self) -> bool:
        return self._task is not None and not self._task.done()

    async def start(self, mission_id: str, mission_body: dict[str, Any], seed: int,
                    scenario: dict[str, Any] | None) -> str:
        """Start a run; its id.  The run (the simulator, or the MAVLink run on the vehicle's
        drivers) is built in a worker thread: it plans the mission, tens of milliseconds that
        would otherwise stall the state stream of every viewer at each start (``bench soak``);
        the store's work too (its lock may be held by the writer through a WAL checkpoint).

        Raises:
            RunConflict: a run is active or starting, or the vehicle is not ready.
            MissionError: a bad scenario (names the field).
        """
        if self.active or self._starting:
            raise RunConflict(f"a run is already {'active: ' + str(self.run_id) if self.active else 'starting'}")
        self._starting = True
        self._store_unsaved_ends()
        try:
            return await self._start(mission_id, mission_body, seed, scenario)
        finally:
            self._starting = False

    async def _start(self, mission_id: str, mission_body: dict[str, Any], seed: int,
                     scenario: dict[str, Any] | None) -> str:
        spec = dict(scenario or {})
        spec["mission"] = mission_body
        spec.setdefault("target", "random")
        scen = scenario_from_dict(spec, np.random.default_rng([seed, 1]))
        mission_doc = Mission.from_dict(mission_body).to_dict()  # validated again: nothing malformed reaches the core
        sim: Simulator | None = None
        self.run_templates = {}
        if self.settings.link == "mavlink":
            if self.vehicle is None:
                raise RunConflict("the server has no vehicle link")
            missing = self.vehicle.missing()
            if missing:
                raise RunConflict(f"the vehicle on {self.vehicle.device} is not ready: {'; '.join(missing)}")
            if self.vehicle.needs_templates:
                self.run_templates = await asyncio.to_thread(self._templates, mission_id)
                self.vehicle.load_templates(self.run_templates)
            self.vehicle.use_lens(scen.mission.pod.lens)  # the mission's own lens record, else --lens
            drivers = self.vehicle.drivers
            run = await asyncio.to_thread(lambda: MissionRun(drivers, supervisor_for(scen), duration_s=scen.duration_s,
                                                             real_link=True))
            active = _Active(run, run.poll, paced=False)
        else:
            sim = await asyncio.to_thread(Simulator, scen, seed)
            active = _Active(sim.run, sim.tick, paced=True)
        rid = await asyncio.to_thread(self.store.create_run, mission_id, seed, scenario)  # off the loop, as the run
        if self.settings.link == "mavlink":
            self._begin_records(rid, spec, seed)
        self.active_run, self.run_id = active, rid
        self.simulator = sim
        self.plan_doc = active.run.plan.to_dict()
        self.mission_doc = mission_doc
        self._recent = []
        self._pod_stream = None
        self.command_event(active.run, "start", mission_id=mission_id, seed=seed)
        self._task = asyncio.get_running_loop().create_task(self._loop(rid, active), name=f"run-{rid}")
        return rid

    def _begin_records(self, rid: str, spec: dict[str, Any], seed: int) -> None:
        """Start the run's files (:mod:`gcs_server.records`): the link's .tlog, the video where it
        is received, and the run manifest the replay needs (``spec``: the scenario as built)."""
        assert self.vehicle is not None
        files = run_files(self.settings.data_dir, rid)
        link, pod = self.vehicle.link, self.vehicle.pod
        zoom = pod.zoom.answers() if pod is not None else {"accepted": [], "refused": []}
        try:
            started = self.vehicle.start_records(files.tlog, files.video, int(self.settings.record_video_mb * 1e6))
        except OSError as exc:  # the run goes on without its files rather than not at all
            log.error("run %s: its link record cannot be written (%s): no tlog, no replay of it", rid, exc)
            self.run_manifest = None
            return
        self.run_manifest = RunManifest(run_id=rid, scenario=spec, seed=seed, started_unix_s=started,
                                        gcs_id=(link.sysid, link.compid), lens=self.settings.lens,
                                        detections="video" if self.vehicle.needs_templates else "onboard", zoom=zoom)
        self.writer.submit(write_manifest, files.manifest, self.run_manifest)

    def _update_manifest(self, rid: str, run: MissionRun, recorded: dict[str, Any] | None = None) -> None:
        """The run manifest again, with the operator's commands the run took (and, at the end, its
        modes and outcome)."""
        if self.run_manifest is None or self.run_manifest.run_id != rid:
            return
        self.run_manifest = replace(self.run_manifest, commands=tuple(run.commands), recorded=recorded)
        self.writer.submit(write_manifest, run_files(self.settings.data_dir, rid).manifest, self.run_manifest)

    def _end_records(self, rid: str, run: MissionRun, status: str) -> None:
        if self.vehicle is None or self.run_manifest is None or self.run_manifest.run_id != rid:
            return
        self.vehicle.records.stop()  # at once, not behind the writer: the next run may start right after
        self._update_manifest(rid, run, {"status": status, "outcome": run.outcome if status != "interrupted" else None,
                                         "modes": list(run.modes)})

    def command_event(self, run: MissionRun, action: str, **data: Any) -> None:
        """Record the operator's command ``action`` (accepted) as a ``command`` event of ``run``,
        with the caller's ``role`` and ``client`` (``host:port``) from the request being handled
        (:func:`gcs_server.access.current_actor`; both None when no request is, e.g. a script
        driving the runtime).  Decision: manual pod commands come 10 a second while a key is held;
        a stream of them from one client, each less than :data:`POD_STREAM_GAP_S` after the last,
        is one action and one event (the supervisor's own ``manual`` events say what the pod did)."""
        who = current_actor()
        role, client = (who.role, who.client) if who is not None else (None, None)
        if action == "pod":
            now = time.monotonic()
            last, self._pod_stream = self._pod_stream, (client, now)
            if last is not None and last[0] == client and now - last[1] < POD_STREAM_GAP_S:
                return
        who_text = f"the {role or 'unknown role'} at {client or 'an unknown address'}"
        run.note("command", f"{action.replace('_', ' ')} by {who_text}", action=action, role=role, client=client,
                 **data)

    def _templates(self, mission_id: str) -> dict[Identity, list[NDArray[np.uint8]]]:
        """The mission's target and USV templates (and other-vessel one if any), decoded."""
        stored = {t["identity"] for t in self.store.list_templates(mission_id)}
        lacking = [k for k in ("target", "usv") if k not in stored]
        if lacking:
            raise RunConflict(f"mission {mission_id} has no {' and no '.join(lacking)} template: the detector on the "
                              f"video needs them (PUT /api/missions/{mission_id}/templates/{lacking[0]})")
        out: dict[Identity, list[NDArray[np.uint8]]] = {}
        for ident in sorted(stored):
            png = self.store.template_png(mission_id, ident)
            img = None if png is None else cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)
            if img is None:
                raise RunConflict(f"mission {mission_id}: the stored {ident} template cannot be read")
            out[Identity(ident)] = [np.asarray(img, dtype=np.uint8)]
        return out

    def _check(self, rid: str) -> MissionRun:
        if self.run_id != rid or self.active_run is None:
            if self.store.get_run(rid) is None:
                raise NoSuchRun(rid)
            raise RunConflict(f"run {rid} is not active")
        if not self.active:
            raise RunConflict(f"run {rid} has ended")
        return self.active_run.run

    def abort(self, rid: str) -> None:
        run = self._check(rid)
        run.command(OperatorCommand(OperatorKind.ABORT))
        self.command_event(run, "abort")

    def recovery_test(self, rid: str, duration_s: float) -> None:
        run = self._check(rid)
        mode = run.supervisor.mode
        if mode is not Mode.GUIDE:
            raise RunConflict(f"the recovery test needs the USV under guidance (mode GUIDE); the run is in {mode}")
        run.command(OperatorCommand(OperatorKind.RECOVERY_TEST, duration_s))
        self.command_event(run, "recovery_test", duration_s=duration_s)

    @property
    def template_detector(self) -> bool:
        """Whether the active run's detections are the GCS's template detector on the video (a
        designation then crops its template from the frame)."""
        return self.active and self.vehicle is not None and self.vehicle.needs_templates and bool(self.run_templates)

    def designate(self, rid: str, t_s: float, identity: str, box: tuple[float, float, float, float],
                  reason: str = "", template: NDArray[np.uint8] | None = None, frame_id: int | None = None) -> None:
        """The operator's designation of ``box`` (u, v, width, height, normalised) drawn on the
        frame of mission time ``t_s``.  Raises RunConflict where it does not apply or the run
        no longer holds that frame, ValueError (naming the field) for a bad box.

        ``template``: the box's pixels cropped from that frame (the video link's template
        detector, :attr:`template_detector`).  It replaces the identity's templates for the rest
        of the run (the mission's stored templates are not touched), before the designation is
        queued, so that the detector's next frames can find the designated vessel within the
        designation's wait; the run records a ``template`` event.  Decision: replace, not add,
        since the operator designates because the detector's idea of that vessel was wrong or
        missing, and a wrong template kept would go on finding the wrong vessel."""
        run = self._check(rid)
        mode = run.supervisor.mode
        allowed = TARGET_DESIGNATION_MODES if identity == "target" else USV_DESIGNATION_MODES
        if identity in ("target", "usv") and mode not in allowed:
            raise RunConflict(f"a {identity} designation applies in {', '.join(sorted(m.value for m in allowed))}; "
                              f"the run is in {mode}")
        tol_s = VIDEO_DESIGNATION_TOL_S if self.vehicle is not None and self.vehicle.needs_templates else 1e-6
        if template is not None and run.observation_at(t_s, tol_s) is None:  # checked before the templates change
            raise RunConflict(f"the frame at t={t_s:.3f} s is not among the run's last frames: no template taken")
        if template is not None:
            if not self.template_detector or self.vehicle is None:
                raise RunConflict("this run's detections do not come from the template detector: no template to set")
            ident = Identity(identity)
            before = self.run_templates.get(ident)
            self.run_templates[ident] = [np.ascontiguousarray(template, dtype=np.uint8)]
            try:
                self.vehicle.load_templates(self.run_templates)
            except ValueError as exc:
                if before is None:
                    self.run_templates.pop(ident, None)
                else:
                    self.run_templates[ident] = before
                raise ValueError(f"box: the cropped template is unusable: {exc}") from exc
            h, w = template.shape[:2]
            run.note("template", f"the {identity}'s template is now the operator's {w}x{h} px crop of "
                                 f"{'frame ' + str(frame_id) if frame_id is not None else 'the frame'} "
                                 f"(t = {t_s:.2f} s)", identity=identity, width_px=int(w), height_px=int(h),
                     frame_id=frame_id, frame_t_s=float(t_s))
        try:
            run.designate(t_s, identity, *box, reason=reason, tol_s=tol_s)
        except FrameUnknown as exc:
            raise RunConflict(str(exc)) from exc
        self.command_event(run, "designate", identity=identity, frame_id=frame_id, frame_t_s=float(t_s))

    def pod(self, rid: str, rates_rad_s: tuple[float, float, float],
            targets_rad: tuple[float | None, float | None, float | None], reason: str = "") -> None:
        """Manual pod control: (pitch, yaw, HFOV) rates and/or absolute targets; the run goes to
        MANUAL (RunConflict from a mode it cannot be taken from)."""
        run = self._check(rid)
        mode = run.supervisor.mode
        if mode not in RESUMABLE_MODES and mode is not Mode.MANUAL:
            raise RunConflict(f"manual pod control needs a mission in flight; the run is in {mode}")
        run.command(OperatorCommand(OperatorKind.POD, pitch_rate_rad_s=rates_rad_s[0], yaw_rate_rad_s=rates_rad_s[1],
                                    hfov_rate_rad_s=rates_rad_s[2], pitch_rad=targets_rad[0], yaw_rad=targets_rad[1],
                                    hfov_rad=targets_rad[2], reason=reason))
        self.command_event(run, "pod")

    def resume(self, rid: str, reason: str = "") -> None:
        """MANUAL -> the mode it was entered from (RunConflict when not in MANUAL)."""
        run = self._check(rid)
        mode = run.supervisor.mode
        if mode is not Mode.MANUAL:
            raise RunConflict(f"resume needs manual pod control (mode MANUAL); the run is in {mode}")
        run.command(OperatorCommand(OperatorKind.RESUME, reason=reason))
        self.command_event(run, "resume")

    async def _loop(self, rid: str, active: _Active) -> None:
        speed = self.settings.speed
        wall0 = time.monotonic()
        next_tel = -1.0
        rec = _Recorder(self.writer, self.store, rid)
        seq = 0
        run = active.run
        commands = 0
        failed0 = self.store.health.failed_writes  # write failures before the run: not its business
        storage_stopped = False
        try:
            while not run.done:
                if not storage_stopped and self.store.health.failed_writes > failed0:
                    storage_stopped = True
                    self._storage_failed(rid, run)
                events = active.advance()
                if events is None:  # no new frame from the vehicle yet
                    await asyncio.sleep(MAVLINK_POLL_S)
                    continue
                if len(run.commands) != commands:
                    commands = len(run.commands)
                    self._update_manifest(rid, run)
                if events:
                    rows = [{"t_s": e["t"], "kind": e["kind"], "reason": e["reason"],
                             "data": {k: v for k, v in e.items() if k not in ("t", "kind", "reason")}}
                            for e in events]
                    self.writer.submit(self.store.add_events, rid, seq, rows)
                    seq += len(events)
                    self._recent.extend({"t_s": e["t"], "kind": e["kind"], "reason": e["reason"]} for e in events)
                    if any(e["kind"] == "mode" for e in events):
                        self.writer.submit(self.store.set_run_mode, rid, run.supervisor.mode.value)
                st = self._publish(rid, run, "running")
                if run.t_s >= next_tel - 1e-6:
                    self.writer.submit(self.store.add_telemetry, rid, _telemetry_row(st))
                    next_tel = (next_tel + 1.0) if next_tel >= 0 else math.floor(run.t_s) + 1.0
                rec.offer(st)
                if not active.paced:
                    await asyncio.sleep(0)  # the vehicle paces the frames
                    continue
                delay = wall0 + run.t_s / speed - time.monotonic()
                await asyncio.sleep(delay if delay > 0 else 0)
            status = "aborted" if run.outcome == "aborted" else "completed"
            summary = run.summary()
            final = self._publish(rid, run, status)
            self.writer.submit(self.store.add_telemetry, rid, _telemetry_row(final))
            rec.offer(final, force=True)
            self._end_records(rid, run, status)
            self.writer.submit(self._finish, rid, status, summary["outcome"], summary)
        except asyncio.CancelledError:
            self._end_records(rid, run, "interrupted")
            self.writer.submit(self._finish, rid, "interrupted", None, {"reason": "server shutdown"})
            raise
        except Exception:  # pragma: no cover - a bug in the loop must not leave the run "running"
            log.exception("run %s failed", rid)
            self._end_records(rid, run, "interrupted")
            self.writer.submit(self._finish, rid, "interrupted", None, {"reason": "internal error"})

    def _finish(self, rid: str, status: str, outcome: str | None, summary: dict[str, Any]) -> None:
        """The run's end, stored (in the writer thread); kept to be stored again at the next start
        or shutdown if the store cannot take it now (a full disk), so that a run whose end could
        not be written is not left ``running`` (or, after a restart, ``interrupted``) once the
        disk has room again."""
        try:
            self.store.finish_run(rid, status, outcome, summary)
        except sqlite3.Error:
            self._unsaved_ends[rid] = (status, outcome, summary)
            raise
        self._unsaved_ends.pop(rid, None)

    def _store_unsaved_ends(self) -> None:
        for rid, (status, outcome, summary) in list(self._unsaved_ends.items()):
            self.writer.submit(self._finish, rid, status, outcome, summary)

    def _storage_failed(self, rid: str, run: MissionRun) -> None:
        """A write of the run's record failed: a ``storage`` event, and the run aborted."""
        health = self.store.health
        reason = (f"storage failed ({health.last_error}; {health.free_bytes()} bytes free): the run's record "
                  "cannot be kept, so the run is aborted")
        log.error("run %s: %s", rid, reason)
        run.note("storage", reason, error=health.last_error, failed_writes=health.failed_writes)
        run.command(OperatorCommand(OperatorKind.ABORT, reason=reason))

    def _publish(self, rid: str, run: MissionRun, status: str) -> dict[str, Any]:
        st = StateMessage.of_run(run.state(), status=status, run_id=rid, wall_time=time.time(),
                                 events=self._recent[-20:]).model_dump()
        self.state = st
        if self.on_state is not None:
            self.on_state(st)
        return st

    def take_recent_events(self) -> list[dict[str, Any]]:
        """The events since the last call, for the stream's next message (each goes out once;
        the state's own ``events``, for ``GET /api/state``, are the last 20 of them)."""
        out, self._recent = self._recent, []
        return out

    async def shutdown(self) -> None:
        if self._task is not None and not self._task.done():
            self._task.cancel()
            try:
                await self._task
            except asyncio.CancelledError:
                pass
        self._store_unsaved_ends()
        self.writer.close()


def _telemetry_row(st: dict[str, Any]) -> dict[str, Any]:
    tgt, usv, pod = st.get("target") or {}, st.get("usv") or {}, st.get("pod") or {}
    return {"t_s": st["t_s"], "mode": st["mode"], "pod_pitch_deg": pod.get("pitch_deg"),
            "pod_yaw_deg": pod.get("yaw_deg"), "hfov_deg": pod.get("hfov_deg"), "target_x_m": tgt.get("x_m"),
            "target_y_m": tgt.get("y_m"), "target_sigma_m": tgt.get("sigma_xy_m"), "usv_x_m": usv.get("x_m"),
            "usv_y_m": usv.get("y_m"), "usv_sigma_m": usv.get("sigma_xy_m"),
            "usv_target_distance_m": st.get("usv_target_distance_m")}


class _Recorder:
    """A run's replay record: the compact state every ``1 / RECORD_RATE_HZ`` mission seconds,
    written through the background writer; at ``RECORD_MAX_STATES`` the stored record is thinned
    to half and the period doubled, so a run's record stays bounded at any length."""

    def __init__(self, writer: BackgroundWriter, store: Store, rid: str) -> None:
        self.writer, self.store, self.rid = writer, store, rid
        self.period_s = 1.0 / RECORD_RATE_HZ
        self.next_t = -math.inf
        self.count = 0

    def offer(self, st: dict[str, Any], force: bool = False) -> None:
        t = st.get("t_s")
        if t is None or (not force and t < self.next_t - 1e-9):
            return
        self.next_t = (t if self.next_t == -math.inf else max(self.next_t, t - self.period_s)) + self.period_s
        self.writer.submit(self.store.add_state, self.rid, t, compact_state(st))
        self.count += 1
        if self.count >= RECORD_MAX_STATES:
            self.writer.submit(self.store.thin_states, self.rid)
            self.count = (self.count + 1) // 2
            self.period_s *= 2
            log.info("run %s: replay record thinned, now %.2f s between states", self.rid, self.period_s)


def compact_state(st: dict[str, Any]) -> dict[str, Any]:
    """The part of a state message the replay needs (no wall time, recent events or covariance
    matrix), its floats rounded to the millimetre (or the thousandth of a degree)."""
    return {k: _rounded(st[k]) for k in RECORD_KEYS if st.get(k) is not None}


def _rounded(v: Any) -> Any:
    if isinstance(v, float):
        return round(v, 3) if math.isfinite(v) else None
    if isinstance(v, dict):
        return {k: _rounded(x) for k, x in v.items() if k != "cov_xy_m2"}
    if isinstance(v, list):
        return [_rounded(x) for x in v]
    return v

"""The pitch-yaw-zoom pod over MAVLink: Gimbal Protocol v2 for the angles, the camera protocol for
the zoom, a NAMED_VALUE_INT for the laser switch.

:class:`MavlinkPod` sets up the gimbal manager (information request, message intervals, primary
control), sends GIMBAL_MANAGER_SET_PITCHYAW and MAV_CMD_SET_CAMERA_ZOOM on change and re-sends
them, and turns GIMBAL_DEVICE_ATTITUDE_STATUS and CAMERA_FOV_STATUS into body-relative
:class:`~auslun_core.observation.PodFeedback` with the chi flags (the pod's own ``pod_chi`` when
fresh, else the tolerances of :class:`MavlinkPodParams`).  The messages, ids, units and signs are in
``docs/mavlink.md`` (section "Pod"); the sign flip and frame changes in
:mod:`auslun_core.drivers.mavlink.frames`.
"""

from __future__ import annotations

import logging
import math
import threading
from collections import deque
from dataclasses import dataclass
from typing import Any

from auslun_core.drivers.mavlink.contest import ControlWatch
from auslun_core.drivers.mavlink.frames import gimbal_status_to_pod, interpolate_samples, pod_to_mavlink_angles
from auslun_core.drivers.mavlink.link import (
    LASER_ON_NAME,
    POD_CHI_NAME,
    Component,
    LinkClock,
    MavlinkLink,
    mavlink,
    message_name,
)
from auslun_core.drivers.mavlink.sensors import MavlinkPose
from auslun_core.drivers.mavlink.zoom import ZoomController
from auslun_core.frames import wrap_angle_rad
from auslun_core.lens import LensModel
from auslun_core.observation import PodCommand, PodFeedback

log = logging.getLogger(__name__)

#: status messages kept for feedback_at (10 s at the 10 Hz the vehicle streams)
FEEDBACK_HISTORY_LEN = 100
#: angles-only gimbals: a command within this of the setpoint is sent as it is (the supervisor's
#: tracking corrections and sweep points come every frame); larger slews are rate-limited here
SMALL_STEP_RAD = math.radians(2.0)
#: a reported chi counts for a command sent at least this long (wall s) before it arrived
CHI_LATENCY_S = 0.005
#: a SET_MESSAGE_INTERVAL is sent this many times (one per set-up round) before its answer is given up on
INTERVAL_TRIES = 10


@dataclass(frozen=True)
class MavlinkPodParams:
    """Settings of the MAVLink pod (``docs/mavlink.md``, "Pod"); periods in wall seconds.

    Attributes:
        angle_tol_rad, rate_tol_rad_s: an axis is at its command within this angle while it
            turns slower than this rate (when the pod does not report its own chi flags).
        zoom_tol_fraction: the zoom is at its command when ``|hfov / command - 1|`` is within it.
        hfov_before_feedback_rad: the HFOV reported before the first CAMERA_FOV_STATUS.
        zoom_resend_s: re-send period of an unreached zoom command.
        angle_resend_s: re-send period of the angle command.
        fov_request_s: CAMERA_FOV_STATUS poll period of a camera that does not stream it.
    """

    angle_tol_rad: float = math.radians(3.0)
    rate_tol_rad_s: float = math.radians(0.5)
    zoom_tol_fraction: float = 0.005
    hfov_before_feedback_rad: float = math.radians(60.0)
    zoom_resend_s: float = 1.0
    angle_resend_s: float = 1.0
    fov_request_s: float = 0.5


class MavlinkPod:
    """Pitch-yaw-zoom pod over Gimbal Protocol v2 and the camera protocol."""

    def __init__(self, link: MavlinkLink, pose: MavlinkPose, params: MavlinkPodParams | None = None,
                 lens: LensModel | None = None) -> None:
        self._link = link
        self._pose = pose
        self.params = params if params is not None else MavlinkPodParams()
        #: how the zoom is commanded (HFOV, else RANGE through ``lens``, else CONTINUOUS), and
        #: the frames' HFOV where the camera does not report a true one
        self.zoom = ZoomController(lens)
        self._clock = LinkClock(link)
        self._lock = threading.Lock()
        self._cmd: PodCommand | None = None
        self._chi: int | None = None  # the pod's own chi flags, when it reports them
        #: another controller on our pod (takes, moves, zooms): notices and the pod's fault
        self.watch = ControlWatch((link.sysid, link.compid))
        self._chi_t = -math.inf
        self._last_cmd_change = -math.inf
        self._angles_dirty = self._zoom_dirty = self._laser_dirty = False
        self._last_angles_sent = self._last_zoom_sent = self._last_laser_sent = -math.inf
        self._manager: Component | None = None
        self._device_id = 0
        self._info = False
        self._configured = False
        self._camera_interval_sent = False  # asked for the camera's rates (at least once)
        self._camera_intervals_done = False  # and each answered (or given up on)
        self._interval_tries: dict[tuple[int, int, int], int] = {}
        self._interval_refused: set[tuple[int, int, int]] = set()
        self._interval_sent_at: dict[tuple[int, int, int], float] = {}
        self._last_setup = -math.inf
        self._pitch = 0.0
        self._yaw = 0.0
        self._sp: tuple[float, float, float] | None = None  # angles-only gimbals: (pitch, yaw, when)
        self._sp_sent: tuple[float, float] | None = None  # the last setpoint sent to such a gimbal
        self._rates = (math.nan, math.nan)
        self._hfov: float | None = None
        self._fov_wall = -math.inf  # wall time of the last CAMERA_FOV_STATUS
        # (vehicle time, pitch, yaw) and (vehicle time, hfov): to pair a video frame with the pod at its time
        self._angle_history: deque[tuple[float, float, float]] = deque(maxlen=FEEDBACK_HISTORY_LEN)
        self._hfov_history: deque[tuple[float, float]] = deque(maxlen=FEEDBACK_HISTORY_LEN)
        self._fov_requested = -math.inf
        self._have_attitude = False
        link.add_handler(self._on_msg)
        link.add_service(self._service)

    @property
    def control_taken_by(self) -> tuple[int, int] | None:
        """(sysid, compid) of another controller that took the gimbal after us (None: nobody)."""
        return self.watch.taken_by

    @property
    def fault(self) -> str | None:
        """Why the pod cannot be trusted to follow our commands (None: it can): another
        controller holds the gimbal (GIMBAL_MANAGER_STATUS names it as primary control), or
        moved or zoomed it off our settled command (:mod:`~auslun_core.drivers.mavlink.contest`)."""
        with self._lock:
            return self.watch.fault

    def take_notices(self) -> list[dict[str, Any]]:
        """What :class:`~auslun_core.drivers.mavlink.contest.ControlWatch` noticed since the last
        call: another GCS's pod commands, the gimbal taken or given back, foreign moves and zooms."""
        with self._lock:
            return self.watch.take_notices()

    def take_control(self) -> bool:
        """The operator takes the gimbal back from another controller: MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE
        with our ids is sent again (and re-sent until GIMBAL_MANAGER_STATUS names us).  False when
        it is already ours (nothing sent)."""
        if self.control_taken_by is None and self._configured:
            return False
        taken = self.control_taken_by
        log.warning("the operator takes gimbal control back from %s", taken)
        with self._lock:
            self.watch.note("control", "the operator takes the gimbal back"
                            + ("" if taken is None else f" from {taken[0]}/{taken[1]}"), self._link.now())
        self._configured = False
        self._last_setup = -math.inf
        self._service(self._link.now())
        return True

    def status(self) -> dict[str, Any]:
        """For ``/api/health``: who holds the gimbal, the contests seen and the fault."""
        taken = self.control_taken_by
        control = "ours" if self._configured and taken is None else "taken" if taken is not None else "not yet"
        return {"control": control, "taken_by": None if taken is None else f"{taken[0]}/{taken[1]}",
                "contests": self.watch.contests, "fault": self.fault, "zoom_method": self.zoom.method,
                "recent": [dict(n) for n in self.watch.recent]}

    def use_lens(self, lens: LensModel | None) -> None:
        """Zoom through this lens from now on (a mission's own record); what the camera was found
        to accept or refuse is kept."""
        with self._lock:
            self.zoom.lens = lens

    @property
    def configured(self) -> bool:
        """MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE was accepted (we hold primary control)."""
        return self._configured

    @property
    def has_feedback(self) -> bool:
        return self._have_attitude and self._hfov is not None

    def command(self, cmd: PodCommand) -> None:
        for name in ("pitch_rad", "yaw_rad", "hfov_rad", "max_rate_rad_s"):
            if not math.isfinite(getattr(cmd, name)):
                raise ValueError(f"PodCommand.{name}: must be finite, got {getattr(cmd, name)!r}")
        if cmd.hfov_rad <= 0:
            raise ValueError(f"PodCommand.hfov_rad: must be > 0, got {cmd.hfov_rad!r}")
        with self._lock:
            old = self._cmd
            self._cmd = cmd
            if old is None or (old.pitch_rad, old.yaw_rad, old.max_rate_rad_s) != (cmd.pitch_rad, cmd.yaw_rad,
                                                                                   cmd.max_rate_rad_s):
                self._angles_dirty = True
                self._last_cmd_change = self._link.now()
            if old is None or old.hfov_rad != cmd.hfov_rad:
                self._zoom_dirty = True
                self._last_cmd_change = self._link.now()
                self.zoom.set_target(cmd.hfov_rad)
            if old is None or old.laser_on != cmd.laser_on:
                self._laser_dirty = True
            self.watch.on_command(cmd.pitch_rad, cmd.yaw_rad, cmd.hfov_rad)
        self._service(self._link.now())

    def feedback(self) -> tuple[float, PodFeedback]:
        p = self.params
        with self._lock:
            cmd, pitch, yaw, (rp, ry), hfov = self._cmd, self._pitch, self._yaw, self._rates, self._hfov
            by_level = self._by_level()
            if by_level:
                hfov = self.zoom.hfov_estimate_rad
        if hfov is None:
            hfov = p.hfov_before_feedback_rad
        at_p = at_y = at_z = True
        chi, chi_t = self._chi, self._chi_t
        # flags sent before the vehicle can have seen the last command change say nothing of it
        if cmd is not None and chi is not None and chi_t > self._last_cmd_change + CHI_LATENCY_S:
            return self._clock.stamp(), PodFeedback(pitch, yaw, hfov, bool(chi & 1), bool(chi & 2), bool(chi & 4))
        if cmd is not None:
            at_p = abs(pitch - cmd.pitch_rad) <= p.angle_tol_rad and not abs(rp) > p.rate_tol_rad_s
            at_y = (abs(float(wrap_angle_rad(yaw - cmd.yaw_rad))) <= p.angle_tol_rad
                    and not abs(ry) > p.rate_tol_rad_s)
            if by_level:  # the zoom's loop settled, or the reported level within its tolerance of the command
                at_z = self.zoom.settled or abs(hfov - cmd.hfov_rad) <= self.zoom.params.tol_rad
            else:
                at_z = self._hfov is not None and abs(hfov / cmd.hfov_rad - 1.0) <= p.zoom_tol_fraction
        return self._clock.stamp(), PodFeedback(pitch, yaw, hfov, at_p, at_y, at_z)

    def feedback_at(self, t_s: float) -> tuple[float, PodFeedback]:
        """The feedback with the angles and HFOV interpolated at vehicle time ``t_s`` (e.g. a
        video frame's time) from the last :data:`FEEDBACK_HISTORY_LEN` status messages; held at
        the ends of that history; the chi flags are the current ones."""
        stamp, fb = self.feedback()
        with self._lock:
            angles, hfovs = list(self._angle_history), list(self._hfov_history)
        pitch, yaw, hfov = fb.pitch_rad, fb.yaw_rad, fb.hfov_rad
        if angles:
            pitch = interpolate_samples([(t, a) for t, a, _ in angles], t_s)
            yaw = interpolate_samples([(t, y) for t, _, y in angles], t_s, wrap=True)
        if hfovs:
            hfov = interpolate_samples(hfovs, t_s)
        return stamp, PodFeedback(pitch, yaw, hfov, fb.at_pitch, fb.at_yaw, fb.at_zoom)

    def _setpoint_toward(self, cmd: PodCommand, now: float) -> tuple[float, float, bool]:
        """The angle setpoint for a gimbal that takes no rate with its angles: from the last
        setpoint (or the pod's feedback) toward ``cmd`` by at most its rate times the vehicle
        time since (``now``, the link's vehicle clock); and whether it still moves.  Yaw goes
        the short way round."""
        with self._lock:
            sp = self._sp
            if sp is None:
                sp = (self._pitch, self._yaw, now)
        pitch, yaw, t = sp
        step = abs(cmd.max_rate_rad_s) * max(now - t, 0.0)
        small = SMALL_STEP_RAD
        if abs(cmd.pitch_rad - pitch) <= small and abs(float(wrap_angle_rad(cmd.yaw_rad - yaw))) <= small:
            step = math.inf  # a small correction (tracking, a sweep's next point): at once
        dp = cmd.pitch_rad - pitch
        dy = float(wrap_angle_rad(cmd.yaw_rad - yaw))
        pitch = cmd.pitch_rad if abs(dp) <= step else pitch + math.copysign(step, dp)
        yaw = cmd.yaw_rad if abs(dy) <= step else yaw + math.copysign(step, dy)
        moving = abs(dp) > step or abs(dy) > step
        with self._lock:
            self._sp = (pitch, yaw, now)
        return pitch, yaw, moving

    def _by_level(self) -> bool:
        """The zoom is commanded by RANGE or CONTINUOUS: the frames' HFOV is the lens model's at
        the reported zoomLevel, not CAMERA_FOV_STATUS (ArduPilot's is a fixed parameter)."""
        return self.zoom.method in ("range", "continuous")

    # ------------------------------------------------------------------ receive thread
    def _on_msg(self, msg: Any) -> None:
        link = self._link
        if not link.from_uav(msg):
            return
        mtype = msg.get_type()
        if mtype == "GIMBAL_MANAGER_INFORMATION":
            # the answer to our set-up request is kept for the link's lifetime: a later one (the
            # manager sends it once) that names another manager or device is not taken, since a
            # corrupted or forged one made every pitch/yaw command go to a gimbal that is not
            # there, silently (``bench fuzz``)
            src = (msg.get_srcSystem(), msg.get_srcComponent())
            if self._info:
                if int(msg.gimbal_device_id) != self._device_id or (
                        self._manager is not None and src != (self._manager.sysid, self._manager.compid)):
                    link.errors.count("setup_changes_refused", f"GIMBAL_MANAGER_INFORMATION from {src[0]}/{src[1]}, "
                                                               f"device {int(msg.gimbal_device_id)}")
                return
            c = link.components.get(src)
            if c is not None:
                self._manager = c
            self._device_id = int(msg.gimbal_device_id)
            self._info = True
            self._last_setup = -math.inf  # go on with the setup at once
        elif mtype == "NAMED_VALUE_INT" and message_name(msg) == POD_CHI_NAME:
            self._chi, self._chi_t = int(msg.value), self._link.now()
        elif mtype == "GIMBAL_MANAGER_STATUS":
            primary = (int(msg.primary_control_sysid), int(msg.primary_control_compid))
            if primary == (self._link.sysid, self._link.compid):
                self._configured = True
                if self.control_taken_by is not None:
                    log.warning("gimbal control is ours again")
            elif self._configured and primary != (0, 0) and primary != self.control_taken_by:
                log.warning("gimbal control taken by %d/%d", *primary)
            with self._lock:
                self.watch.on_primary(primary, self._link.now())
        elif mtype == "COMMAND_ACK" and not self._link.is_for_us(msg):
            # an answer to another GCS behind a router: if it is a pod command, someone else drives our pod
            with self._lock:
                self.watch.on_foreign_ack((int(msg.target_system), int(msg.target_component)), int(msg.command),
                                          int(msg.result), self._link.now())
            return
        elif mtype == "COMMAND_ACK" and msg.command == mavlink.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE:
            self._configured = msg.result == mavlink.MAV_RESULT_ACCEPTED
        elif mtype == "COMMAND_ACK" and msg.command == mavlink.MAV_CMD_SET_CAMERA_ZOOM:
            with self._lock:
                zoom_type = self.zoom.awaiting_ack  # one zoom command is in flight at a time
                if zoom_type is not None:
                    self.zoom.on_ack(zoom_type, int(msg.result))
        elif mtype == "CAMERA_SETTINGS":
            with self._lock:
                self.zoom.on_zoom_level(float(msg.zoomLevel), self._link.now())
                if self._by_level():
                    self._hfov_history.append((msg.time_boot_ms / 1e3, self.zoom.hfov_estimate_rad))
        elif mtype == "GIMBAL_DEVICE_ATTITUDE_STATUS":
            earth = bool(msg.flags & (mavlink.GIMBAL_DEVICE_FLAGS_YAW_IN_EARTH_FRAME
                                      | mavlink.GIMBAL_DEVICE_FLAGS_YAW_LOCK))
            if msg.flags & mavlink.GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME:
                earth = False
            try:
                pitch, yaw = gimbal_status_to_pod(msg.q, earth, self._pose.attitude_enu())
            except ValueError:
                return
            # FRD angular velocity: y pitch up, z yaw right -> magnitudes only are used
            with self._lock:
                self._pitch, self._yaw = pitch, float(wrap_angle_rad(yaw))
                self._rates = (float(msg.angular_velocity_y), float(msg.angular_velocity_z))
                self._have_attitude = True
                self._angle_history.append((msg.time_boot_ms / 1e3, self._pitch, self._yaw))
                self.watch.on_angles(self._pitch, self._yaw, self._link.now())
        elif mtype == "CAMERA_FOV_STATUS":
            if math.isfinite(msg.hfov) and msg.hfov > 0:
                with self._lock:
                    self._hfov = math.radians(msg.hfov)
                    self._fov_wall = self._link.now()
                    self.zoom.on_fov_status(self._hfov, self._fov_wall)
                    if not self._by_level():  # in RANGE mode this hfov is a fixed parameter
                        self._hfov_history.append((msg.time_boot_ms / 1e3, self._hfov))
        if mtype in ("CAMERA_FOV_STATUS", "CAMERA_SETTINGS"):
            _, fb = self.feedback()
            with self._lock:  # our own zoom loop's view: the pod's chi flags follow whoever commanded last
                self.watch.on_hfov(fb.hfov_rad, self.zoom.settled, self._link.now())

    def _ask_intervals(self, comp: Component, wants: tuple[tuple[int, int], ...]) -> bool:
        """MAV_CMD_SET_MESSAGE_INTERVAL for each (message id, period us) of ``wants`` not yet
        answered by ``comp``, at most :data:`INTERVAL_TRIES` times each; True when every one
        has its answer (or was given up on).  A refusal is logged once: the message then comes
        at the vehicle's own rate (or is polled, CAMERA_FOV_STATUS)."""
        link, done = self._link, True
        for mid, period_us in wants:
            key = (comp.sysid, comp.compid, mid)
            answer = link.interval_answer(comp, mid)
            if answer is not None:
                if answer[0] != mavlink.MAV_RESULT_ACCEPTED and key not in self._interval_refused:
                    self._interval_refused.add(key)
                    log.info("component %d/%d refused the interval of message %d (result %d): its own rate",
                             comp.sysid, comp.compid, mid, answer[0])
                continue
            tries = self._interval_tries.get(key, 0)
            if tries >= INTERVAL_TRIES:
                continue  # given up on: counts as done
            done = False
            now = self._link.now()
            if now - self._interval_sent_at.get(key, -math.inf) < 0.5 * link.params.setup_retry_s:
                continue  # asked less than a round ago (a set-up round run early): wait for its answer
            self._interval_tries[key] = tries + 1
            self._interval_sent_at[key] = now
            link.command_long(comp, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mid, period_us)
        return done

    def _service(self, now: float) -> None:
        link = self._link
        if link.uav is None:
            return
        p = self.params
        with self._lock:
            self.watch.service(now)
        manager = self._manager or link.uav
        camera = link.component_of_type(mavlink.MAV_TYPE_CAMERA)
        setup_done = self._configured and self._camera_intervals_done
        if now - self._last_setup >= link.params.setup_retry_s and not setup_done:
            self._last_setup = now
            if not self._info:
                link.command_long(link.uav, mavlink.MAV_CMD_REQUEST_MESSAGE,
                                  mavlink.MAVLINK_MSG_ID_GIMBAL_MANAGER_INFORMATION)
            else:
                self._ask_intervals(manager, ((mavlink.MAVLINK_MSG_ID_GIMBAL_MANAGER_STATUS, 200_000),
                                              (mavlink.MAVLINK_MSG_ID_GIMBAL_DEVICE_ATTITUDE_STATUS, 100_000)))
                if not self._configured:
                    link.command_long(manager, mavlink.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE,
                                      self._link.sysid, self._link.compid, -1, -1, 0, 0, self._device_id)
            if camera is not None:
                self._camera_intervals_done = self._ask_intervals(
                    camera, ((mavlink.MAVLINK_MSG_ID_CAMERA_FOV_STATUS, 100_000),
                             (mavlink.MAVLINK_MSG_ID_CAMERA_SETTINGS, 100_000)))
                self._camera_interval_sent = True
        if (camera is not None and self._camera_interval_sent and now - self._fov_wall >= p.fov_request_s
                and now - self._fov_requested >= p.fov_request_s):  # no stream: poll
            self._fov_requested = now
            link.command_long(camera, mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_CAMERA_FOV_STATUS)
        with self._lock:
            cmd = self._cmd
            if cmd is None:
                return
            send_angles = self._angles_dirty or now - self._last_angles_sent >= p.angle_resend_s
            zoom_cmd = self.zoom.next_command(now) if camera is not None else None
            send_zoom = zoom_cmd is not None
            send_laser = self._laser_dirty or now - self._last_laser_sent >= link.params.heartbeat_period_s
            if send_angles:
                self._angles_dirty, self._last_angles_sent = False, now
            if send_zoom:
                self._zoom_dirty, self._last_zoom_sent = False, now
            if send_laser:
                self._laser_dirty, self._last_laser_sent = False, now
        angles_only = link.uav.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
        if angles_only:
            # ArduPilot ignores angles and rates given together: the rate limit is ours, a
            # setpoint that moves toward the command at its rate, sent every round while it moves
            pitch_sp, yaw_sp, moving = self._setpoint_toward(cmd, self._link.clock_s)  # rates are in vehicle time
            # while it moves, and the step that reaches the command (not sent, it would wait for the re-send)
            send_angles = moving or send_angles or self._sp_sent != (pitch_sp, yaw_sp)
            self._sp_sent = (pitch_sp, yaw_sp)
            if send_angles:
                self._last_angles_sent = now
        if send_angles:
            if angles_only:
                pitch_up, yaw_right = pod_to_mavlink_angles(pitch_sp, float(wrap_angle_rad(yaw_sp)))
                rate = math.nan
            else:
                pitch_up, yaw_right = pod_to_mavlink_angles(cmd.pitch_rad, float(wrap_angle_rad(cmd.yaw_rad)))
                rate = abs(cmd.max_rate_rad_s)
            dev = self._device_id
            link.send(lambda m: m.gimbal_manager_set_pitchyaw_send(
                manager.sysid, manager.compid, mavlink.GIMBAL_MANAGER_FLAGS_YAW_IN_VEHICLE_FRAME, dev,
                pitch_up, yaw_right, rate, rate))
        if zoom_cmd is not None and camera is not None:
            link.command_long(camera, mavlink.MAV_CMD_SET_CAMERA_ZOOM, zoom_cmd.zoom_type, zoom_cmd.value)
        if send_laser:
            on = int(cmd.laser_on)
            t_ms = int(1e3 * self._link.clock_s)
            link.send(lambda m: m.named_value_int_send(t_ms, LASER_ON_NAME.encode(), on))


__all__ = ["CHI_LATENCY_S", "FEEDBACK_HISTORY_LEN", "INTERVAL_TRIES", "MavlinkPod", "MavlinkPodParams"]

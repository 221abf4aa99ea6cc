"""MAVLink 2 drivers (pymavlink): the pod, laser, datalink and pose Protocols over a real link.

One :class:`MavlinkLink` owns the connection (a pymavlink connection string such as
``udpin:127.0.0.1:14550``) and a receive thread; the drivers read the state it keeps and send
through it.  Everything NED/FRD <-> ENU/FLU lives in this module (ARCHITECTURE "Frames").

Link behaviour
  * We are a GCS (sysid 255, MAV_COMP_ID_MISSIONPLANNER, MAV_TYPE_GCS), heartbeat at 1 Hz.
  * Components are discovered by HEARTBEAT type, never by fixed component ids: the UAV
    autopilot is the first heartbeat of an aerial vehicle type with a real autopilot
    (MAV_TYPE_GENERIC, "generic micro air vehicle", counts only from MAV_COMP_ID_AUTOPILOT1: it
    is what MAVSDK's autopilot role sends, and peripherals use it too); the gimbal
    (MAV_TYPE_GIMBAL) and camera (MAV_TYPE_CAMERA) are components of the UAV's system; the USV
    is the system whose autopilot heartbeat says MAV_TYPE_SURFACE_BOAT.
  * ``link_ok``: a UAV autopilot heartbeat within ``heartbeat_timeout_s`` (wall clock).
  * Time stamps: one clock, the UAV autopilot's (``time_boot_ms`` of its ATTITUDE /
    LOCAL_POSITION_NED / GIMBAL_MANAGER_STATUS, ``time_usec`` of its ODOMETRY).  The pose carries
    its own message time; every other reading (other components and systems have their own boot
    clocks, RANGEFINDER has none) is stamped with the autopilot clock at reception.  Monotone.

Pod (Gimbal Protocol v2)
  * Setup, repeated each second until done: MAV_CMD_REQUEST_MESSAGE(GIMBAL_MANAGER_INFORMATION)
    to the autopilot (the sender of the information is the gimbal manager, whichever component
    it is), MAV_CMD_SET_MESSAGE_INTERVAL for GIMBAL_MANAGER_STATUS (5 Hz) and
    GIMBAL_DEVICE_ATTITUDE_STATUS (10 Hz) to the manager and CAMERA_FOV_STATUS (10 Hz) to the
    camera, then MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE taking primary control (until ACCEPTED).
  * Angles: GIMBAL_MANAGER_SET_PITCHYAW (streamable, no ack) with
    GIMBAL_MANAGER_FLAGS_YAW_IN_VEHICLE_FRAME, sent on every change and re-sent at 1 Hz.  Pitch is
    horizon-relative and yaw vehicle-relative, which is what the stabilised pod's command means.
    ``pitch_rate``/``yaw_rate`` carry ``PodCommand.max_rate_rad_s`` as a magnitude: our simulated
    vehicle reads it as the slew limit; a third-party gimbal reads rates as a feed-forward, so
    driver-side ramping would be needed there (not done).
  * Signs: :func:`pod_to_mavlink_angles` / :func:`mavlink_to_pod_angles` are the only place the
    sign flip happens (MAVLink pitch up / yaw right = minus our pitch down / yaw left).
  * Feedback: GIMBAL_DEVICE_ATTITUDE_STATUS quaternion (FRD, roll/pitch relative to the horizon,
    yaw relative to the vehicle heading unless GIMBAL_DEVICE_FLAGS_YAW_IN_EARTH_FRAME or the
    legacy YAW_LOCK flag).  It is rotated into L with the latest UAV heading and then expressed
    relative to the UAV body with the latest attitude, giving the body-relative pod angles.
  * Zoom: MAV_CMD_SET_CAMERA_ZOOM(ZOOM_TYPE_HORIZONTAL_FOV, degrees) to the camera, on change and
    re-sent each second until reached; feedback CAMERA_FOV_STATUS.hfov (degrees).  A camera that
    does not stream CAMERA_FOV_STATUS after the SET_MESSAGE_INTERVAL (MAVSDK's CameraServer acks
    it but only answers MAV_CMD_REQUEST_MESSAGE) is polled: MAV_CMD_REQUEST_MESSAGE every
    ``fov_request_s`` while none has arrived for that long.  A camera that refuses the
    HORIZONTAL_FOV zoom type (MAVSDK's CameraServer takes only continuous and range zoom) is not
    zoomed: the range <-> HFOV map of a third-party lens is unknown here, so there is no fallback.
  * Laser switch: not in common MAVLink; sent as NAMED_VALUE_INT ``laser_on`` (0/1) on change
    and at 1 Hz.
  * chi flags: when the pod reports its own at-command flags (NAMED_VALUE_INT ``pod_chi``, bit 0
    pitch, bit 1 yaw, bit 2 zoom, as the paper's pod controller gives chi_p, chi_y, chi_phi)
    those are used, as long as they are fresher than the last command sent.  Otherwise they are
    derived in the driver: an axis is "at" its command when
    ``|feedback - command| <= angle_tol_rad`` (default 3 deg: the feedback carries the bearing
    noise, 0.71 deg sigma) and its angular velocity from GIMBAL_DEVICE_ATTITUDE_STATUS is below
    ``rate_tol_rad_s`` (skipped when NaN); zoom when ``|hfov / command - 1| <= zoom_tol_fraction``.
    Before any command all flags are True.

Laser
  DISTANCE_SENSOR (uint16 cm, capped at 655 m; readings at or beyond ``max_distance`` are no
  return) and ardupilotmega RANGEFINDER (float m).  Whichever arrives: once a RANGEFINDER has
  been seen, DISTANCE_SENSOR is ignored (it would duplicate the same returns with less range).
  Each message is one return (a DISTANCE_SENSOR repeating the same ``time_boot_ms`` is dropped).
  Only DISTANCE_SENSOR with ``orientation == laser_orientation`` (default
  MAV_SENSOR_ROTATION_CUSTOM: along the pod's optical axis) is taken, so a downward altimeter is
  not mistaken for the pod's laser.

Pose
  ODOMETRY (frame MAV_FRAME_LOCAL_NED, child MAV_FRAME_BODY_FRD) when it arrives, else
  LOCAL_POSITION_NED + ATTITUDE.  Local NED origin = the takeoff point = the origin of L.
  Position (x_E, y_N, z_U) = (y_NED, x_NED, -z_NED); attitude (roll, pitch_down, yaw_left) =
  (roll_NED, -pitch_NED, pi/2 - yaw_NED).  ODOMETRY's reset counter and estimator
  type are kept (:attr:`MavlinkLink.odometry_reset_counter`).

USV datalink (its own MAVLink system, e.g. relayed by the datalink radio)
  * Range: NAMED_VALUE_FLOAT ``usv_range`` (m, as reported: the datalink quantizes it), chosen
    because common MAVLink has no "range to another system" message and the radio measures it.
  * LiDAR acquisition: NAMED_VALUE_INT ``usv_lidar`` (0/1).
  * Navigation: SET_POSITION_TARGET_LOCAL_NED to the USV in MAV_FRAME_LOCAL_OFFSET_NED:
    x, y = the USV-to-target vector (NED, metres, relative to the USV's current position), yaw =
    the commanded heading (NED, rad).  ``type_mask`` = :data:`USV_NAV_TYPE_MASK` = 2556: ignore z
    (4), vx vy vz (8 16 32), ax ay az (64 128 256) and yaw rate (2048); use x, y and yaw.  Sent
    on each ``send_navigation`` and repeated at ``nav_rate_hz`` (2 Hz) for ``nav_hold_s`` after it.
  * ``usv_link_ok``: a USV heartbeat within the timeout.

Onboard detections (when the camera runs its own detector)
  DEBUG_FLOAT_ARRAY named ``auslun_det`` (:data:`DETECTIONS_NAME`) from the camera component,
  one per camera frame, also for frames without detections (so the GCS knows the frame time):
  ``time_usec`` = frame time on the autopilot clock, ``array_id`` = frame counter (mod 65536),
  ``data[0]`` = count n <= :data:`MAX_DETECTIONS_PER_MESSAGE` (9), then n records of six floats
  (identity code 0 target / 1 USV / 2 other vessel, confidence 0-1, box centre u right and v
  down in [-1, 1], box width as a fraction of the image width, reserved 0).  Chosen because
  common MAVLink has no multi-object detection message (CAMERA_TRACKING_IMAGE_STATUS carries
  one box, no identity, no confidence, no frame time).  :mod:`auslun_core.drivers.mavlink.detections`
  holds the format (:func:`encode_detections` / :func:`decode_detections`) and the reader
  (:class:`MavlinkDetector`).
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np

from auslun_core.drivers.base import DetectorDriver, DriverSet
from auslun_core.drivers.mavlink.detections import MavlinkDetector
from auslun_core.drivers.mavlink.frames import (
    enu_to_ned_attitude,
    enu_to_ned_heading,
    enu_to_ned_position,
    euler_to_quat,
    gimbal_status_to_pod,
    interpolate_samples,
    mavlink_to_pod_angles,
    ned_to_enu_attitude,
    ned_to_enu_heading,
    ned_to_enu_position,
    pod_to_gimbal_status,
    pod_to_mavlink_angles,
    quat_to_euler,
)
from auslun_core.drivers.mavlink.link import (
    CHI_LATENCY_S,
    DIALECT,
    GCS_COMPID,
    GCS_SYSID,
    LASER_ON_NAME,
    POD_CHI_NAME,
    USV_LIDAR_NAME,
    USV_NAV_TYPE_MASK,
    USV_RANGE_NAME,
    Component,
    LinkParams,
    MavlinkLink,
    _Clock,
    mavlink,
    mavutil,
    message_name,
)
from auslun_core.frames import wrap_angle_rad
from auslun_core.observation import Detection, PodCommand, PodFeedback, UsvCommand
from auslun_core.types import FloatArray

log = logging.getLogger(__name__)


# --------------------------------------------------------------------------- pod
FEEDBACK_HISTORY_LEN = 100  # status messages kept for feedback_at (10 s at the 10 Hz the vehicle streams)


# --------------------------------------------------------------------------- pod
@dataclass(frozen=True)
class PodParams:
    """chi tolerances of the MAVLink pod (see the module docstring), the default HFOV, the re-send
    periods and the CAMERA_FOV_STATUS poll period (all periods wall seconds)."""

    angle_tol_rad: float = math.radians(3.0)
    rate_tol_rad_s: float = math.radians(0.005)
    zoom_tol_fraction: float = 0.005
    hfov_before_feedback_rad: float = math.radians(60.0)
    zoom_resend_s: float = 1.0
    angle_resend_s: float = 1.0
    fov_request_s: float = 0.5


class MavlinkPod:
    """Pitch-yaw-zoom pod over Gimbal Protocol v2 and the camera protocol."""

    def __init__(self, link: MavlinkLink, pose: MavlinkPose, params: PodParams | None = None) -> None:
        self._link = link
        self._pose = pose
        self.params = params if params is not None else PodParams()
        self._clock = _Clock(link)
        self._lock = threading.Lock()
        self._cmd: PodCommand | None = None
        self._chi: int | None = None  # the pod's own chi flags, when it reports them
        self._chi_t = -math.inf
        self._last_cmd_change = -math.inf
        self._angles_dirty = self._zoom_dirty = self._laser_dirty = False
        self._last_angles_sent = self._last_zoom_sent = self._last_laser_sent = -math.inf
        self._manager: Component | None = None
        self._device_id = 0
        self._info = False
        self._configured = False
        self._intervals_sent = False
        self._camera_interval_sent = False
        self._last_setup = -math.inf
        self._pitch = 0.0
        self._yaw = 0.0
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
                self._last_cmd_change = time.monotonic()
            if old is None or old.hfov_rad != cmd.hfov_rad:
                self._zoom_dirty = True
                self._last_cmd_change = time.monotonic()
            if old is None or old.laser_on != cmd.laser_on:
                self._laser_dirty = True
        self._service(time.monotonic())

    def feedback(self) -> tuple[float, PodFeedback]:
        p = self.params
        with self._lock:
            cmd, pitch, yaw, (rp, ry), hfov = self._cmd, self._pitch, self._yaw, self._rates, self._hfov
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

    # ------------------------------------------------------------------ receive thread
    def _on_msg(self, msg: Any) -> None:
        link = self._link
        if not link.from_uav(msg):
            return
        mtype = msg.get_type()
        if mtype == "GIMBAL_MANAGER_INFORMATION":
            c = link.components.get((msg.get_srcSystem(), msg.get_srcComponent()))
            if c is not None:
                self._manager = c
            self._device_id = int(msg.gimbal_device_id)
            self._info = True
            self._last_setup = -math.inf  # go on with the setup at once
        elif mtype == "NAMED_VALUE_INT" and message_name(msg) == POD_CHI_NAME:
            self._chi, self._chi_t = int(msg.value), time.monotonic()
        elif mtype == "GIMBAL_MANAGER_STATUS":
            self._configured = self._configured or (msg.primary_control_sysid == GCS_SYSID
                                                    and msg.primary_control_compid == GCS_COMPID)
        elif mtype == "COMMAND_ACK" and msg.command == mavlink.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE:
            self._configured = msg.result == mavlink.MAV_RESULT_ACCEPTED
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
        elif mtype == "CAMERA_FOV_STATUS":
            if math.isfinite(msg.hfov) and msg.hfov > 0:
                with self._lock:
                    self._hfov = math.radians(msg.hfov)
                    self._fov_wall = time.monotonic()
                    self._hfov_history.append((msg.time_boot_ms / 1e3, self._hfov))

    def _service(self, now: float) -> None:
        link = self._link
        if link.uav is None:
            return
        p = self.params
        manager = self._manager or link.uav
        camera = link.component_of_type(mavlink.MAV_TYPE_CAMERA)
        setup_done = self._configured and self._camera_interval_sent
        if now - self._last_setup >= link.params.setup_retry_s and not setup_done:
            self._last_setup = now
            if not self._info:
                link.command_long(link.uav, mavlink.MAV_CMD_REQUEST_MESSAGE,
                                  mavlink.MAVLINK_MSG_ID_GIMBAL_MANAGER_INFORMATION)
            else:
                if not self._intervals_sent:
                    for mid, period_us in ((mavlink.MAVLINK_MSG_ID_GIMBAL_MANAGER_STATUS, 200_000),
                                           (mavlink.MAVLINK_MSG_ID_GIMBAL_DEVICE_ATTITUDE_STATUS, 100_000)):
                        link.command_long(manager, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mid, period_us)
                    self._intervals_sent = True
                if not self._configured:
                    link.command_long(manager, mavlink.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE,
                                      GCS_SYSID, GCS_COMPID, -1, -1, 0, 0, self._device_id)
            if camera is not None and not self._camera_interval_sent:
                link.command_long(camera, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
                                  mavlink.MAVLINK_MSG_ID_CAMERA_FOV_STATUS, 100_000)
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
            zoom_reached = self._hfov is not None and abs(self._hfov / cmd.hfov_rad - 1.0) <= p.zoom_tol_fraction
            send_zoom = camera is not None and (self._zoom_dirty or (
                not zoom_reached and now - self._last_zoom_sent >= p.zoom_resend_s))
            send_laser = self._laser_dirty or now - self._last_laser_sent >= link.params.heartbeat_period_s
            if send_angles:
                self._angles_dirty, self._last_angles_sent = False, now
            if send_zoom:
                self._zoom_dirty, self._last_zoom_sent = False, now
            if send_laser:
                self._laser_dirty, self._last_laser_sent = False, now
        if send_angles:
            pitch_up, yaw_right = pod_to_mavlink_angles(cmd.pitch_rad, float(wrap_angle_rad(cmd.yaw_rad)))
            rate = abs(cmd.max_rate_rad_s)
            dev = self._device_id
            link.send(lambda m: m.gimbal_manager_set_pitchyaw_send(
                manager.sysid, manager.compid, mavlink.GIMBAL_MANAGER_FLAGS_YAW_IN_VEHICLE_FRAME, dev,
                pitch_up, yaw_right, rate, rate))
        if send_zoom and camera is not None:
            link.command_long(camera, mavlink.MAV_CMD_SET_CAMERA_ZOOM, mavlink.ZOOM_TYPE_HORIZONTAL_FOV,
                              math.degrees(cmd.hfov_rad))
        if send_laser:
            on = int(cmd.laser_on)
            t_ms = int(1e3 * self._link.clock_s)
            link.send(lambda m: m.named_value_int_send(t_ms, LASER_ON_NAME.encode(), on))


# --------------------------------------------------------------------------- laser
class MavlinkLaser:
    """Laser rangefinder from DISTANCE_SENSOR and/or RANGEFINDER (see the module docstring)."""

    def __init__(self, link: MavlinkLink, laser_orientation: int = int(mavlink.MAV_SENSOR_ROTATION_CUSTOM)) -> None:
        self._link = link
        self._orientation = laser_orientation
        self._clock = _Clock(link)
        self._lock = threading.Lock()
        self._pending: tuple[float, float] | None = None
        self._rangefinder_seen = False
        self._last_ds_time: int | None = None
        self.source: str | None = None  # "RANGEFINDER" or "DISTANCE_SENSOR": what the last return came in
        link.add_handler(self._on_msg)

    def latest(self) -> tuple[float, float] | None:
        with self._lock:
            out, self._pending = self._pending, None
        return out

    def _on_msg(self, msg: Any) -> None:
        if not self._link.from_uav(msg):
            return
        mtype = msg.get_type()
        r: float | None = None
        if mtype == "RANGEFINDER":
            self._rangefinder_seen = True
            r = float(msg.distance)
        elif mtype == "DISTANCE_SENSOR" and not self._rangefinder_seen and msg.orientation == self._orientation:
            if msg.time_boot_ms == self._last_ds_time:
                return
            self._last_ds_time = msg.time_boot_ms
            if msg.current_distance >= msg.max_distance or msg.current_distance < msg.min_distance:
                return  # out of range: no return
            r = msg.current_distance / 100.0
        if r is not None and math.isfinite(r) and r >= 0:
            with self._lock:
                self._pending = (self._clock.stamp(), r)
                self.source = mtype


# --------------------------------------------------------------------------- datalink
class MavlinkDatalink:
    """Datalink to the USV (its own MAVLink system; see the module docstring)."""

    def __init__(self, link: MavlinkLink) -> None:
        self._link = link
        self._clock = _Clock(link)
        self._lock = threading.Lock()
        self._pending: tuple[float, float] | None = None
        self._lidar = False
        self._nav: UsvCommand | None = None
        self._nav_wall = -math.inf
        self._nav_last_sent = -math.inf
        link.add_handler(self._on_msg)
        link.add_service(self._service)

    def range_to_usv(self) -> tuple[float, float] | None:
        with self._lock:
            out, self._pending = self._pending, None
        return out

    def lidar_acquired(self) -> bool:
        return self._lidar

    def usv_link_ok(self) -> bool:
        return self._link.alive(self._link.usv)

    def send_navigation(self, cmd: UsvCommand) -> None:
        if not math.isfinite(cmd.heading_rad):
            raise ValueError(f"UsvCommand.heading_rad: must be finite, got {cmd.heading_rad!r}")
        with self._lock:
            self._nav, self._nav_wall = cmd, time.monotonic()
        self._send_nav(cmd, time.monotonic())

    def _send_nav(self, cmd: UsvCommand, now: float) -> None:
        usv = self._link.usv
        if usv is None:
            log.debug("navigation command dropped: no USV discovered")
            return
        v = np.asarray(cmd.vector_m, dtype=float)
        x_n, y_e, _ = enu_to_ned_position(v)
        yaw = enu_to_ned_heading(cmd.heading_rad)
        t_ms = int(1e3 * self._link.clock_s) & 0xFFFFFFFF
        self._nav_last_sent = now
        self._link.send(lambda m: m.set_position_target_local_ned_send(
            t_ms, usv.sysid, usv.compid, mavlink.MAV_FRAME_LOCAL_OFFSET_NED, USV_NAV_TYPE_MASK,
            x_n, y_e, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, yaw, 0.0))

    def _service(self, now: float) -> None:
        p = self._link.params
        with self._lock:
            cmd, t_cmd = self._nav, self._nav_wall
        if cmd is not None and now - t_cmd <= p.nav_hold_s and now - self._nav_last_sent >= 1.0 / p.nav_rate_hz:
            self._send_nav(cmd, now)

    def _on_msg(self, msg: Any) -> None:
        if not self._link.from_usv(msg):
            return
        mtype = msg.get_type()
        if mtype == "NAMED_VALUE_FLOAT" and message_name(msg) == USV_RANGE_NAME:
            if math.isfinite(msg.value) and msg.value >= 0:
                with self._lock:
                    self._pending = (self._clock.stamp(), float(msg.value))
        elif mtype == "NAMED_VALUE_INT" and message_name(msg) == USV_LIDAR_NAME:
            self._lidar = bool(msg.value)


# --------------------------------------------------------------------------- pose
class MavlinkPose:
    """UAV pose from ODOMETRY, else LOCAL_POSITION_NED + ATTITUDE (converted to ENU/FLU)."""

    def __init__(self, link: MavlinkLink) -> None:
        self._link = link
        self._clock = _Clock(link)
        self._lock = threading.Lock()
        self._t = 0.0
        self._pos = np.zeros(3)
        self._att = (0.0, 0.0, 0.0)
        self._odometry_seen = False
        self.has_pose = False
        link.add_handler(self._on_msg)

    def pose(self) -> tuple[float, FloatArray, tuple[float, float, float]]:
        with self._lock:
            t, pos, att = self._t, self._pos.copy(), self._att
        return self._clock.stamp(t), pos, att

    def attitude_enu(self) -> tuple[float, float, float]:
        return self._att

    def link_ok(self) -> bool:
        return self._link.alive(self._link.uav)

    def _on_msg(self, msg: Any) -> None:
        link = self._link
        if link.uav is None or (msg.get_srcSystem(), msg.get_srcComponent()) != (link.uav.sysid, link.uav.compid):
            return
        mtype = msg.get_type()
        if mtype == "ODOMETRY":
            if msg.frame_id != mavlink.MAV_FRAME_LOCAL_NED:
                log.debug("ODOMETRY in frame %d ignored (LOCAL_NED expected)", msg.frame_id)
                return
            try:
                att = ned_to_enu_attitude(*quat_to_euler(msg.q))
            except ValueError:
                return
            self._odometry_seen = True
            link.odometry_reset_counter = int(msg.reset_counter)
            link.odometry_estimator_type = int(msg.estimator_type)
            with self._lock:
                self._t, self._pos, self._att = msg.time_usec / 1e6, ned_to_enu_position(msg.x, msg.y, msg.z), att
                self.has_pose = True
        elif self._odometry_seen:
            return
        elif mtype == "LOCAL_POSITION_NED":
            with self._lock:
                self._t, self._pos = msg.time_boot_ms / 1e3, ned_to_enu_position(msg.x, msg.y, msg.z)
                self.has_pose = True
        elif mtype == "ATTITUDE":
            with self._lock:
                self._att = ned_to_enu_attitude(msg.roll, msg.pitch, msg.yaw)


# --------------------------------------------------------------------------- the set
class NoDetector:
    """A detector that never sees anything (when no vision detector is attached)."""

    def __init__(self, link: MavlinkLink) -> None:
        self._clock = _Clock(link)

    def detections(self) -> tuple[float, tuple[Detection, ...]]:
        return self._clock.stamp(), ()


def mavlink_driver_set(link: MavlinkLink, detector: DetectorDriver | None = None,
                       pod_params: PodParams | None = None) -> DriverSet:
    """The five drivers over one link; detections from ``detector`` (e.g. a vision detector on
    the video stream) or, when None, the camera's onboard detections (:class:`MavlinkDetector`)."""
    pose = MavlinkPose(link)
    return DriverSet(pod=MavlinkPod(link, pose, pod_params), laser=MavlinkLaser(link), datalink=MavlinkDatalink(link),
                     detector=detector if detector is not None else MavlinkDetector(link), pose=pose)


__all__ = [
    "CHI_LATENCY_S",
    "DIALECT",
    "GCS_COMPID",
    "GCS_SYSID",
    "LASER_ON_NAME",
    "POD_CHI_NAME",
    "USV_LIDAR_NAME",
    "USV_NAV_TYPE_MASK",
    "USV_RANGE_NAME",
    "Component",
    "LinkParams",
    "MavlinkDatalink",
    "MavlinkLaser",
    "MavlinkLink",
    "MavlinkPod",
    "MavlinkPose",
    "NoDetector",
    "PodParams",
    "enu_to_ned_attitude",
    "enu_to_ned_heading",
    "enu_to_ned_position",
    "euler_to_quat",
    "gimbal_status_to_pod",
    "mavlink",
    "mavlink_driver_set",
    "mavlink_to_pod_angles",
    "mavutil",
    "ned_to_enu_attitude",
    "ned_to_enu_heading",
    "ned_to_enu_position",
    "pod_to_gimbal_status",
    "pod_to_mavlink_angles",
    "quat_to_euler",
]

"""The simulated world behind a real MAVLink 2 endpoint (the vehicle side of :mod:`auslun_core.drivers.mavlink.pod`).

:class:`SimulatedVehicle` advances a :class:`~auslun_core.sim.world.World` by ``dt_s`` every
``dt_s / speed`` wall seconds in its own thread and speaks MAVLink over one pymavlink connection
(``udpout:127.0.0.1:14550`` toward a GCS listening with ``udpin``).  Components, each with its
own ids and HEARTBEAT (1 Hz, wall clock):

=================  =====  ======  ===============================================================
component          sysid  compid  HEARTBEAT type / role
=================  =====  ======  ===============================================================
autopilot          1      1       MAV_TYPE_QUADROTOR; ODOMETRY, LOCAL_POSITION_NED, ATTITUDE,
                                  ATTITUDE_QUATERNION; it is the gimbal manager
                                  (GIMBAL_MANAGER_INFORMATION / _STATUS)
gimbal device      1      154     MAV_TYPE_GIMBAL; GIMBAL_DEVICE_ATTITUDE_STATUS (gimbal_device_id 0:
                                  a separate component), GIMBAL_DEVICE_INFORMATION on request
camera             1      100     MAV_TYPE_CAMERA; CAMERA_FOV_STATUS, MAV_CMD_SET_CAMERA_ZOOM,
                                  CAMERA_INFORMATION on request
rangefinder        1      158     MAV_TYPE_GENERIC; DISTANCE_SENSOR and/or RANGEFINDER per return
USV                2      1       MAV_TYPE_SURFACE_BOAT; NAMED_VALUE_FLOAT usv_range,
                                  NAMED_VALUE_INT usv_lidar; takes SET_POSITION_TARGET_LOCAL_NED
=================  =====  ======  ===============================================================

Time on the wire is the world's simulated time (``time_boot_ms = 1000 t``).  The USV's
heartbeat stops while the world has a datalink gap.  The camera sends the world's detections of
each frame as onboard detections (DEBUG_FLOAT_ARRAY ``auslun_det``, see
:mod:`auslun_core.drivers.mavlink.pod`) unless ``onboard_detections=False`` (when the GCS runs its
own vision detector on the video); :meth:`SimulatedVehicle.detector` gives them to a harness
directly, and ``on_frame`` is called in the vehicle thread after every tick (e.g. to render
and stream the frame).  With ``video`` set, the camera answers MAV_CMD_REQUEST_MESSAGE for
VIDEO_STREAM_INFORMATION (269) with the stream's URI (``tcp:HOST:PORT``, the JPEG-over-TCP
transport of :mod:`auslun_core.drivers.video.transport`; type VIDEO_STREAM_TYPE_TCP_MPEG, the nearest
MAVLink has, and the name says which); without it the request is UNSUPPORTED.
:attr:`SimulatedVehicle.link_down` silences every component (link loss).
MAV_CMD_SET_MESSAGE_INTERVAL is acknowledged but every stream runs at the tick rate; the gimbal
manager accepts pitch/yaw from whoever holds primary control (anyone before a CONFIGURE), as
GIMBAL_MANAGER_SET_PITCHYAW, MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW and GIMBAL_MANAGER_SET_ATTITUDE
(the pitch and yaw of its quaternion), and reads the rates as the slew limit.  Yaw is relative to
the vehicle heading unless the flags say GIMBAL_MANAGER_FLAGS_YAW_IN_EARTH_FRAME (or the legacy
YAW_LOCK without YAW_IN_VEHICLE_FRAME): then it is from north and the current heading is
subtracted.  The camera's zoom takes ZOOM_TYPE_HORIZONTAL_FOV (degrees) and ZOOM_TYPE_RANGE
(0-100 %, log-linear in HFOV from the pod's widest at 0 % to its narrowest at 100 %:
``hfov = hfov_max * (hfov_min / hfov_max) ** (range / 100)``).  Every command addressed to one
of the components is acknowledged by it (MAV_RESULT_UNSUPPORTED when it does not know it), so a
GCS probing the components (MAVSDK asks each for AUTOPILOT_VERSION, CAMERA_INFORMATION, ...) is
not left waiting for timeouts; broadcasts are answered by the autopilot only.  The laser switch
arrives as NAMED_VALUE_INT ``laser_on``.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from auslun_core.drivers.mavlink.detections import DETECTIONS_NAME, encode_detections
from auslun_core.drivers.mavlink.link import message_name
from auslun_core.drivers.mavlink.pod import (
    DIALECT,
    LASER_ON_NAME,
    POD_CHI_NAME,
    USV_LIDAR_NAME,
    USV_RANGE_NAME,
    enu_to_ned_attitude,
    enu_to_ned_position,
    euler_to_quat,
    mavlink,
    mavlink_to_pod_angles,
    mavutil,
    ned_to_enu_heading,
    ned_to_enu_position,
    pod_to_gimbal_status,
    quat_to_euler,
)
from auslun_core.drivers.video.detector import VideoStreamInfo
from auslun_core.frames import wrap_angle_rad
from auslun_core.observation import Detection, PodCommand, UsvCommand
from auslun_core.sim.scenario import FaultKind
from auslun_core.sim.world import World

log = logging.getLogger(__name__)

UAV_SYSID = 1
USV_SYSID = 2
AUTOPILOT_COMPID = int(mavlink.MAV_COMP_ID_AUTOPILOT1)
GIMBAL_COMPID = int(mavlink.MAV_COMP_ID_GIMBAL)
CAMERA_COMPID = int(mavlink.MAV_COMP_ID_CAMERA)
RANGEFINDER_COMPID = int(mavlink.MAV_COMP_ID_PERIPHERAL)
USV_COMPID = int(mavlink.MAV_COMP_ID_AUTOPILOT1)
DISTANCE_SENSOR_MAX_CM = 65534  # uint16; 65535 is "unknown"


@dataclass(frozen=True)
class ReceivedNavigation:
    """A SET_POSITION_TARGET_LOCAL_NED the USV received: raw fields and the decoded ENU command."""

    t_s: float
    coordinate_frame: int
    type_mask: int
    x_ned: float
    y_ned: float
    yaw_ned: float
    command: UsvCommand


class _SimDetector:
    """The world's detections as a :class:`~auslun_core.drivers.base.DetectorDriver`."""

    def __init__(self, vehicle: SimulatedVehicle) -> None:
        self._vehicle = vehicle

    def detections(self) -> tuple[float, tuple[Detection, ...]]:
        return self._vehicle.frame


class SimulatedVehicle:
    """A World behind a MAVLink endpoint (see the module docstring).

    Args:
        world: the simulated world (owned by the vehicle thread from :meth:`start` on).
        device: pymavlink connection string toward the GCS.
        dt_s: simulated time per tick.
        speed: simulated seconds per wall second (> 0).
        laser_messages: which laser messages to send per return ("DISTANCE_SENSOR",
            "RANGEFINDER"); DISTANCE_SENSOR is skipped beyond its 655 m range.
        onboard_detections: send each frame's detections (DEBUG_FLOAT_ARRAY ``auslun_det``).
        on_frame: called with the world after every tick, in the vehicle thread; must be quick
            or the vehicle falls behind real time × speed.
        video: the camera's video stream to advertise (VIDEO_STREAM_INFORMATION), None: none.
    """

    def __init__(self, world: World, device: str, *, dt_s: float = 0.1, speed: float = 1.0,
                 laser_messages: tuple[str, ...] = ("DISTANCE_SENSOR", "RANGEFINDER"),
                 onboard_detections: bool = True, on_frame: Callable[[World], None] | None = None,
                 video: VideoStreamInfo | None = None) -> None:
        if not (dt_s > 0 and math.isfinite(dt_s)):
            raise ValueError(f"dt_s: must be a finite number > 0, got {dt_s!r}")
        if not (speed > 0 and math.isfinite(speed)):
            raise ValueError(f"speed: must be a finite number > 0, got {speed!r}")
        self.world = world
        self.dt_s = dt_s
        self.speed = speed
        self.laser_messages = laser_messages
        self.onboard_detections = onboard_detections
        self.on_frame = on_frame
        self.video = video
        self.frames_sent = 0
        self._conn: Any = mavutil.mavlink_connection(device, source_system=UAV_SYSID, source_component=AUTOPILOT_COMPID,
                                                     dialect=DIALECT, autoreconnect=False)
        self._enc = {name: self._encoder(sysid, compid) for name, (sysid, compid) in {
            "autopilot": (UAV_SYSID, AUTOPILOT_COMPID), "gimbal": (UAV_SYSID, GIMBAL_COMPID),
            "camera": (UAV_SYSID, CAMERA_COMPID), "rangefinder": (UAV_SYSID, RANGEFINDER_COMPID),
            "usv": (USV_SYSID, USV_COMPID)}.items()}
        self.link_down = False
        self.primary_control: tuple[int, int] = (0, 0)
        self.received: dict[str, Any] = {}
        self.navigation: deque[ReceivedNavigation] = deque(maxlen=1000)
        self.frame: tuple[float, tuple[Detection, ...]] = (world.t_s, world.detections)
        self._pitch_cmd: tuple[float, float, float] | None = None  # pitch down, yaw left, rate (rad, rad/s)
        self._hfov_cmd: float | None = None
        self._laser_on = False
        self._laser_seq = 0
        self._datalink_seq = 0
        self._prev_pod = world.pod_true
        self._rates = (0.0, 0.0)  # pitch, yaw rates (rad/s, our signs)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="sim-vehicle", daemon=True)

    def _encoder(self, sysid: int, compid: int) -> Any:
        enc = mavlink.MAVLink(self._conn, srcSystem=sysid, srcComponent=compid)
        enc.robust_parsing = True
        return enc

    # ------------------------------------------------------------------ public
    @property
    def local_port(self) -> int:
        return int(self._conn.port.getsockname()[1])

    def detector(self) -> _SimDetector:
        """A DetectorDriver over the world's detections (stamped with the world time)."""
        return _SimDetector(self)

    def start(self) -> SimulatedVehicle:
        self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        self._conn.close()

    def __enter__(self) -> SimulatedVehicle:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ thread
    def _run(self) -> None:
        t0 = time.monotonic()
        ticks = 0
        next_hb = t0
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= next_hb:
                next_hb = now + 1.0
                self._heartbeats()
            due = t0 + (ticks + 1) * self.dt_s / self.speed
            if now >= due:
                ticks += 1
                self._tick()
                if time.monotonic() - due > 1.0:  # fell far behind: do not try to catch up
                    t0, ticks = time.monotonic(), 0
                continue
            try:
                msg = self._conn.recv_match(blocking=True, timeout=min(due - now, next_hb - now, 0.05))
            except OSError as exc:
                log.debug("receive failed: %s", exc)
                time.sleep(0.01)
                continue
            while msg is not None:
                try:
                    self._handle(msg)
                except Exception:
                    log.exception("sim vehicle failed on %s", msg.get_type())
                try:
                    msg = self._conn.recv_match(blocking=False)
                except OSError:
                    msg = None

    def _send(self, who: str, method: str, *args: Any) -> None:
        if self.link_down:
            return
        try:
            getattr(self._enc[who], method)(*args)
        except OSError as exc:
            log.debug("send failed: %s", exc)

    def _t_ms(self) -> int:
        return int(round(self.world.t_s * 1e3)) & 0xFFFFFFFF

    def _heartbeats(self) -> None:
        m = mavlink
        active = m.MAV_STATE_ACTIVE
        self._send("autopilot", "heartbeat_send", m.MAV_TYPE_QUADROTOR, m.MAV_AUTOPILOT_GENERIC, 0, 0, active)
        self._send("gimbal", "heartbeat_send", m.MAV_TYPE_GIMBAL, m.MAV_AUTOPILOT_INVALID, 0, 0, active)
        self._send("camera", "heartbeat_send", m.MAV_TYPE_CAMERA, m.MAV_AUTOPILOT_INVALID, 0, 0, active)
        self._send("rangefinder", "heartbeat_send", m.MAV_TYPE_GENERIC, m.MAV_AUTOPILOT_INVALID, 0, 0, active)
        if not self.world.fault_active(FaultKind.DATALINK_GAP):
            self._send("usv", "heartbeat_send", m.MAV_TYPE_SURFACE_BOAT, m.MAV_AUTOPILOT_GENERIC, 0, 0, active)

    def _tick(self) -> None:
        w = self.world
        w.advance(self.dt_s)
        pitch, yaw, hfov = w.pod_true
        dt = self.dt_s
        self._rates = ((pitch - self._prev_pod[0]) / dt, math.remainder(yaw - self._prev_pod[1], 2 * math.pi) / dt)
        self._prev_pod = (pitch, yaw, hfov)
        self.frame = (w.t_s, w.detections)
        t_ms = self._t_ms()
        m = mavlink
        # autopilot: pose (NED / FRD)
        att_enu = w.uav_attitude_rad
        roll, pitch_up, yaw_ned = enu_to_ned_attitude(*att_enu)
        x, y, z = enu_to_ned_position(w.uav_position_m)
        q = euler_to_quat(roll, pitch_up, yaw_ned)
        nan21 = [math.nan] * 21
        self._send("autopilot", "odometry_send", int(round(w.t_s * 1e6)), m.MAV_FRAME_LOCAL_NED, m.MAV_FRAME_BODY_FRD,
                   x, y, z, q, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, nan21, nan21, 0, m.MAV_ESTIMATOR_TYPE_VIO, 100)
        self._send("autopilot", "local_position_ned_send", t_ms, x, y, z, 0.0, 0.0, 0.0)
        self._send("autopilot", "attitude_send", t_ms, roll, pitch_up, yaw_ned, 0.0, 0.0, 0.0)
        self._send("autopilot", "attitude_quaternion_send", t_ms, *q, 0.0, 0.0, 0.0)
        self._send("autopilot", "gimbal_manager_status_send", t_ms, 0, GIMBAL_COMPID, *self.primary_control, 0, 0)
        # gimbal device: body-relative feedback -> horizon pitch, vehicle-frame yaw quaternion
        fb = w.pod_feedback
        gq = pod_to_gimbal_status(fb.pitch_rad, fb.yaw_rad, att_enu)
        self._send("gimbal", "gimbal_device_attitude_status_send", 0, 0, t_ms,
                   m.GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME, gq, 0.0, -self._rates[0], -self._rates[1], 0, 0.0, 0.0,
                   0)  # gimbal_device_id: 0 for a gimbal device with its own component id
        vfov = 2 * math.atan(math.tan(fb.hfov_rad / 2) / w.scenario.mission.pod.aspect_ratio)
        self._send("camera", "camera_fov_status_send", t_ms, 0, 0, 0, 0, 0, 0, gq, math.degrees(fb.hfov_rad),
                   math.degrees(vfov), 0)
        chi = int(fb.at_pitch) | int(fb.at_yaw) << 1 | int(fb.at_zoom) << 2  # the pod's own at-command flags
        self._send("gimbal", "named_value_int_send", t_ms, POD_CHI_NAME.encode(), chi)
        if self.onboard_detections:
            self._send("camera", "debug_float_array_send", int(round(w.t_s * 1e6)), DETECTIONS_NAME.encode(),
                       self.frames_sent & 0xFFFF, encode_detections(w.detections))
            self.frames_sent += 1
        # laser return
        la = w.laser_arrival
        if la is not None and la.seq != self._laser_seq:
            self._laser_seq = la.seq
            r = max(la.range_m, 0.0)
            cm = int(round(r * 100))
            if "DISTANCE_SENSOR" in self.laser_messages and cm <= DISTANCE_SENSOR_MAX_CM:
                self._send("rangefinder", "distance_sensor_send", t_ms, 1, DISTANCE_SENSOR_MAX_CM + 1, cm,
                           m.MAV_DISTANCE_SENSOR_LASER, 0, m.MAV_SENSOR_ROTATION_CUSTOM, 0)
            if "RANGEFINDER" in self.laser_messages:
                self._send("rangefinder", "rangefinder_send", r, 0.0)
        # datalink report
        da = w.datalink_arrival
        if da is not None and da.seq != self._datalink_seq:
            self._datalink_seq = da.seq
            self._send("usv", "named_value_float_send", t_ms, USV_RANGE_NAME.encode(), da.range_m)
            self._send("usv", "named_value_int_send", t_ms, USV_LIDAR_NAME.encode(), int(w.usv_lidar_acquired))
        if self.on_frame is not None:
            try:
                self.on_frame(w)
            except Exception:
                log.exception("on_frame failed")

    # ------------------------------------------------------------------ receive
    def _ack(self, who: str, msg: Any, result: int) -> None:
        self._send(who, "command_ack_send", msg.command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent())

    def _handle(self, msg: Any) -> None:
        mtype = msg.get_type()
        if mtype == "BAD_DATA" or self.link_down:
            return
        self.received[mtype] = msg
        if mtype == "COMMAND_LONG":
            self._command_long(msg)
        elif mtype == "GIMBAL_MANAGER_SET_PITCHYAW":
            if msg.target_system == UAV_SYSID and msg.target_component in (0, AUTOPILOT_COMPID):
                if self._in_control(msg):
                    rates = [abs(r) for r in (msg.pitch_rate, msg.yaw_rate) if math.isfinite(r)]
                    self._set_angles(msg.pitch, msg.yaw, max(rates) if rates else math.inf, int(msg.flags))
        elif mtype == "GIMBAL_MANAGER_SET_ATTITUDE":
            if msg.target_system == UAV_SYSID and msg.target_component in (0, AUTOPILOT_COMPID):
                if self._in_control(msg) and all(math.isfinite(v) for v in msg.q) and any(msg.q):
                    _, pitch_up, yaw_right = quat_to_euler(msg.q)
                    rates = [abs(r) for r in (msg.angular_velocity_y, msg.angular_velocity_z) if math.isfinite(r)]
                    self._set_angles(pitch_up, yaw_right, max(rates) if rates else math.inf, int(msg.flags))
        elif mtype == "NAMED_VALUE_INT" and message_name(msg) == LASER_ON_NAME:
            self._laser_on = bool(msg.value)
            self._apply()
        elif mtype == "SET_POSITION_TARGET_LOCAL_NED":
            if msg.target_system == USV_SYSID and msg.target_component in (0, USV_COMPID):
                self._navigation(msg)

    def _in_control(self, msg: Any) -> bool:
        return self.primary_control in ((0, 0), (msg.get_srcSystem(), msg.get_srcComponent()))

    def _command_long(self, msg: Any) -> None:
        m = mavlink
        tgt = (msg.target_system, msg.target_component)
        c = msg.command
        requested = int(msg.param1) if c == m.MAV_CMD_REQUEST_MESSAGE and math.isfinite(msg.param1) else None
        if tgt == (USV_SYSID, USV_COMPID):
            self._ack("usv", msg, m.MAV_RESULT_UNSUPPORTED)
        if tgt[0] != UAV_SYSID:
            return
        if c == m.MAV_CMD_SET_CAMERA_ZOOM and tgt[1] in (0, CAMERA_COMPID):
            hfov = self._zoom_hfov_rad(int(msg.param1) if math.isfinite(msg.param1) else -1, msg.param2)
            if hfov is not None:
                self._hfov_cmd = hfov
                self._apply()
            self._ack("camera", msg, m.MAV_RESULT_UNSUPPORTED if hfov is None else m.MAV_RESULT_ACCEPTED)
        elif c == m.MAV_CMD_SET_MESSAGE_INTERVAL and tgt[1] in (AUTOPILOT_COMPID, CAMERA_COMPID):
            self._ack("autopilot" if tgt[1] == AUTOPILOT_COMPID else "camera", msg, m.MAV_RESULT_ACCEPTED)
        elif (c == m.MAV_CMD_REQUEST_MESSAGE and math.isfinite(msg.param1)
              and int(msg.param1) == m.MAVLINK_MSG_ID_VIDEO_STREAM_INFORMATION
              and (tgt[1] == CAMERA_COMPID or (tgt[1] == 0 and self.video is not None))):
            self._video_stream_information(msg)
        elif tgt[1] == CAMERA_COMPID:
            if requested == m.MAVLINK_MSG_ID_CAMERA_INFORMATION or c == m.MAV_CMD_REQUEST_CAMERA_INFORMATION:
                self._ack("camera", msg, m.MAV_RESULT_ACCEPTED)
                self._camera_information()
            elif requested == m.MAVLINK_MSG_ID_CAMERA_FOV_STATUS:  # streamed every tick anyway
                self._ack("camera", msg, m.MAV_RESULT_ACCEPTED)
            else:
                self._ack("camera", msg, m.MAV_RESULT_UNSUPPORTED)
        elif tgt[1] == GIMBAL_COMPID:
            if requested == m.MAVLINK_MSG_ID_GIMBAL_DEVICE_INFORMATION:
                self._ack("gimbal", msg, m.MAV_RESULT_ACCEPTED)
                self._gimbal_device_information()
            else:
                self._ack("gimbal", msg, m.MAV_RESULT_UNSUPPORTED)
        elif tgt[1] == RANGEFINDER_COMPID:
            self._ack("rangefinder", msg, m.MAV_RESULT_UNSUPPORTED)
        elif tgt[1] not in (0, AUTOPILOT_COMPID):
            return
        elif c == m.MAV_CMD_REQUEST_MESSAGE and int(msg.param1) == m.MAVLINK_MSG_ID_GIMBAL_MANAGER_INFORMATION:
            p = self.world.params
            cap = (m.GIMBAL_MANAGER_CAP_FLAGS_HAS_PITCH_AXIS | m.GIMBAL_MANAGER_CAP_FLAGS_HAS_YAW_AXIS
                   | m.GIMBAL_MANAGER_CAP_FLAGS_HAS_YAW_FOLLOW)
            # limits in MAVLink signs: pitch up = -pitch down
            self._send("autopilot", "gimbal_manager_information_send", self._t_ms(), cap, GIMBAL_COMPID, 0.0, 0.0,
                       -p.pod_pitch_max_rad, -p.pod_pitch_min_rad, -math.pi, math.pi)
            self._ack("autopilot", msg, m.MAV_RESULT_ACCEPTED)
        elif c == m.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE:
            sysid, compid = int(msg.param1), int(msg.param2)
            if sysid == -2:
                sysid, compid = msg.get_srcSystem(), msg.get_srcComponent()
            if sysid >= 0:
                self.primary_control = (sysid, compid)
            elif sysid == -3 and self._in_control(msg):  # release control
                self.primary_control = (0, 0)
            self._ack("autopilot", msg, m.MAV_RESULT_ACCEPTED)
        elif c == m.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW:
            if not self._in_control(msg):
                self._ack("autopilot", msg, m.MAV_RESULT_DENIED)
                return
            rates = [abs(math.radians(r)) for r in (msg.param3, msg.param4) if math.isfinite(r)]
            flags = int(msg.param5) if math.isfinite(msg.param5) else 0
            self._set_angles(math.radians(msg.param1), math.radians(msg.param2), max(rates) if rates else math.inf,
                             flags)
            self._ack("autopilot", msg, m.MAV_RESULT_ACCEPTED)
        else:
            self._ack("autopilot", msg, m.MAV_RESULT_UNSUPPORTED)

    def _video_stream_information(self, msg: Any) -> None:
        m = mavlink
        v = self.video
        if v is None:
            self._ack("camera", msg, m.MAV_RESULT_UNSUPPORTED)
            return
        hfov_deg = int(round(math.degrees(self.world.pod_hfov_rad))) if v.hfov_deg <= 0 else int(round(v.hfov_deg))
        self._send("camera", "video_stream_information_send", 1, 1, m.VIDEO_STREAM_TYPE_TCP_MPEG,
                   m.VIDEO_STREAM_STATUS_FLAGS_RUNNING, float(v.frame_rate_hz), int(v.width_px), int(v.height_px), 0, 0,
                   hfov_deg, v.name.encode()[:32], v.uri.encode()[:160])
        self._ack("camera", msg, m.MAV_RESULT_ACCEPTED)

    def _set_angles(self, pitch_up: float, yaw_right: float, rate: float, flags: int = 0) -> None:
        if not (math.isfinite(pitch_up) and math.isfinite(yaw_right)):
            return
        m = mavlink
        in_vehicle = bool(flags & m.GIMBAL_MANAGER_FLAGS_YAW_IN_VEHICLE_FRAME)
        if not in_vehicle and flags & (m.GIMBAL_MANAGER_FLAGS_YAW_IN_EARTH_FRAME | m.GIMBAL_MANAGER_FLAGS_YAW_LOCK):
            yaw_ned = enu_to_ned_attitude(*self.world.uav_attitude_rad)[2]  # from north -> from the heading
            yaw_right = float(wrap_angle_rad(yaw_right - yaw_ned))
        pitch_d, yaw_l = mavlink_to_pod_angles(pitch_up, yaw_right)
        self._pitch_cmd = (pitch_d, yaw_l, rate)
        self._apply()

    def _zoom_hfov_rad(self, zoom_type: int, value: float) -> float | None:
        """The HFOV a MAV_CMD_SET_CAMERA_ZOOM asks for (None: a type or value we do not take)."""
        if not math.isfinite(value):
            return None
        if zoom_type == mavlink.ZOOM_TYPE_HORIZONTAL_FOV and value > 0:
            return math.radians(value)
        if zoom_type == mavlink.ZOOM_TYPE_RANGE and 0.0 <= value <= 100.0:
            zoom = self.world.scenario.mission.pod.zoom
            return float(zoom.hfov_max_rad * (zoom.hfov_min_rad / zoom.hfov_max_rad) ** (value / 100.0))
        return None

    def _camera_information(self) -> None:
        """CAMERA_INFORMATION: no definition file, basic zoom; optics unknown (NaN / 0)."""
        m = mavlink
        self._send("camera", "camera_information_send", self._t_ms(), list(b"auslun".ljust(32, b"\0")),
                   list(b"simulated pod".ljust(32, b"\0")), 0, math.nan, math.nan, math.nan, 0, 0, 0,
                   m.CAMERA_CAP_FLAGS_HAS_BASIC_ZOOM, 0, b"", GIMBAL_COMPID)

    def _gimbal_device_information(self) -> None:
        """GIMBAL_DEVICE_INFORMATION: pitch/yaw axes, limits in MAVLink signs."""
        m, p = mavlink, self.world.params
        cap = (m.GIMBAL_DEVICE_CAP_FLAGS_HAS_PITCH_AXIS | m.GIMBAL_DEVICE_CAP_FLAGS_HAS_YAW_AXIS
               | m.GIMBAL_DEVICE_CAP_FLAGS_HAS_YAW_FOLLOW)
        self._send("gimbal", "gimbal_device_information_send", self._t_ms(), b"auslun", b"simulated pod", b"", 0, 0,
                   0, cap, 0, 0.0, 0.0, -p.pod_pitch_max_rad, -p.pod_pitch_min_rad, -math.pi, math.pi, 0)

    def _apply(self) -> None:
        w = self.world
        pitch, yaw, hfov = w.pod_true
        rate = w.params.pod_max_rate_rad_s
        if self._pitch_cmd is not None:
            pitch, yaw, r = self._pitch_cmd
            rate = min(rate, r) if r > 0 else rate
        if self._hfov_cmd is not None:
            hfov = self._hfov_cmd
        w.command_pod(PodCommand(pitch, yaw, hfov, rate, laser_on=self._laser_on))

    def _navigation(self, msg: Any) -> None:
        if msg.coordinate_frame != mavlink.MAV_FRAME_LOCAL_OFFSET_NED or not math.isfinite(msg.yaw):
            log.debug("navigation in frame %d ignored", msg.coordinate_frame)
            return
        m = mavlink
        ignore_pos = msg.type_mask & (m.POSITION_TARGET_TYPEMASK_X_IGNORE | m.POSITION_TARGET_TYPEMASK_Y_IGNORE)
        vec = np.zeros(3) if ignore_pos else ned_to_enu_position(msg.x, msg.y, 0.0)
        heading = ned_to_enu_heading(msg.yaw)
        cmd = UsvCommand(self.world.t_s, vec, heading, 0.0, float(math.hypot(vec[0], vec[1])))
        self.world.send_navigation(cmd)
        self.navigation.append(ReceivedNavigation(self.world.t_s, int(msg.coordinate_frame), int(msg.type_mask),
                                                  float(msg.x), float(msg.y), float(msg.yaw), cmd))


__all__ = ["ReceivedNavigation", "SimulatedVehicle"]

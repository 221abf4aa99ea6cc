"""The simulated world behind a real MAVLink 2 endpoint: the vehicle side of :mod:`auslun_core.drivers.mavlink`.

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

Rates are in vehicle (simulated) time, so at ``speed`` N a message goes out N times as often per
wall second; the world steps every ``dt_s`` (10 Hz by default) and nothing is sent faster than
that, except the ArduPilot style's 20 Hz attitude (the held state again half a step later; a
message at the step rate or slower goes out at the steps only, stamped with its step's time).
The streamed messages have the defaults of ``vehicle_commands.DEFAULT_RATES_HZ`` (and
``ARDUPILOT_RATES_HZ``), which MAV_CMD_SET_MESSAGE_INTERVAL changes (``vehicle_commands``):

=============================  ======  =========  ============================================
message                        auslun  ardupilot  why this rate (Hz)
=============================  ======  =========  ============================================
ATTITUDE                       10      20         every world step; ArduPilot streams it at
                                                  20 Hz (SRx_EXTRA1)
ATTITUDE_QUATERNION            10      asked      the same attitude for GCSs that read
                                                  quaternions (MAVSDK); ArduPilot has it in
                                                  none of its stream groups
ODOMETRY                       10      10         the VIO pose the GCS pairs with each 10 Hz
                                                  camera frame (our GCS asks for 10 Hz too)
LOCAL_POSITION_NED             5       5          the same position again, for GCSs without
                                                  ODOMETRY (maps); a hover moves centimetres
GIMBAL_MANAGER_STATUS          5       5          who holds the gimbal, which changes only on
                                                  a CONFIGURE; the rate MAVLink suggests
GIMBAL_DEVICE_ATTITUDE_STATUS  10      20         the pod angles, every step (the GCS pairs
                                                  frames with them; ArduPilot: with ATTITUDE)
CAMERA_FOV_STATUS              2 + Δ   2 + Δ      the FOV and pointing; at once (at most each
                                                  step) while the pod turns or zooms (Δ)
CAMERA_SETTINGS                2 + Δ   2 + Δ      the zoom level; at once while it zooms (Δ)
=============================  ======  =========  ============================================

"Δ": also sent at the step where what it reports changed (the pod's true angles or HFOV, the
zoom level: the feedback's noise is no change), which restarts its period; only at the default
rate, an interval a GCS sets is that rate exactly.  The other messages are events:

=================================  ==============================================================
message                            when
=================================  ==============================================================
HEARTBEAT (each component)         1 Hz of wall time (a GCS's link timeout is wall time)
SYS_STATUS                         1 Hz of wall time, with the autopilot's heartbeat
NAMED_VALUE_INT ``pod_chi``        after each GIMBAL_DEVICE_ATTITUDE_STATUS (its at-command
                                   flags; the GCS takes them only when newer than its last
                                   command, which changes every frame while tracking); not in
                                   the ArduPilot style
DEBUG_FLOAT_ARRAY ``auslun_det``   one per camera frame (each step), empty ones too
DISTANCE_SENSOR / RANGEFINDER      one per laser return (``LASER_RATE``, 1 Hz)
NAMED_VALUE_FLOAT ``usv_range``,   one per datalink report (``DL_RATE``, 1 Hz), from the USV
NAMED_VALUE_INT ``usv_lidar``
COMMAND_ACK and answers            to each command or request (``vehicle_commands``,
                                   ``vehicle_info``)
=================================  ==============================================================

:attr:`SimulatedVehicle.sent_counts` counts what went out, by message name.

Time on the wire is the world's simulated time (``time_boot_ms = 1000 t``).  The USV's
heartbeat stops while the world has a datalink gap.  The camera sends the world's detections of
each frame as onboard detections (DEBUG_FLOAT_ARRAY ``auslun_det``, ``docs/mavlink.md``)
unless ``onboard_detections=False`` (when the GCS runs its own vision detector on the video);
:meth:`SimulatedVehicle.detector` gives them to a harness directly, and ``on_frame`` is called
in the vehicle thread after every tick (e.g. to render and stream the frame).  With ``video``
set, the camera advertises that stream (VIDEO_STREAM_INFORMATION).
:attr:`SimulatedVehicle.link_down` silences every component (link loss).  With ``signing``
every component signs, and unsigned, badly signed or replayed commands are dropped and
counted.  What the components do with the messages they receive is
:mod:`auslun_core.drivers.vehicle_sim.vehicle_commands`.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping
from typing import Any

from auslun_core.drivers.mavlink import (
    DETECTIONS_NAME,
    DIALECT,
    POD_CHI_NAME,
    USV_LIDAR_NAME,
    USV_RANGE_NAME,
    encode_detections,
    mavlink,
    mavutil,
)
from auslun_core.drivers.mavlink.frames import (
    enu_to_ned_attitude,
    enu_to_ned_position,
    euler_to_quat,
    pod_to_gimbal_status,
)
from auslun_core.drivers.mavlink.signing import MavlinkSigning
from auslun_core.drivers.vehicle_sim.vehicle_commands import (
    AUTOPILOT_COMPID,
    COMPONENT_IDS,
    GIMBAL_COMPID,
    STREAMED,
    UAV_SYSID,
    ReceivedNavigation,
    VehicleCommands,
    world_time_ms,
)
from auslun_core.drivers.video import VideoStreamInfo
from auslun_core.observation import Detection
from auslun_core.sim.scenario import FaultKind
from auslun_core.sim.world import World

log = logging.getLogger(__name__)

DISTANCE_SENSOR_MAX_CM = 65534  # uint16; 65535 is "unknown"
#: a change of the pod's true angles (rad) or HFOV (rad), or of the zoom level (%), beyond this
#: is a change for the messages sent on change (only rounding is below it)
CHANGE_EPS = 1e-9


class _SimDetector:
    """The world's detections as a :class:`~auslun_core.interfaces.DetectorDriver`."""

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
        autopilot: ``auslun`` (the zoom takes an HFOV) or ``ardupilot`` (ArduPilot with a SIYI
            pod: HFOV zoom DENIED, RANGE onto the zoom multiplier, zoomLevel in CAMERA_SETTINGS,
            a fixed CAMERA_FOV_STATUS hfov; :mod:`~auslun_core.drivers.vehicle_sim.vehicle_commands`).
        rates_hz: default rates (Hz of vehicle time, 0: only when asked) in place of the table's
            for these streamed messages, e.g. ``{"ODOMETRY": 0.0}`` for a vehicle without ODOMETRY.
        refused_intervals: streamed messages whose MAV_CMD_SET_MESSAGE_INTERVAL the vehicle
            refuses, with the MAV_RESULT it answers (they keep their default rate).
        signing: MAVLink 2 signing (None: none): every component signs what it sends, and what
            arrives unsigned, badly signed or replayed (a gimbal, zoom or USV navigation command
            too) is dropped before the components see it and counted in ``signing.counters``
            (:mod:`~auslun_core.drivers.mavlink.signing`; wall-clock timestamps, no file).
    """

    def __init__(self, world: World, device: str, *, dt_s: float = 0.1, speed: float = 1.0,
                 laser_messages: tuple[str, ...] = ("DISTANCE_SENSOR", "RANGEFINDER"),
                 onboard_detections: bool = True, on_frame: Callable[[World], None] | None = None,
                 video: VideoStreamInfo | None = None, autopilot: str = "auslun",
                 rates_hz: Mapping[str, float] | None = None, refused_intervals: Mapping[str, int] | None = None,
                 signing: MavlinkSigning | None = None) -> None:
        if not (dt_s > 0 and math.isfinite(dt_s)):
            raise ValueError(f"dt_s: must be a finite number > 0, got {dt_s!r}")
        if not (speed > 0 and math.isfinite(speed)):
            raise ValueError(f"speed: must be a finite number > 0, got {speed!r}")
        for arg, names in (("rates_hz", rates_hz), ("refused_intervals", refused_intervals)):
            unknown = sorted(set(names or ()) - STREAMED)
            if unknown:
                raise ValueError(f"{arg}: not streamed messages: {', '.join(unknown)} (streamed: "
                                 f"{', '.join(sorted(STREAMED))})")
        for name, hz in (rates_hz or {}).items():
            if not (math.isfinite(hz) and hz >= 0):
                raise ValueError(f"rates_hz[{name!r}]: must be a finite number >= 0, got {hz!r}")
        self.world = world
        self.dt_s = dt_s
        self.speed = speed
        self.laser_messages = laser_messages
        self.onboard_detections = onboard_detections
        self.on_frame = on_frame
        self.frames_sent = 0
        self._conn: Any = mavutil.mavlink_connection(device, source_system=UAV_SYSID, source_component=AUTOPILOT_COMPID,
                                                     dialect=DIALECT, autoreconnect=False)
        self.signing = signing
        if signing is not None:
            # the connection's own decoder checks what arrives, and signs as the autopilot (one
            # timestamp per stream: no second signer with the autopilot's ids)
            signing.install(self._conn)
        self._enc = {name: self._encoder(sysid, compid) for name, (sysid, compid) in COMPONENT_IDS.items()}
        self.link_down = False
        self.commands = VehicleCommands(world, self._send, video, autopilot)
        self.commands.default_rates_hz.update(rates_hz or {})
        self.commands.refused_intervals.update(refused_intervals or {})
        #: ArduPilot streams ATTITUDE (and the gimbal's attitude) at 20 Hz: between two world
        #: steps (10 Hz) the vehicle sends the held state once more, half a step later
        self.attitude_between_ticks = autopilot == "ardupilot"
        self._stream_t_s = world.t_s  # the vehicle time of what is being sent (half a step on between steps)
        self._between_steps = False  # sending the held state between two steps (ArduPilot's 20 Hz attitude)
        self._fov_sent: tuple[float, float, float] | None = None  # the pod's true state in the last CAMERA_FOV_STATUS
        self._zoom_sent: float | None = None  # the zoom level in the last CAMERA_SETTINGS
        #: messages sent, by name (what the vehicle put on the wire)
        self.sent_counts: dict[str, int] = {}
        self.frame: tuple[float, tuple[Detection, ...]] = (world.t_s, world.detections)
        self._laser_seq = 0
        self._datalink_seq = 0
        self._prev_pod = world.pod_true
        self._rates = (0.0, 0.0)  # pitch, yaw rates (rad/s, our signs)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="sim-vehicle", daemon=True)

    def _encoder(self, sysid: int, compid: int) -> Any:
        if self.signing is not None:
            if (sysid, compid) == (UAV_SYSID, AUTOPILOT_COMPID):
                return self._conn.mav
            return self.signing.mavlink(self._conn, sysid, compid)
        enc = mavlink.MAVLink(self._conn, srcSystem=sysid, srcComponent=compid)
        enc.robust_parsing = True
        return enc

    # ------------------------------------------------------------------ public
    @property
    def video(self) -> VideoStreamInfo | None:
        """The video stream the camera advertises (None: none)."""
        return self.commands.video

    @video.setter
    def video(self, info: VideoStreamInfo | None) -> None:
        self.commands.video = info

    @property
    def primary_control(self) -> tuple[int, int]:
        """(sysid, compid) holding the gimbal manager, (0, 0) for nobody."""
        return self.commands.primary_control

    @property
    def received(self) -> dict[str, Any]:
        """The last received message of each type."""
        return self.commands.received

    @property
    def navigation(self) -> deque[ReceivedNavigation]:
        """The navigation commands the USV received (the last 1000)."""
        return self.commands.navigation

    @property
    def local_port(self) -> int:
        return int(self._conn.port.getsockname()[1])

    @property
    def messages_sent(self) -> int:
        """MAVLink messages sent so far, all components together (each numbers its own in sequence)."""
        return sum(int(enc.total_packets_sent) for enc in self._enc.values())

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
        half_sent = not self.attitude_between_ticks
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= next_hb:
                next_hb = now + 1.0
                self._heartbeats()
            due = t0 + (ticks + 1) * self.dt_s / self.speed
            if now >= due:
                ticks += 1
                self._tick()
                half_sent = not self.attitude_between_ticks
                if time.monotonic() - due > 1.0:  # fell far behind: do not try to catch up
                    t0, ticks = time.monotonic(), 0
                continue
            # the attitude streams at twice the tick rate, half a step after each step (skipped
            # when the vehicle runs a whole step late: sending it just before the next step put
            # the GCS's clock half a step ahead of each frame, which the ArduPilot-style mission
            # is sensitive to, 545 s to handoff instead of 233 s in bench link)
            half_due = due - 0.5 * self.dt_s / self.speed
            if not half_sent and now >= half_due:
                half_sent = True
                self._stream_t_s = self.world.t_s + 0.5 * self.dt_s
                self._between_steps = True
                try:
                    self._send_attitudes(self._t_ms() + int(round(500 * self.dt_s)))
                finally:
                    self._between_steps = False
                continue
            next_event = due if half_sent else half_due
            try:
                msg = self._conn.recv_match(blocking=True, timeout=min(next_event - now, next_hb - now, 0.05))
            except OSError as exc:
                log.debug("receive failed: %s", exc)
                time.sleep(0.01)
                continue
            while msg is not None:
                try:
                    if not self.link_down:
                        self.commands.handle(msg)
                except Exception:
                    log.exception("sim vehicle failed on %s", msg.get_type())
                try:
                    msg = self._conn.recv_match(blocking=False)
                except OSError:
                    msg = None

    def _send(self, who: str, method: str, *args: Any) -> bool:
        """Send one message from component ``who``; False while the link is down."""
        if self.link_down:
            return False
        name = method.removesuffix("_send").upper()
        self.sent_counts[name] = self.sent_counts.get(name, 0) + 1
        try:
            getattr(self._enc[who], method)(*args)
        except OSError as exc:
            log.debug("send failed: %s", exc)
        return True

    def _stream(self, who: str, method: str, *args: Any, changed: bool = False) -> bool:
        """Send a streamed message if it is due now (its rate, an interval a GCS set, a request,
        or ``changed`` for one sent on change; ``VehicleCommands.stream_due``); True if it was."""
        name = method.removesuffix("_send").upper()
        assert name in STREAMED, name
        if self._between_steps:  # only what streams faster than the steps goes out between them, so
            period = self.commands.interval_s(name)  # a message at the step rate carries its step's time
            if period is None or period >= self.dt_s - 1e-6:
                return False
        if self.link_down or not self.commands.stream_due(name, self._stream_t_s, changed):
            return False
        return self._send(who, method, *args)

    def _t_ms(self) -> int:
        return world_time_ms(self.world)

    def _heartbeats(self) -> None:
        m = mavlink
        active = m.MAV_STATE_ACTIVE
        ap = m.MAV_AUTOPILOT_ARDUPILOTMEGA if self.commands.autopilot == "ardupilot" else m.MAV_AUTOPILOT_GENERIC
        # hovering: armed, guided, in a custom mode (ArduCopter's LOITER, 5, for the ArduPilot style)
        base = (m.MAV_MODE_FLAG_SAFETY_ARMED | m.MAV_MODE_FLAG_GUIDED_ENABLED | m.MAV_MODE_FLAG_STABILIZE_ENABLED
                | m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
        custom = 5 if self.commands.autopilot == "ardupilot" else 0
        self._send("autopilot", "heartbeat_send", m.MAV_TYPE_QUADROTOR, ap, base, custom, active)
        self._send("gimbal", "heartbeat_send", m.MAV_TYPE_GIMBAL, m.MAV_AUTOPILOT_INVALID, 0, 0, active)
        self._send("camera", "heartbeat_send", m.MAV_TYPE_CAMERA, m.MAV_AUTOPILOT_INVALID, 0, 0, active)
        self._send("rangefinder", "heartbeat_send", m.MAV_TYPE_GENERIC, m.MAV_AUTOPILOT_INVALID, 0, 0, active)
        if not self.world.fault_active(FaultKind.DATALINK_GAP):
            self._send("usv", "heartbeat_send", m.MAV_TYPE_SURFACE_BOAT, m.MAV_AUTOPILOT_GENERIC, 0, 0, active)
        self.commands.info.sys_status()

    def _send_attitudes(self, t_ms: int) -> Any:
        """ATTITUDE, ATTITUDE_QUATERNION and GIMBAL_DEVICE_ATTITUDE_STATUS (with the pod's chi
        flags after it) of the world as it is now, those that are due, stamped ``t_ms``; the
        gimbal's quaternion (the camera's FOV status uses it too)."""
        w, m = self.world, mavlink
        att_enu = w.uav_attitude_rad
        roll, pitch_up, yaw_ned = enu_to_ned_attitude(*att_enu)
        q = euler_to_quat(roll, pitch_up, yaw_ned)
        self._stream("autopilot", "attitude_send", t_ms, roll, pitch_up, yaw_ned, 0.0, 0.0, 0.0)
        self._stream("autopilot", "attitude_quaternion_send", t_ms, *q, 0.0, 0.0, 0.0)
        # gimbal device: body-relative feedback -> horizon pitch, vehicle-frame yaw quaternion
        fb = w.pod_feedback
        gq = pod_to_gimbal_status(fb.pitch_rad, fb.yaw_rad, att_enu)
        sent = self._stream("gimbal", "gimbal_device_attitude_status_send", 0, 0, t_ms,
                            m.GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME, gq, 0.0, -self._rates[0], -self._rates[1], 0,
                            0.0, 0.0, 0)  # gimbal_device_id: 0 for a gimbal device with its own component id
        if sent and self.commands.autopilot != "ardupilot":  # our own extension: ArduPilot sends no chi flags
            chi = int(fb.at_pitch) | int(fb.at_yaw) << 1 | int(fb.at_zoom) << 2  # the pod's own at-command flags
            self._send("gimbal", "named_value_int_send", t_ms, POD_CHI_NAME.encode(), chi)
        return gq

    def _tick(self) -> None:
        w = self.world
        self.commands.on_tick(self.dt_s)
        w.advance(self.dt_s)
        self._stream_t_s = w.t_s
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
        self._stream("autopilot", "odometry_send", int(round(w.t_s * 1e6)), m.MAV_FRAME_LOCAL_NED,
                     m.MAV_FRAME_BODY_FRD, x, y, z, q, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, nan21, nan21, 0,
                     m.MAV_ESTIMATOR_TYPE_VIO, 100)
        self._stream("autopilot", "local_position_ned_send", t_ms, x, y, z, 0.0, 0.0, 0.0)
        self._stream("autopilot", "gimbal_manager_status_send", t_ms, 0, GIMBAL_COMPID, *self.primary_control, 0, 0)
        gq = self._send_attitudes(t_ms)
        fb = w.pod_feedback
        cam = self.commands
        fov_hfov = cam.lens.hfov_wide_rad if cam.autopilot == "ardupilot" else fb.hfov_rad  # ArduPilot: CAMx_HFOV
        vfov = 2 * math.atan(math.tan(fov_hfov / 2) / w.scenario.mission.pod.aspect_ratio)
        unknown = 0x7FFFFFFF  # INT32_MAX: no geodetic position (GNSS-denied)
        # on change: the pod turned or zoomed (its true state: the feedback's noise is no change)
        pod = w.pod_true
        moved = self._fov_sent is None or any(abs(a - b) > CHANGE_EPS for a, b in zip(pod, self._fov_sent, strict=True))
        if self._stream("camera", "camera_fov_status_send", t_ms, unknown, unknown, unknown, unknown, unknown, unknown,
                        gq, math.degrees(fov_hfov), math.degrees(vfov), 0, changed=moved):
            self._fov_sent = pod
        level = cam.zoom_level_percent()
        zoomed = self._zoom_sent is None or abs(level - self._zoom_sent) > CHANGE_EPS
        if self._stream("camera", "camera_settings_send", t_ms, m.CAMERA_MODE_VIDEO, level, math.nan, changed=zoomed):
            self._zoom_sent = level
        if self.onboard_detections:
            self._send("camera", "debug_float_array_send", int(round(w.t_s * 1e6)), DETECTIONS_NAME.encode(),
                       0, encode_detections(w.detections, self.frames_sent))  # array_id: the instance
            self.frames_sent += 1
        # laser return
        la = w.laser_arrival
        if la is not None and la.seq != self._laser_seq:
            self._laser_seq = la.seq
            r = max(la.range_m, 0.0)
            cm = int(round(r * 100))
            if "DISTANCE_SENSOR" in self.laser_messages and cm <= DISTANCE_SENSOR_MAX_CM:
                # boresighted with the camera: its orientation in the body frame (FRD) is the pod's;
                # the variance cannot say a metre-level sigma (the field tops out at 6 cm): unknown
                pod_fb = w.pod_feedback
                q_laser = euler_to_quat(0.0, -pod_fb.pitch_rad, -pod_fb.yaw_rad)
                beam = math.degrees(2 * w.params.laser_beam_half_angle_rad)
                self._send("rangefinder", "distance_sensor_send", t_ms, 1, DISTANCE_SENSOR_MAX_CM + 1, cm,
                           m.MAV_DISTANCE_SENSOR_LASER, 0, m.MAV_SENSOR_ROTATION_CUSTOM, 255, beam, beam, q_laser)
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


__all__ = ["DISTANCE_SENSOR_MAX_CM", "ReceivedNavigation", "SimulatedVehicle"]

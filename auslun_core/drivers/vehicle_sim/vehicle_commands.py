"""What the simulated vehicle's components do with the messages they receive (the GCS's commands).

:class:`VehicleCommands` is the receive side of
:class:`~auslun_core.drivers.vehicle_sim.mavlink_vehicle.SimulatedVehicle`: it turns the
messages addressed to the vehicle's components (the table of :data:`COMPONENT_IDS`) into pod
and USV commands of the :class:`~auslun_core.sim.world.World` and answers through the vehicle's
``send(component, encoder method, *args)``.

The streamed messages (:data:`STREAMED`) go out at the default rates of :data:`DEFAULT_RATES_HZ`
(:data:`ARDUPILOT_RATES_HZ` for the ArduPilot style; the table and its reasons are in
:mod:`~auslun_core.drivers.vehicle_sim.mavlink_vehicle`), in vehicle time.
MAV_CMD_SET_MESSAGE_INTERVAL is honoured for them: an interval sets the rate (at most the rate
the vehicle produces them: its step, 20 Hz for the ArduPilot attitude; a period that is not a
whole number of steps keeps its average rate), -1 stops them, 0 restores the default; any other
message is UNSUPPORTED (and those of :attr:`VehicleCommands.refused_intervals` get the result
given there).  MAV_CMD_REQUEST_MESSAGE for a streamed message, sent to the component that
streams it, sends one at the next step.
The gimbal manager accepts pitch/yaw from whoever holds primary control (anyone before a
CONFIGURE), as GIMBAL_MANAGER_SET_PITCHYAW, MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW and
GIMBAL_MANAGER_SET_ATTITUDE (the pitch and yaw of its quaternion), and reads the rates as the slew
limit.  Rates alone (NaN angles, or a NaN quaternion) are rate control: the pod turns at those
rates until the next command (0 holds it where it is).  GIMBAL_MANAGER_FLAGS_NEUTRAL or RETRACT
(the pod has no retracted position) points it level along the nose.  Yaw is relative to
the vehicle heading unless the flags say GIMBAL_MANAGER_FLAGS_YAW_IN_EARTH_FRAME (or the legacy
YAW_LOCK without YAW_IN_VEHICLE_FRAME): then it is from north and the current heading is
subtracted.  The camera's zoom takes ZOOM_TYPE_HORIZONTAL_FOV (degrees) and ZOOM_TYPE_RANGE
(0-100 %, log-linear in HFOV from the pod's widest at 0 % to its narrowest at 100 %:
``hfov = hfov_max * (hfov_min / hfov_max) ** (range / 100)``).  With ``autopilot="ardupilot"``
it behaves as ArduPilot's AP_Camera with a SIYI pod does: HORIZONTAL_FOV DENIED, RANGE
linear in the zoom multiplier (in tenths, truncated), CONTINUOUS accepted, the actual zoom in
CAMERA_SETTINGS.zoomLevel and a CAMERA_FOV_STATUS hfov fixed at the lens's widest (ArduPilot's
CAMx_HFOV parameter); GIMBAL_MANAGER_SET_PITCHYAW with angles and rates both set is ignored
(angles alone move the pod at its own top rate), the yaw is earth-frame only with
GIMBAL_MANAGER_FLAGS_YAW_LOCK (YAW_IN_EARTH_FRAME alone is body-frame, as AP_Mount reads it;
MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW takes degrees and its flags in param5), the heartbeat says
MAV_AUTOPILOT_ARDUPILOTMEGA, and ATTITUDE and the gimbal's attitude stream at 20 Hz (the vehicle
sends the world's state again half a step after each 10 Hz step).  With a video stream to advertise
(``video``), the camera answers MAV_CMD_REQUEST_MESSAGE for VIDEO_STREAM_INFORMATION (269) with
the stream's type, URI field and encoding (H.264 over MPEG-TS/UDP, RTP or RTSP, see
:mod:`auslun_core.drivers.video.uri`); without it the request is UNSUPPORTED.  Every command addressed to one of
the components is acknowledged by it (MAV_RESULT_UNSUPPORTED when it does not know it), so a
GCS probing the components (MAVSDK asks each for AUTOPILOT_VERSION, CAMERA_INFORMATION, ...) is
not left waiting for timeouts; broadcasts are answered by the autopilot only.  The laser switch
arrives as NAMED_VALUE_INT ``laser_on``; the USV takes SET_POSITION_TARGET_LOCAL_NED in
MAV_FRAME_LOCAL_OFFSET_NED (``docs/mavlink.md``, "USV datalink").
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from auslun_core.drivers.mavlink import LASER_ON_NAME, mavlink, message_name
from auslun_core.drivers.mavlink.frames import (
    enu_to_ned_attitude,
    mavlink_to_pod_angles,
    ned_to_enu_heading,
    ned_to_enu_position,
    quat_to_euler,
)
from auslun_core.drivers.vehicle_sim.vehicle_info import VehicleInfo
from auslun_core.drivers.video import VideoStreamInfo
from auslun_core.frames import wrap_angle_rad
from auslun_core.lens import LensModel, pinhole_lens
from auslun_core.observation import PodCommand, UsvCommand
from auslun_core.sim.world import World

log = logging.getLogger(__name__)

UAV_SYSID = 1
USV_SYSID = 2
AUTOPILOT_COMPID = int(mavlink.MAV_COMP_ID_AUTOPILOT1)
GIMBAL_COMPID = int(mavlink.MAV_COMP_ID_GIMBAL)
CAMERA_COMPID = int(mavlink.MAV_COMP_ID_CAMERA)
RANGEFINDER_COMPID = int(mavlink.MAV_COMP_ID_PERIPHERAL)
USV_COMPID = int(mavlink.MAV_COMP_ID_AUTOPILOT1)
#: (sysid, compid) of each component of the simulated vehicle, by the name ``send`` takes.
COMPONENT_IDS: dict[str, tuple[int, int]] = {
    "autopilot": (UAV_SYSID, AUTOPILOT_COMPID), "gimbal": (UAV_SYSID, GIMBAL_COMPID),
    "camera": (UAV_SYSID, CAMERA_COMPID), "rangefinder": (UAV_SYSID, RANGEFINDER_COMPID),
    "usv": (USV_SYSID, USV_COMPID)}

#: ``send(component, encoder method, *args)``: a message from one of :data:`COMPONENT_IDS`.
Send = Callable[..., object]


def world_time_ms(world: World) -> int:
    """The world's simulated time as MAVLink's ``time_boot_ms`` (uint32 wraps)."""
    return int(round(world.t_s * 1e3)) & 0xFFFFFFFF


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


#: the simulated vehicle's behaviours: ``auslun`` (the zoom takes an HFOV) and ``ardupilot``
#: (ArduPilot with a SIYI pod: HFOV refused, RANGE onto the multiplier, CAMERA_SETTINGS.zoomLevel,
#: a fixed CAMERA_FOV_STATUS hfov)
AUTOPILOTS = ("auslun", "ardupilot")


def pod_lens(world: World, zoom_step: float = 0.0) -> LensModel:
    """The simulated pod's zoom as a lens record: the mission pod's own lens where it names one
    (``pod.lens``, e.g. ``sim-vehicle --lens siyi_zr10``; ``zoom_step`` where the record has none),
    else its widest HFOV at 1x and the multiplier of its narrowest (a pinhole zoom:
    tan(wide / 2) / tan(narrow / 2), 30x for the paper's pod)."""
    pod = world.scenario.mission.pod
    if pod.lens is not None:
        return pod.lens if pod.lens.zoom_step else dataclasses.replace(pod.lens, zoom_step=zoom_step)
    return pinhole_lens("simulated pod", pod.zoom.hfov_max_rad, pod.zoom.hfov_min_rad, zoom_step=zoom_step)


#: The default rate (Hz of vehicle time; 0: only when asked) of each message the vehicle
#: streams, whose rate MAV_CMD_SET_MESSAGE_INTERVAL sets; the reasons are in the table of
#: :mod:`~auslun_core.drivers.vehicle_sim.mavlink_vehicle`.
DEFAULT_RATES_HZ: dict[str, float] = {
    "ATTITUDE": 10.0, "ATTITUDE_QUATERNION": 10.0, "ODOMETRY": 10.0, "LOCAL_POSITION_NED": 5.0,
    "GIMBAL_MANAGER_STATUS": 5.0, "GIMBAL_DEVICE_ATTITUDE_STATUS": 10.0, "CAMERA_FOV_STATUS": 2.0,
    "CAMERA_SETTINGS": 2.0}
#: The ArduPilot style's: ATTITUDE and the gimbal's attitude at 20 Hz (between two 10 Hz world
#: steps the vehicle sends the held state once more), ATTITUDE_QUATERNION only when asked (it is
#: in none of ArduPilot's SRx_ stream groups).
ARDUPILOT_RATES_HZ: dict[str, float] = {**DEFAULT_RATES_HZ, "ATTITUDE": 20.0, "ATTITUDE_QUATERNION": 0.0,
                                        "GIMBAL_DEVICE_ATTITUDE_STATUS": 20.0}
#: The messages the vehicle streams.
STREAMED = frozenset(DEFAULT_RATES_HZ)
#: Streamed at their default rate and also at once on a change of what they report (at most
#: once per world step); not under an interval a GCS set, which is that rate exactly.
ON_CHANGE = frozenset({"CAMERA_FOV_STATUS", "CAMERA_SETTINGS"})
#: The component each streamed message comes from (MAV_CMD_REQUEST_MESSAGE for one of them,
#: sent to that component, is answered at the next step).
STREAM_COMPONENT: dict[str, str] = dict.fromkeys(STREAMED, "autopilot") | {
    "GIMBAL_DEVICE_ATTITUDE_STATUS": "gimbal", "CAMERA_FOV_STATUS": "camera", "CAMERA_SETTINGS": "camera"}


class VehicleCommands:
    """The vehicle's components acting on received messages (see the module docstring).

    Args:
        world: the simulated world the commands go to.
        send: ``send(component, encoder method, *args)`` (dropped while the link is down).
        video: the camera's video stream to advertise, None: none.

    Attributes:
        primary_control: (sysid, compid) holding the gimbal manager, (0, 0) for nobody.
        received: the last message of each type.
        navigation: the navigation commands the USV received (the last 1000).
    """

    def __init__(self, world: World, send: Send, video: VideoStreamInfo | None = None,
                 autopilot: str = "auslun") -> None:
        if autopilot not in AUTOPILOTS:
            raise ValueError(f"autopilot: must be one of {', '.join(AUTOPILOTS)}, got {autopilot!r}")
        self.world = world
        self._send = send
        self.video = video
        self.autopilot = autopilot
        self.lens = pod_lens(world, zoom_step=0.1 if autopilot == "ardupilot" else 0.0)
        #: parameters, mission lists, version, home, MAVFTP and status (what a GCS asks first)
        self.info = VehicleInfo(world, send, self.lens, UAV_SYSID)
        self.ignored_pitchyaw = 0  # ardupilot: SET_PITCHYAW with angles and rates together
        self.primary_control: tuple[int, int] = (0, 0)
        self.received: dict[str, Any] = {}
        self.received_commands: dict[int, Any] = {}  # the last COMMAND_LONG of each command id
        self.navigation: deque[ReceivedNavigation] = deque(maxlen=1000)
        self._pitch_cmd: tuple[float, float, float] | None = None  # pitch down, yaw left, rate (rad, rad/s)
        self._rate_cmd: tuple[float, float] | None = None  # rate control: pitch down, yaw left (rad/s)
        #: the default rate of each streamed message (Hz of vehicle time, 0: only when asked)
        self.default_rates_hz = dict(ARDUPILOT_RATES_HZ if autopilot == "ardupilot" else DEFAULT_RATES_HZ)
        #: MAV_CMD_SET_MESSAGE_INTERVAL: message name -> interval (s; < 0: not sent)
        self.intervals: dict[str, float] = {}
        #: streamed messages whose SET_MESSAGE_INTERVAL is refused with this MAV_RESULT (as a
        #: vehicle that cannot change them does); they keep their default rate
        self.refused_intervals: dict[str, int] = {}
        self._next_due_s: dict[str, float] = {}  # vehicle time each streamed message is next due at
        self._requested: set[str] = set()  # MAV_CMD_REQUEST_MESSAGE: sent at the next step whatever the rate
        self._hfov_cmd: float | None = None
        self._laser_on = False

    def _t_ms(self) -> int:
        return world_time_ms(self.world)

    def on_tick(self, dt_s: float) -> None:
        """Before each world step: rate control moves the set-point on at the commanded rates."""
        if self._rate_cmd is None:
            return
        pitch, yaw, _ = self.world.pod_true
        rp, ry = self._rate_cmd
        # the set-point one step ahead: each axis moves its own rate times the step (the world's pod
        # has one slew limit, the larger of the two rates, which neither step exceeds)
        self._pitch_cmd = (pitch + rp * dt_s, float(wrap_angle_rad(yaw + ry * dt_s)), max(abs(rp), abs(ry), 1e-6))
        self._apply()

    def _ack(self, who: str, msg: Any, result: int) -> None:
        self._send(who, "command_ack_send", msg.command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent())

    def handle(self, msg: Any) -> None:
        """Act on one received message (in the vehicle thread)."""
        mtype = msg.get_type()
        if mtype == "BAD_DATA":
            return
        self.received[mtype] = msg
        if mtype == "COMMAND_LONG":
            self.received_commands[int(msg.command)] = msg
        if self.info.handle(msg):
            return
        if mtype == "COMMAND_LONG":
            self._command_long(msg)
        elif mtype == "GIMBAL_MANAGER_SET_PITCHYAW":
            if msg.target_system == UAV_SYSID and msg.target_component in (0, AUTOPILOT_COMPID):
                both = all(math.isfinite(v) for v in (msg.pitch, msg.yaw, msg.pitch_rate, msg.yaw_rate))
                if self.autopilot == "ardupilot" and both:
                    self.ignored_pitchyaw += 1  # ArduPilot ignores angles and rates given together
                elif self._in_control(msg):
                    if not self._flag_pose(int(msg.flags)) and not self._rates_only(
                            msg.pitch, msg.yaw, msg.pitch_rate, msg.yaw_rate):
                        rates = [abs(r) for r in (msg.pitch_rate, msg.yaw_rate) if math.isfinite(r)]
                        self._set_angles(msg.pitch, msg.yaw, max(rates) if rates else math.inf, int(msg.flags))
        elif mtype == "GIMBAL_MANAGER_SET_ATTITUDE":
            if msg.target_system == UAV_SYSID and msg.target_component in (0, AUTOPILOT_COMPID):
                if not self._in_control(msg) or self._flag_pose(int(msg.flags)):
                    pass
                elif all(math.isfinite(v) for v in msg.q) and any(msg.q):
                    _, pitch_up, yaw_right = quat_to_euler(msg.q)
                    rates = [abs(r) for r in (msg.angular_velocity_y, msg.angular_velocity_z) if math.isfinite(r)]
                    self._set_angles(pitch_up, yaw_right, max(rates) if rates else math.inf, int(msg.flags))
                else:  # no attitude: the angular velocities alone are rate control
                    self._rates_only(math.nan, math.nan, msg.angular_velocity_y, msg.angular_velocity_z)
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
            refused = m.MAV_RESULT_DENIED if self.autopilot == "ardupilot" else m.MAV_RESULT_UNSUPPORTED
            self._ack("camera", msg, refused if hfov is None else m.MAV_RESULT_ACCEPTED)
        elif c == m.MAV_CMD_SET_MESSAGE_INTERVAL and tgt[1] in (AUTOPILOT_COMPID, CAMERA_COMPID):
            self._ack("autopilot" if tgt[1] == AUTOPILOT_COMPID else "camera", msg, self._message_interval(msg))
        elif (c == m.MAV_CMD_REQUEST_MESSAGE and math.isfinite(msg.param1)
              and int(msg.param1) == m.MAVLINK_MSG_ID_VIDEO_STREAM_INFORMATION
              and (tgt[1] == CAMERA_COMPID or (tgt[1] == 0 and self.video is not None))):
            self._video_stream_information(msg)
        elif tgt[1] == CAMERA_COMPID:
            if requested == m.MAVLINK_MSG_ID_CAMERA_INFORMATION or c == m.MAV_CMD_REQUEST_CAMERA_INFORMATION:
                self._ack("camera", msg, m.MAV_RESULT_ACCEPTED)
                self._camera_information()
            else:
                self._ack("camera", msg, self._request_streamed("camera", requested))
        elif tgt[1] == GIMBAL_COMPID:
            if requested == m.MAVLINK_MSG_ID_GIMBAL_DEVICE_INFORMATION:
                self._ack("gimbal", msg, m.MAV_RESULT_ACCEPTED)
                self._gimbal_device_information()
            else:
                self._ack("gimbal", msg, self._request_streamed("gimbal", requested))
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
            if not self._flag_pose(flags) and not self._rates_only(
                    msg.param1, msg.param2, math.radians(msg.param3), math.radians(msg.param4)):
                self._set_angles(math.radians(msg.param1), math.radians(msg.param2),
                                 max(rates) if rates else math.inf, flags)
            self._ack("autopilot", msg, m.MAV_RESULT_ACCEPTED)
        elif tgt[1] in (0, AUTOPILOT_COMPID) and c in (m.MAV_CMD_REQUEST_MESSAGE, m.MAV_CMD_GET_HOME_POSITION,
                                                       m.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES):
            wanted = {m.MAV_CMD_GET_HOME_POSITION: m.MAVLINK_MSG_ID_HOME_POSITION,
                      m.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: m.MAVLINK_MSG_ID_AUTOPILOT_VERSION}.get(c, requested)
            known = wanted is not None and self.info.request(int(wanted))
            if not known and c == m.MAV_CMD_REQUEST_MESSAGE:
                self._ack("autopilot", msg, self._request_streamed("autopilot", requested))
            else:
                self._ack("autopilot", msg, m.MAV_RESULT_ACCEPTED if known else m.MAV_RESULT_UNSUPPORTED)
        else:
            self._ack("autopilot", msg, m.MAV_RESULT_UNSUPPORTED)

    def _video_stream_information(self, msg: Any) -> None:
        m = mavlink
        v = self.video
        if v is None:
            self._ack("camera", msg, m.MAV_RESULT_UNSUPPORTED)
            return
        hfov_deg = int(round(math.degrees(self.world.pod_hfov_rad))) if v.hfov_deg <= 0 else int(round(v.hfov_deg))
        self._send("camera", "video_stream_information_send", 1, 1, int(v.stream_type),
                   m.VIDEO_STREAM_STATUS_FLAGS_RUNNING, float(v.frame_rate_hz), int(v.width_px), int(v.height_px),
                   int(v.bitrate_bps), 0, hfov_deg, v.name.encode()[:32], v.uri.encode()[:160], v.mavlink_encoding)
        self._ack("camera", msg, m.MAV_RESULT_ACCEPTED)

    def _request_streamed(self, who: str, message_id: int | None) -> int:
        """MAV_CMD_REQUEST_MESSAGE for a streamed message of component ``who``: sent at the next
        step (ACCEPTED); UNSUPPORTED for any other."""
        m = mavlink
        name = m.mavlink_map[message_id].msgname if message_id in m.mavlink_map else None
        if name not in STREAMED or STREAM_COMPONENT[name] != who:
            return int(m.MAV_RESULT_UNSUPPORTED)
        self._requested.add(name)
        return int(m.MAV_RESULT_ACCEPTED)

    def _message_interval(self, msg: Any) -> int:
        """MAV_CMD_SET_MESSAGE_INTERVAL: param1 message id, param2 interval (us; -1 off, 0 default)."""
        m = mavlink
        if not (math.isfinite(msg.param1) and math.isfinite(msg.param2)):
            return int(m.MAV_RESULT_DENIED)
        name = m.mavlink_map[int(msg.param1)].msgname if int(msg.param1) in m.mavlink_map else None
        if name not in STREAMED:
            return int(m.MAV_RESULT_UNSUPPORTED)
        if name in self.refused_intervals:
            return int(self.refused_intervals[name])
        us = float(msg.param2)
        if us == 0:
            self.intervals.pop(name, None)
        elif us < 0:
            self.intervals[name] = -1.0
        else:
            self.intervals[name] = us / 1e6
        self._next_due_s.pop(name, None)  # the new rate starts at the next step
        return int(m.MAV_RESULT_ACCEPTED)

    def interval_s(self, name: str) -> float | None:
        """The period of streamed message ``name`` now (s of vehicle time; None: not streamed):
        the interval a GCS set, else the default rate's."""
        asked = self.intervals.get(name)
        if asked is not None:
            return None if asked < 0 else asked
        hz = self.default_rates_hz[name]
        return 1.0 / hz if hz > 0 else None

    def stream_due(self, name: str, t_s: float, changed: bool = False) -> bool:
        """Whether streamed message ``name`` goes out at vehicle time ``t_s`` (and if so, it is
        counted as sent): requested, due by its period (the schedule keeps the average rate when
        the period is not a whole number of steps, at most one message per call), or, for an
        :data:`ON_CHANGE` message at its default rate, ``changed``."""
        if name in self._requested:
            self._requested.discard(name)
            self._schedule(name, t_s)
            return True
        period = self.interval_s(name)
        if period is None:
            return False
        due = self._next_due_s.get(name)
        if (changed and name in ON_CHANGE and name not in self.intervals) or due is None \
                or t_s >= due - 1e-6:
            self._schedule(name, t_s)
            return True
        return False

    def _schedule(self, name: str, t_s: float) -> None:
        """``name`` went out at ``t_s``: the next one is due a period after the one scheduled
        (a period after ``t_s`` when that is past or the message went out off schedule)."""
        period = self.interval_s(name)
        if period is None:
            self._next_due_s.pop(name, None)
            return
        due = self._next_due_s.get(name)
        nxt = (due if due is not None and t_s >= due - 1e-6 else t_s) + period
        self._next_due_s[name] = nxt if nxt > t_s + 1e-6 else t_s + period

    def _flag_pose(self, flags: int) -> bool:
        """NEUTRAL or RETRACT: the pod level along the nose (no retracted position); True if so."""
        m = mavlink
        if not flags & (m.GIMBAL_MANAGER_FLAGS_NEUTRAL | m.GIMBAL_MANAGER_FLAGS_RETRACT):
            return False
        self._rate_cmd = None
        self._pitch_cmd = (0.0, 0.0, math.inf)
        self._apply()
        return True

    def _rates_only(self, pitch: float, yaw: float, pitch_rate_up: float, yaw_rate_right: float) -> bool:
        """Rate control when no angle is given and a rate is (MAVLink signs: up, right; rad/s);
        True if it was that."""
        if math.isfinite(pitch) or math.isfinite(yaw) or not (math.isfinite(pitch_rate_up)
                                                               or math.isfinite(yaw_rate_right)):
            return False
        rp = -pitch_rate_up if math.isfinite(pitch_rate_up) else 0.0  # our pitch is down, our yaw left
        ry = -yaw_rate_right if math.isfinite(yaw_rate_right) else 0.0
        if rp == 0.0 and ry == 0.0:
            pitch_now, yaw_now, _ = self.world.pod_true
            self._rate_cmd = None
            self._pitch_cmd = (pitch_now, yaw_now, math.inf)  # stop where it is
            self._apply()
        else:
            self._rate_cmd = (rp, ry)
        return True

    def _set_angles(self, pitch_up: float, yaw_right: float, rate: float, flags: int = 0) -> None:
        if not (math.isfinite(pitch_up) and math.isfinite(yaw_right)):
            return
        self._rate_cmd = None  # angles end rate control
        m = mavlink
        if self.autopilot == "ardupilot":  # AP_Mount: earth-frame yaw with YAW_LOCK only, whatever else is set
            earth = bool(flags & m.GIMBAL_MANAGER_FLAGS_YAW_LOCK)
        else:
            earth = not flags & m.GIMBAL_MANAGER_FLAGS_YAW_IN_VEHICLE_FRAME and bool(
                flags & (m.GIMBAL_MANAGER_FLAGS_YAW_IN_EARTH_FRAME | m.GIMBAL_MANAGER_FLAGS_YAW_LOCK))
        if earth:
            yaw_ned = enu_to_ned_attitude(*self.world.uav_attitude_rad)[2]  # from north -> from the heading
            yaw_right = float(wrap_angle_rad(yaw_right - yaw_ned))
        pitch_d, yaw_l = mavlink_to_pod_angles(pitch_up, yaw_right)
        self._pitch_cmd = (pitch_d, yaw_l, rate)
        self._apply()

    def _zoom_hfov_rad(self, zoom_type: int, value: float) -> float | None:
        """The HFOV a MAV_CMD_SET_CAMERA_ZOOM asks for (None: a type or value we do not take)."""
        if not math.isfinite(value):
            return None
        if self.autopilot == "ardupilot":
            return self._ardupilot_zoom_hfov_rad(zoom_type, value)
        if zoom_type == mavlink.ZOOM_TYPE_HORIZONTAL_FOV and value > 0:
            return math.radians(value)
        if zoom_type == mavlink.ZOOM_TYPE_RANGE and 0.0 <= value <= 100.0:
            zoom = self.world.scenario.mission.pod.zoom
            return float(zoom.hfov_max_rad * (zoom.hfov_min_rad / zoom.hfov_max_rad) ** (value / 100.0))
        return None

    def _ardupilot_zoom_hfov_rad(self, zoom_type: int, value: float) -> float | None:
        """ArduPilot's AP_Camera with a SIYI pod: RANGE maps linearly onto the zoom multiplier
        (1 to the lens's maximum), sent to the camera in tenths (truncated); CONTINUOUS zooms
        in (+1) or out (-1) until a 0 stops it where it is; every other type is refused."""
        lens = self.lens
        if zoom_type == mavlink.ZOOM_TYPE_RANGE and 0.0 <= value <= 100.0:
            z = math.floor(10.0 * lens.zoom_for_percent(value) + 1e-9) / 10.0
            return lens.hfov_for_zoom(max(z, 1.0))
        if zoom_type == mavlink.ZOOM_TYPE_CONTINUOUS:
            if value > 0:
                return lens.hfov_narrow_rad
            if value < 0:
                return lens.hfov_wide_rad
            return float(self.world.pod_feedback.hfov_rad)  # stop where it is
        return None

    def zoom_level_percent(self) -> float:
        """CAMERA_SETTINGS.zoomLevel: the pod's zoom now, as a percent of its range."""
        return float(self.lens.percent_for_hfov(self.world.pod_feedback.hfov_rad))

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


__all__ = ["ARDUPILOT_RATES_HZ", "COMPONENT_IDS", "DEFAULT_RATES_HZ", "ON_CHANGE", "STREAMED", "ReceivedNavigation",
           "VehicleCommands", "world_time_ms"]

"""The UAV's other sensors over MAVLink: the laser rangefinder, the datalink to the USV and the pose.

* :class:`MavlinkLaser`: DISTANCE_SENSOR (along the optical axis) and/or ardupilotmega
  RANGEFINDER, one return per message.
* :class:`MavlinkDatalink`: the USV as its own MAVLink system: its range and LiDAR reports
  (NAMED_VALUE_FLOAT ``usv_range``, NAMED_VALUE_INT ``usv_lidar``) and the navigation command
  (SET_POSITION_TARGET_LOCAL_NED, repeated while it holds).
* :class:`MavlinkPose`: ODOMETRY, else LOCAL_POSITION_NED + ATTITUDE, converted to ENU/FLU; it
  asks the autopilot for them at the rate it needs (MAV_CMD_SET_MESSAGE_INTERVAL, ODOMETRY
  first, the other two if that is refused).

Messages, units and the conversions are in ``docs/mavlink.md`` (sections "Laser rangefinder",
"USV datalink", "Pose"); the NED conversions themselves in :mod:`auslun_core.drivers.mavlink.frames`.
"""

from __future__ import annotations

import logging
import math
import threading
from collections import deque
from typing import Any

import numpy as np

from auslun_core.drivers.mavlink.frames import (
    enu_to_ned_heading,
    enu_to_ned_position,
    ned_to_enu_attitude,
    ned_to_enu_position,
    quat_to_euler,
)
from auslun_core.drivers.mavlink.link import (
    USV_LIDAR_NAME,
    USV_NAV_TYPE_MASK,
    USV_RANGE_NAME,
    LinkClock,
    MavlinkLink,
    mavlink,
    message_name,
)
from auslun_core.observation import UsvCommand
from auslun_core.types import FloatArray

log = logging.getLogger(__name__)


# --------------------------------------------------------------------------- laser
class MavlinkLaser:
    """Laser rangefinder from DISTANCE_SENSOR and/or RANGEFINDER (``docs/mavlink.md``, "Laser rangefinder")."""

    def __init__(self, link: MavlinkLink, laser_orientation: int = int(mavlink.MAV_SENSOR_ROTATION_CUSTOM)) -> None:
        self._link = link
        self._orientation = laser_orientation
        self._clock = LinkClock(link)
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
    """Datalink to the USV (its own MAVLink system; ``docs/mavlink.md``, "USV datalink")."""

    def __init__(self, link: MavlinkLink) -> None:
        self._link = link
        self._clock = LinkClock(link)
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
            self._nav, self._nav_wall = cmd, self._link.now()
        self._send_nav(cmd, self._link.now())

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
#: The rate the pose asks the autopilot for (Hz): one pose per camera frame (10 Hz), since the
#: supervisor pairs each frame with the latest pose and the hover jitter moves it every frame.
POSE_RATE_HZ = 10.0
#: SET_MESSAGE_INTERVAL requests for one message sent without an answer before the pose stops
#: asking (and says so once), going on with what the autopilot streams.
INTERVAL_TRIES = 10
#: the pose messages asked for when the autopilot refuses an interval for ODOMETRY
FALLBACK_MESSAGES = ("LOCAL_POSITION_NED", "ATTITUDE")


class MavlinkPose:
    """UAV pose from ODOMETRY, else LOCAL_POSITION_NED + ATTITUDE (converted to ENU/FLU).

    It asks the UAV autopilot for ODOMETRY at ``rate_hz`` (MAV_CMD_SET_MESSAGE_INTERVAL),
    re-sent every ``LinkParams.setup_retry_s`` until answered (at most :data:`INTERVAL_TRIES`
    times); if that is refused (UNSUPPORTED, DENIED, FAILED) it asks for LOCAL_POSITION_NED and
    ATTITUDE the same way.  A refusal is logged once and the pose goes on with what streams.
    The answers are in :attr:`interval_results`; after a link loss (an autopilot that rebooted
    forgets its intervals) it asks again.  COMMAND_ACK does not name the message it answers: the
    link matches the answers to all the requests sent over it in order
    (:meth:`MavlinkLink.interval_answer`), the pod's too.
    """

    def __init__(self, link: MavlinkLink, rate_hz: float = POSE_RATE_HZ) -> None:
        if not (math.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"rate_hz: must be a finite number > 0, got {rate_hz!r}")
        self._link = link
        self._clock = LinkClock(link)
        self._lock = threading.Lock()
        self._t = 0.0
        self._pos = np.zeros(3)
        self._att = (0.0, 0.0, 0.0)
        self._odometry_seen = False
        self.has_pose = False
        self.rate_hz = rate_hz
        #: the autopilot's answer (MAV_RESULT) to the interval asked for each message; None: no
        #: answer after :data:`INTERVAL_TRIES` requests
        self.interval_results: dict[str, int | None] = {}
        # the requests (receive thread only): still to ask, being asked (since, last sent, how often)
        self._to_ask: deque[str] = deque(["ODOMETRY"])
        self._asking: str | None = None
        self._tries = 0
        self._asked_wall = -math.inf
        self._asked_since = math.inf
        self._uav_lost = False
        self._logged: set[tuple[str, int | None]] = set()
        link.add_handler(self._on_msg)
        link.add_service(self._service)

    def pose(self) -> tuple[float, FloatArray, tuple[float, float, float]]:
        with self._lock:
            t, pos, att = self._t, self._pos.copy(), self._att
        return self._clock.stamp(t), pos, att

    def attitude_enu(self) -> tuple[float, float, float]:
        return self._att

    def link_ok(self) -> bool:
        return self._link.alive(self._link.uav)

    # ------------------------------------------------------------------ message intervals
    def _service(self, now: float) -> None:
        """Ask for the pose messages' rate, one message at a time (receive thread)."""
        link = self._link
        uav = link.uav
        if uav is None:
            return
        if not link.alive(uav):
            self._uav_lost = True
            return
        if self._uav_lost:  # back after a link loss: ask again
            self._uav_lost = False
            if self.interval_results or self._asking is not None:
                self._to_ask, self._asking = deque(["ODOMETRY"]), None
        if self._asking is None:
            if not self._to_ask:
                return
            self._asking, self._tries, self._asked_wall = self._to_ask.popleft(), 0, -math.inf
            self._asked_since = math.inf
        name = self._asking
        mid = int(getattr(mavlink, f"MAVLINK_MSG_ID_{name}"))
        answer = link.interval_answer(uav, mid)
        if answer is not None and answer[1] >= self._asked_since \
                and answer[0] != mavlink.MAV_RESULT_TEMPORARILY_REJECTED:  # that one: asked again below
            self._answered(name, answer[0])
            self._service(now)  # the next message at once (at most the three pose messages deep)
            return
        if now - self._asked_wall < link.params.setup_retry_s:
            return
        if self._tries >= INTERVAL_TRIES:
            self._answered(name, None)
            return
        self._tries += 1
        self._asked_wall = now
        self._asked_since = min(self._asked_since, now)
        link.command_long(uav, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mid, round(1e6 / self.rate_hz))

    def _answered(self, name: str, result: int | None) -> None:
        m = mavlink
        self.interval_results[name] = result
        self._asking = None
        if result == m.MAV_RESULT_ACCEPTED:
            log.debug("the autopilot sends %s at %g Hz", name, self.rate_hz)
            return
        if result is None:
            self._to_ask.clear()  # an autopilot that does not answer one will not answer the others
        elif name == "ODOMETRY":
            self._to_ask.extend(FALLBACK_MESSAGES)  # the other pose path
        if (name, result) not in self._logged:
            self._logged.add((name, result))
            why = (f"no answer after {INTERVAL_TRIES} requests" if result is None
                   else m.enums["MAV_RESULT"][result].name if result in m.enums["MAV_RESULT"] else f"result {result}")
            log.warning("the autopilot did not take a %g Hz interval for %s (%s): going on with the rate it "
                        "streams", self.rate_hz, name, why)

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


__all__ = ["FALLBACK_MESSAGES", "INTERVAL_TRIES", "POSE_RATE_HZ", "MavlinkDatalink", "MavlinkLaser", "MavlinkPose"]

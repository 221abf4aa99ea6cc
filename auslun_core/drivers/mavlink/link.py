"""The MAVLink 2 connection of the GCS: heartbeats, component discovery, the receive thread,
the autopilot's clock, and the names and masks of the messages AUSLUN adds to common MAVLink.

The drivers (:mod:`~auslun_core.drivers.mavlink.pod`, :mod:`~auslun_core.drivers.mavlink.sensors`,
:mod:`~auslun_core.drivers.mavlink.detections`) sit on top of one :class:`MavlinkLink`; the
rules it follows (our ids, discovery by HEARTBEAT type, link loss, time stamps) are in
``docs/mavlink.md``, section "Link".  The link also matches the answers to the
MAV_CMD_SET_MESSAGE_INTERVAL requests sent over it (:class:`IntervalRequests`), since
COMMAND_ACK does not name the message.  Importing this module sets ``MAVLINK20=1`` before
pymavlink is loaded: take ``mavlink`` and ``mavutil`` from here.
"""

from __future__ import annotations

import logging
import os
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

os.environ["MAVLINK20"] = "1"  # before pymavlink.mavutil: ids > 255 (GIMBAL_*, CAMERA_*) need MAVLink 2

from pymavlink import mavutil  # noqa: E402

from auslun_core.drivers.mavlink.signing import MavlinkSigning  # noqa: E402

log = logging.getLogger(__name__)

mavlink: Any = mavutil.mavlink  # the generated dialect module (ardupilotmega, MAVLink 2)

DIALECT = "ardupilotmega"
#: Our default MAVLink address.  Not QGroundControl's or Mission Planner's 255/190, MAVProxy's
#: 255/230 or MAVSDK's 245/190: behind a router beside one of them, commands and their ACKs stay
#: apart.  (ArduPilot's GCS failsafe watches SYSID_MYGCS, 255 by default: set it to ours, or give
#: the link another address with LinkParams / ``serve --mavlink-id``.)
GCS_SYSID = 250
GCS_COMPID = int(mavlink.MAV_COMP_ID_MISSIONPLANNER)

#: SET_POSITION_TARGET_LOCAL_NED mask: use x, y (position offset) and yaw; ignore the rest.
USV_NAV_TYPE_MASK = (
    mavlink.POSITION_TARGET_TYPEMASK_Z_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_VX_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_VY_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_VZ_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_AY_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
)
USV_RANGE_NAME = "usv_range"
USV_LIDAR_NAME = "usv_lidar"
LASER_ON_NAME = "laser_on"
#: the pod's own at-command flags (bit 0 pitch, bit 1 yaw, bit 2 zoom), NAMED_VALUE_INT from the gimbal
POD_CHI_NAME = "pod_chi"

_NOT_UAV_TYPES = frozenset(int(v) for v in (
    mavlink.MAV_TYPE_GCS, mavlink.MAV_TYPE_GIMBAL, mavlink.MAV_TYPE_CAMERA, mavlink.MAV_TYPE_SURFACE_BOAT,
    mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_TYPE_ANTENNA_TRACKER,
    mavlink.MAV_TYPE_ADSB, mavlink.MAV_TYPE_GROUND_ROVER, mavlink.MAV_TYPE_SUBMARINE, mavlink.MAV_TYPE_CHARGING_STATION,
))


@dataclass
class Component:
    """A discovered MAVLink component."""

    sysid: int
    compid: int
    mav_type: int
    autopilot: int
    last_heartbeat_wall_s: float


@dataclass(frozen=True)
class LinkParams:
    """Link timing.

    Attributes:
        heartbeat_period_s: our GCS heartbeat period (1 Hz).
        heartbeat_timeout_s: a peer is lost without a heartbeat for this long.
        setup_retry_s: period of the gimbal setup requests and of command re-sends.
        nav_rate_hz: repetition rate of the USV navigation command (>= 2 Hz).
        nav_hold_s: how long the last navigation command is repeated without a new one.
        sysid, compid: our own MAVLink address (default :data:`GCS_SYSID` / :data:`GCS_COMPID`).
    """

    heartbeat_period_s: float = 1.0
    heartbeat_timeout_s: float = 3.0
    setup_retry_s: float = 1.0
    nav_rate_hz: float = 2.0
    nav_hold_s: float = 2.0
    sysid: int = GCS_SYSID
    compid: int = GCS_COMPID

    def __post_init__(self) -> None:
        for name in ("sysid", "compid"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= 255:
                raise ValueError(f"{name}: must be an integer 1-255, got {v!r}")


class IntervalRequests:
    """The MAV_CMD_SET_MESSAGE_INTERVAL requests sent over a link and their answers.

    COMMAND_ACK does not say which message an answer is for, so the answers of a component are
    matched in order to the requests sent to it (a component answers its commands in order); a
    request unanswered for ``answer_timeout_s`` is taken as lost.  A lost request whose answer
    never comes shifts the matching by one only until it times out.  Not thread-safe: the link
    calls it under its lock; wall times are passed in.
    """

    def __init__(self, answer_timeout_s: float = 5.0) -> None:
        self.answer_timeout_s = answer_timeout_s
        self._pending: dict[tuple[int, int], deque[tuple[int, float]]] = {}  # target -> (message id, sent)
        self._answers: dict[tuple[tuple[int, int], int], tuple[int, float]] = {}

    def sent(self, target: tuple[int, int], message_id: int, now: float) -> None:
        """A request for ``message_id`` went to ``target`` (sysid, compid) at ``now``."""
        q = self._pending.setdefault(target, deque())
        self._drop_lost(q, now)
        q.append((message_id, now))

    def acked(self, source: tuple[int, int], result: int, now: float) -> int | None:
        """A COMMAND_ACK of MAV_CMD_SET_MESSAGE_INTERVAL from ``source`` arrived at ``now``: the
        message id it answers (None: no request is pending there; IN_PROGRESS: not an answer)."""
        q = self._pending.get(source)
        if not q or result == mavlink.MAV_RESULT_IN_PROGRESS:
            return None
        self._drop_lost(q, now)
        if not q:
            return None
        message_id, _ = q.popleft()
        self._answers[(source, message_id)] = (result, now)
        return message_id

    def answer(self, target: tuple[int, int], message_id: int) -> tuple[int, float] | None:
        """The last answer (MAV_RESULT, wall time it arrived) of ``target`` about ``message_id``."""
        return self._answers.get((target, message_id))

    def _drop_lost(self, q: deque[tuple[int, float]], now: float) -> None:
        while q and now - q[0][1] > self.answer_timeout_s:
            q.popleft()


#: at most this many components are kept (the UAV's and the USV's always); a HEARTBEAT from a new
#: one past it drops the silent ones, or is refused and counted if none is silent
MAX_COMPONENTS = 64
#: a UAV time stamp further ahead of the link clock than ``CLOCK_SLACK_S`` plus ``CLOCK_MAX_RATE``
#: times the wall time since the clock last moved is taken only when ``CLOCK_JUMP_CONFIRMATIONS``
#: stamps in a row agree with it (within ``CLOCK_JUMP_AGREE_S``): a corrupted or forged stamp would
#: otherwise push the clock, which only moves forward, out of reach of the real ones (the run's
#: frame clock would stop).  The rate allows a simulated vehicle faster than real time (x20 in the
#: tests); a real jump (the link back after a long loss) costs two messages.
CLOCK_SLACK_S = 2.0
CLOCK_MAX_RATE = 100.0
CLOCK_JUMP_CONFIRMATIONS = 3
CLOCK_JUMP_AGREE_S = 10.0
ERROR_LOG_EVERY_S = 10.0  # while errors go on, one summary line per this many seconds


class LinkErrors:
    """What a link received that it could not use, counted by kind (``/api/health``, the fuzz
    benchmark) and logged: the first of each kind at once, then a summary at most every
    :data:`ERROR_LOG_EVERY_S`.  Thread-safe enough for counters (the receive thread writes).

    Kinds: ``bad_data`` (pymavlink's BAD_DATA: bad CRC, framing or length), ``receive_errors``
    (the parser or the socket raised), ``handler_errors`` (a driver's handler raised on a
    message), ``clock_rejected`` (a UAV time stamp too far ahead, :data:`CLOCK_SLACK_S`),
    ``components_refused`` (a new component past :data:`MAX_COMPONENTS`), ``setup_changes_refused``
    (a set-up answer that would change what the drivers settled on, e.g. the gimbal manager's
    device, :class:`~auslun_core.drivers.mavlink.pod.MavlinkPod`)."""

    KINDS = ("bad_data", "receive_errors", "handler_errors", "clock_rejected", "components_refused",
             "setup_changes_refused")

    def __init__(self, name: str) -> None:
        self.name = name
        self.counts = dict.fromkeys(self.KINDS, 0)
        self._unlogged = dict.fromkeys(self.KINDS, 0)
        self._logged_at = -1e18

    def count(self, kind: str, detail: str = "") -> None:
        first = self.counts[kind] == 0
        self.counts[kind] += 1
        self._unlogged[kind] += 1
        now = time.monotonic()
        if first:
            log.warning("mavlink %s: first %s%s", self.name, kind.replace("_", " "), f" ({detail})" if detail else "")
            self._unlogged[kind] = 0
        elif now - self._logged_at >= ERROR_LOG_EVERY_S:
            self._logged_at = now
            news = {k: v for k, v in self._unlogged.items() if v}
            self._unlogged = dict.fromkeys(self.KINDS, 0)
            log.warning("mavlink %s: since the last report %s; in all %s", self.name,
                        ", ".join(f"{v} {k.replace('_', ' ')}" for k, v in news.items()),
                        ", ".join(f"{v} {k.replace('_', ' ')}" for k, v in self.counts.items() if v))

    def as_dict(self) -> dict[str, int]:
        return dict(self.counts)


class MavlinkLink:
    """A MAVLink 2 connection as a GCS, with discovery, heartbeats and a receive thread.

    Args:
        device: pymavlink connection string, e.g. ``udpin:127.0.0.1:14550``.
        params: timing (None: defaults).
        signing: MAVLink 2 signing (None: none): everything sent is signed, and what arrives
            unsigned, badly signed or replayed is dropped before any handler sees it and counted
            in ``signing.counters`` (:mod:`~auslun_core.drivers.mavlink.signing`).

    Use :meth:`close` (or the context manager) to stop the thread and close the socket.
    """

    def __init__(self, device: str, params: LinkParams | None = None, signing: MavlinkSigning | None = None) -> None:
        self.params = params if params is not None else LinkParams()
        self.sysid, self.compid = self.params.sysid, self.params.compid
        self._conn: Any = mavutil.mavlink_connection(device, source_system=self.sysid, source_component=self.compid,
                                                     dialect=DIALECT, autoreconnect=False)
        self.signing = signing
        if signing is not None:
            signing.install(self._conn)  # before the receive thread: nothing is read unchecked
        self.foreign_acks = 0  # COMMAND_ACKs addressed to another GCS (seen behind a router), not kept
        self._send_lock = threading.Lock()
        self._cond = threading.Condition()
        self._stop = threading.Event()
        self.components: dict[tuple[int, int], Component] = {}
        self.uav: Component | None = None
        self.usv: Component | None = None
        self._last: dict[str, Any] = {}
        self._acks: dict[int, int] = {}
        self._intervals = IntervalRequests()
        self._clock = 0.0  # UAV autopilot time (s)
        self._handlers: list[Callable[[Any], None]] = []
        self._services: list[Callable[[float], None]] = []
        self._send_hooks: list[Callable[[Any], None]] = []
        self.errors = LinkErrors(device)  # what could not be used, counted and logged
        self._clock_candidate: tuple[float, int] | None = None  # a far-ahead stamp and how many agreed
        self._clock_wall_s = 0.0  # monotonic time the clock last moved
        self.odometry_reset_counter: int | None = None
        self.odometry_estimator_type: int | None = None
        self._thread = threading.Thread(target=self._run, name=f"mavlink-link {device}", daemon=True)
        self._thread.start()

    # ------------------------------------------------------------------ public
    @property
    def local_port(self) -> int:
        """The bound UDP port (for ``udpin:...:0``)."""
        return int(self._conn.port.getsockname()[1])

    @property
    def clock_s(self) -> float:
        """The UAV autopilot's time as last received (s)."""
        return self._clock

    def last_message(self, mtype: str) -> Any:
        """The last received message of a type (raw pymavlink object), None if none."""
        return self._last.get(mtype)

    def ack(self, command: int) -> int | None:
        """The last COMMAND_ACK result for a command id."""
        return self._acks.get(command)

    def component_of_type(self, mav_type: int) -> Component | None:
        """The first discovered component of the UAV's system with that HEARTBEAT type."""
        if self.uav is None:
            return None
        for c in list(self.components.values()):
            if c.sysid == self.uav.sysid and c.mav_type == mav_type:
                return c
        return None

    def now(self) -> float:
        """The link's wall clock (s, monotonic): what heartbeat time-outs, re-sends and answer
        waits are measured on, in the link and in the drivers on it.  A replay of a recorded
        link (:mod:`~auslun_core.drivers.mavlink.replay`) puts the record's time stamps here."""
        return time.monotonic()

    def alive(self, comp: Component | None) -> bool:
        return comp is not None and self.now() - comp.last_heartbeat_wall_s <= self.params.heartbeat_timeout_s

    def wait(self, predicate: Callable[[], bool], timeout_s: float) -> bool:
        """Wait until ``predicate()`` holds (re-checked on every received message)."""
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while not predicate():
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self._cond.wait(min(left, 0.05))
        return True

    def send(self, fn: Callable[[Any], None]) -> None:
        """Call ``fn(mav)`` (a pymavlink encoder) under the send lock; dropped if the socket fails."""
        with self._send_lock:
            try:
                fn(self._conn.mav)
            except OSError as exc:  # e.g. udpin before any peer: nowhere to send yet
                log.debug("send failed: %s", exc)

    def command_long(self, target: Component, command: int, *params: float) -> None:
        p = list(params) + [0.0] * (7 - len(params))
        if command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:  # noted before it goes, so its answer finds it
            with self._cond:
                self._intervals.sent((target.sysid, target.compid), int(p[0]), self.now())
        self.send(lambda m: m.command_long_send(target.sysid, target.compid, command, 0, *p))

    def interval_answer(self, target: Component, message_id: int) -> tuple[int, float] | None:
        """The last answer of ``target`` to a MAV_CMD_SET_MESSAGE_INTERVAL for ``message_id``
        sent with :meth:`command_long`: (MAV_RESULT, wall time it arrived), None before one
        (answers matched in order, :class:`IntervalRequests`)."""
        with self._cond:
            return self._intervals.answer((target.sysid, target.compid), message_id)

    def add_handler(self, fn: Callable[[Any], None]) -> None:
        """Call ``fn(msg)`` in the receive thread for every message."""
        self._handlers.append(fn)

    def add_service(self, fn: Callable[[float], None]) -> None:
        """Call ``fn(wall_now)`` in the receive thread every loop (~20 Hz)."""
        self._services.append(fn)

    def add_send_hook(self, fn: Callable[[Any], None]) -> None:
        """Call ``fn(msg)`` for every message sent over the link, once it went out (pymavlink's
        send callback, in the sending thread, under the send lock; e.g. a .tlog writer)."""
        self._send_hooks.append(fn)
        if len(self._send_hooks) == 1:
            self._conn.mav.set_send_callback(self._sent)

    @property
    def dispatching(self) -> threading.Condition:
        """Held while a received message is dispatched to the handlers (re-entrant): who holds it
        reads the drivers' state between two messages, e.g. an observation recorded for a replay."""
        return self._cond

    def _sent(self, msg: Any) -> None:
        for fn in self._send_hooks:
            try:
                fn(msg)
            except Exception:  # a hook must not break sending
                log.exception("mavlink send hook failed")

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout=2.0)
        self._conn.close()

    def __enter__(self) -> MavlinkLink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ thread
    def _run(self) -> None:
        next_hb = 0.0
        while not self._stop.is_set():
            now = self.now()
            if now >= next_hb:
                next_hb = now + self.params.heartbeat_period_s
                self.send(lambda m: m.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                                                     mavlink.MAV_STATE_ACTIVE))
            for svc in self._services:
                try:
                    svc(now)
                except Exception:  # a service must not kill the link
                    log.exception("mavlink service failed")
            try:
                msg = self._conn.recv_match(blocking=True, timeout=0.05)
            except OSError as exc:
                if self._stop.is_set():
                    break
                log.debug("receive failed: %s", exc)
                time.sleep(0.05)
                continue
            except Exception as exc:  # the parser on a malformed packet: counted, the thread goes on
                self.errors.count("receive_errors", f"{type(exc).__name__}: {exc}")
                continue
            while msg is not None:
                self._dispatch(msg)
                try:
                    msg = self._conn.recv_match(blocking=False)
                except OSError:
                    msg = None
                except Exception as exc:
                    self.errors.count("receive_errors", f"{type(exc).__name__}: {exc}")
                    msg = None

    def _dispatch(self, msg: Any) -> None:
        mtype = msg.get_type()
        if mtype == "BAD_DATA":
            self.errors.count("bad_data", str(getattr(msg, "reason", "")))
            return
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        with self._cond:
            self._last[mtype] = msg
            if mtype == "HEARTBEAT":
                self._on_heartbeat(msg, src)
            elif mtype == "COMMAND_ACK":
                if self.is_for_us(msg):
                    self._acks[int(msg.command)] = int(msg.result)
                    if msg.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
                        self._intervals.acked(src, int(msg.result), self.now())
                else:
                    self.foreign_acks += 1
            if self.uav is not None and src == (self.uav.sysid, self.uav.compid):
                t: float | None = None
                if hasattr(msg, "time_boot_ms"):
                    t = msg.time_boot_ms / 1e3
                elif mtype == "ODOMETRY":
                    t = msg.time_usec / 1e6
                if t is not None and t > self._clock:
                    self._advance_clock(t)
            for h in self._handlers:
                try:
                    h(msg)
                except Exception as exc:
                    if self.errors.counts["handler_errors"] == 0:
                        log.exception("mavlink handler failed on %s", mtype)
                    self.errors.count("handler_errors", f"{mtype}: {type(exc).__name__}: {exc}")
            self._cond.notify_all()

    def _advance_clock(self, t: float) -> None:
        """The UAV's time stamp ``t`` (> the clock): taken, unless it is too far ahead of a
        running clock and not yet confirmed (:data:`CLOCK_SLACK_S` and the constants after it)."""
        now = time.monotonic()
        ahead = t - self._clock
        if self._clock == 0.0 or ahead <= CLOCK_SLACK_S + CLOCK_MAX_RATE * (now - self._clock_wall_s):
            self._clock, self._clock_wall_s, self._clock_candidate = t, now, None
            return
        cand = self._clock_candidate
        n = cand[1] + 1 if cand is not None and 0.0 <= t - cand[0] <= CLOCK_JUMP_AGREE_S else 1
        if n >= CLOCK_JUMP_CONFIRMATIONS:
            log.warning("mavlink %s: the UAV's clock jumped %.1f s ahead (%d stamps agree): taken", self.errors.name,
                        ahead, n)
            self._clock, self._clock_wall_s, self._clock_candidate = t, now, None
            return
        self._clock_candidate = (t, n)
        self.errors.count("clock_rejected", f"{ahead:.1f} s ahead")

    def is_for_us(self, msg: Any) -> bool:
        """A COMMAND_ACK's target (MAVLink 2 extension fields; 0 or absent: anyone) is us."""
        ts, tc = int(getattr(msg, "target_system", 0) or 0), int(getattr(msg, "target_component", 0) or 0)
        return ts in (0, self.sysid) and tc in (0, self.compid)

    def _on_heartbeat(self, msg: Any, src: tuple[int, int]) -> None:
        if src == (self.sysid, self.compid):
            return
        now = self.now()
        c = self.components.get(src)
        if c is None and len(self.components) >= MAX_COMPONENTS:
            keep = {k for k, v in self.components.items() if v is self.uav or v is self.usv or self.alive(v)}
            self.components = {k: v for k, v in self.components.items() if k in keep}
            if len(self.components) >= MAX_COMPONENTS:
                self.errors.count("components_refused", f"sys {src[0]} comp {src[1]}")
                return
        if c is None:
            c = Component(src[0], src[1], int(msg.type), int(msg.autopilot), now)
            self.components[src] = c
            log.info("discovered sys %d comp %d type %d", src[0], src[1], c.mav_type)
        c.mav_type, c.autopilot, c.last_heartbeat_wall_s = int(msg.type), int(msg.autopilot), now
        is_autopilot = c.autopilot != mavlink.MAV_AUTOPILOT_INVALID
        # MAV_TYPE_GENERIC is "generic micro air vehicle" (e.g. MAVSDK's autopilot role sends it), but
        # peripherals use it too: taken only from the autopilot component id with a real autopilot
        generic_ok = c.mav_type != mavlink.MAV_TYPE_GENERIC or src[1] == mavlink.MAV_COMP_ID_AUTOPILOT1
        if self.uav is None and is_autopilot and generic_ok and c.mav_type not in _NOT_UAV_TYPES:
            self.uav = c
        if self.usv is None and c.mav_type == mavlink.MAV_TYPE_SURFACE_BOAT and is_autopilot:
            self.usv = c

    def from_uav(self, msg: Any) -> bool:
        return self.uav is not None and msg.get_srcSystem() == self.uav.sysid

    def from_usv(self, msg: Any) -> bool:
        return self.usv is not None and msg.get_srcSystem() == self.usv.sysid


def message_name(msg: Any) -> str:
    """The ``name`` field of a NAMED_VALUE_* or DEBUG_FLOAT_ARRAY message as text (no padding)."""
    n = msg.name
    if isinstance(n, bytes):
        n = n.decode("ascii", "replace")
    return str(n).rstrip("\x00")


class MessageCounter:
    """Counts what a link receives from some systems, and what was lost on the way by the
    MAVLink sequence numbers (each sender numbers its messages 0-255 in turn: a gap is loss, as
    pymavlink, MAVProxy and QGroundControl count it).  Add it with
    :meth:`MavlinkLink.add_handler`; it runs in the receive thread.

    Args:
        sysids: the senders' system ids to count (None: every sender).

    Attributes:
        received: messages received (BAD_DATA is not dispatched, so not counted).
        lost: sequence numbers skipped (a message lost after a sender's last one is not seen).
        out_of_order: messages that went back in sequence (a gap of 128 or more: late or
            repeated), not counted as loss (a late one was counted lost when it was skipped).
    """

    def __init__(self, sysids: set[int] | frozenset[int] | None = None) -> None:
        self.sysids = None if sysids is None else frozenset(sysids)
        self.received = 0
        self.lost = 0
        self.out_of_order = 0
        self._last_seq: dict[tuple[int, int], int] = {}

    def __call__(self, msg: Any) -> None:
        sysid = msg.get_srcSystem()
        if self.sysids is not None and sysid not in self.sysids:
            return
        src, seq = (sysid, msg.get_srcComponent()), int(msg.get_seq())
        last = self._last_seq.get(src)
        self._last_seq[src] = seq
        self.received += 1
        if last is None:
            return
        gap = (seq - last - 1) % 256
        if gap >= 128:
            self.out_of_order += 1
        else:
            self.lost += gap

    @property
    def loss(self) -> float:
        """Lost over received + lost (0 before anything came)."""
        total = self.received + self.lost
        return self.lost / total if total else 0.0

    def as_dict(self) -> dict[str, Any]:
        return {"received": self.received, "lost": self.lost, "out_of_order": self.out_of_order, "loss": self.loss}


class LinkClock:
    """Monotone stamps on the link clock (the UAV autopilot's time, s): one per driver."""

    def __init__(self, link: MavlinkLink) -> None:
        self._link = link
        self._t = 0.0

    def stamp(self, t: float | None = None) -> float:
        self._t = max(self._t, self._link.clock_s if t is None else t)
        return float(self._t)


__all__ = [
    "DIALECT",
    "GCS_COMPID",
    "GCS_SYSID",
    "LASER_ON_NAME",
    "POD_CHI_NAME",
    "USV_LIDAR_NAME",
    "USV_NAV_TYPE_MASK",
    "USV_RANGE_NAME",
    "Component",
    "IntervalRequests",
    "LinkClock",
    "LinkErrors",
    "LinkParams",
    "MavlinkLink",
    "MessageCounter",
    "mavlink",
    "mavutil",
    "message_name",
]

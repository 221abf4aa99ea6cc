"""The record of a MAVLink link as a telemetry log (``.tlog``), the format of MAVProxy, Mission
Planner and QGroundControl, read by pymavlink's ``mavlogdump.py`` and MAVExplorer.

Format
======
A ``.tlog`` is a sequence of records, each an 8-byte big-endian count of microseconds since
1970 (the wall time the packet was received or sent) followed by the raw MAVLink packet
(v1 or v2, with its signature if signed); nothing else, no header.  As MAVProxy does
(``mavproxy.py``, ``master_callback`` / ``master_send_callback``), the two low bits of the time
stamp say which way the packet went, and pymavlink's reader gives them as ``msg._link``:

==========  =================================================================================
low bits    record
==========  =================================================================================
0           received from the link (:data:`LINK_RECEIVED`)
3           sent by this GCS (:data:`LINK_SENT`, MAVProxy's "link 3")
2           a GCS-local record, never on the wire (:data:`LINK_LOCAL`): one
            DEBUG_FLOAT_ARRAY ``auslun_stp`` per observation the GCS stepped its
            supervisor on (:class:`RecordedDriverSet`)
==========  =================================================================================

The step record (:func:`step_message`) comes from our system id and component
:data:`LOCAL_COMPID` (MAV_COMP_ID_USER1, so that its sequence numbers are its own and do not
look like loss of our sent packets): ``time_usec`` is the frame's time on the vehicle clock,
``array_id`` the step number (mod 65536), ``data`` the detections the GCS's detector gave for
that frame in the format of the camera's onboard detections (``docs/mavlink.md``, "Onboard
detections"; at most the nine most confident, float32).  Decision: the replay needs to know
*when* the GCS observed, among the packets that arrived (the run loop polls its drivers a few
milliseconds after a frame came, and packets that arrived in between were in that
observation: replayed a packet early or late, a laser return or a datalink range lands in
another frame, and the run goes another way), and, on a video link, *what* the template
detector saw in frames that are not in the tlog.  Writing both into the tlog keeps one
self-contained file that standard tools still read (they show the step records as
DEBUG_FLOAT_ARRAY from our system id).

:class:`TlogRecorder` is attached to a :class:`~auslun_core.drivers.mavlink.link.MavlinkLink`
for its lifetime and keeps the last :data:`PRELUDE_S` seconds of traffic in memory; each
:meth:`TlogRecorder.start` writes them first (so a replay learns the components, the pose and
the pod's state before the run began) and then every packet until :meth:`TlogRecorder.stop`.
"""

from __future__ import annotations

import logging
import struct
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from auslun_core.drivers.mavlink.detections import decode_detections, encode_detections
from auslun_core.drivers.mavlink.link import DIALECT, MavlinkLink, mavlink, mavutil, message_name
from auslun_core.interfaces import DriverSet
from auslun_core.observation import Detection, Observation

log = logging.getLogger(__name__)

LINK_RECEIVED = 0
LINK_LOCAL = 2
LINK_SENT = 3
#: the component id of the GCS-local records
LOCAL_COMPID = int(mavlink.MAV_COMP_ID_USER1)
#: the DEBUG_FLOAT_ARRAY name of a step record (at most 10 characters)
STEP_NAME = "auslun_stp"
#: seconds of link traffic kept before a recording starts and written at its beginning
PRELUDE_S = 5.0
#: at most this many packets are kept for the prelude (a bound whatever the link's rate)
PRELUDE_MAX_RECORDS = 20_000


def tlog_record(t_unix_s: float, packet: bytes, link_id: int = LINK_RECEIVED) -> bytes:
    """One ``.tlog`` record: the big-endian microsecond stamp (its two low bits ``link_id``) and the packet."""
    usec = (int(t_unix_s * 1e6) & ~3) | (link_id & 3)
    return struct.pack(">Q", usec) + bytes(packet)


def step_message(step: int, t_s: float, dets: tuple[Detection, ...] | list[Detection]) -> Any:
    """The DEBUG_FLOAT_ARRAY ``auslun_stp`` of the frame of vehicle time ``t_s`` (s) stepped on as
    step ``step`` with detections ``dets`` (module docstring), not yet packed."""
    data = encode_detections(tuple(dets), frame_counter=step)
    return mavlink.MAVLink_debug_float_array_message(max(int(round(t_s * 1e6)), 0), STEP_NAME.encode(),
                                                     step & 0xFFFF, data)


def is_step_message(msg: Any, sysid: int) -> bool:
    """A step record of the GCS of system id ``sysid``."""
    return (msg.get_type() == "DEBUG_FLOAT_ARRAY" and msg.get_srcSystem() == sysid
            and msg.get_srcComponent() == LOCAL_COMPID and message_name(msg) == STEP_NAME)


def step_of(msg: Any) -> tuple[float, tuple[Detection, ...]]:
    """(frame time s, detections) of a step record.

    Raises:
        ValueError: malformed detections (as :func:`decode_detections`).
    """
    return msg.time_usec / 1e6, decode_detections(msg.data)


class TlogRecorder:
    """Writes a link's packets, both ways, into ``.tlog`` files (module docstring).

    Args:
        link: the link (its received packets through a handler, its sent ones through a send hook).
        prelude_s: seconds of traffic kept for the start of each file.
        clock: the wall clock (s since 1970) the records are stamped with.

    Thread-safe: packets arrive from the receive thread and from every thread that sends.
    """

    def __init__(self, link: MavlinkLink, prelude_s: float = PRELUDE_S,
                 clock: Callable[[], float] = time.time) -> None:
        self.prelude_s = prelude_s
        self._clock = clock
        self._lock = threading.Lock()
        self._ring: deque[bytes] = deque(maxlen=PRELUDE_MAX_RECORDS)
        self._ring_t: deque[float] = deque(maxlen=PRELUDE_MAX_RECORDS)
        self._file: IO[bytes] | None = None
        self.path: Path | None = None
        self.records = 0  # written into the current (or last) file
        self.bytes = 0
        self.steps = 0
        self._local = mavlink.MAVLink(None, srcSystem=link.sysid, srcComponent=LOCAL_COMPID)
        link.add_handler(self._received)
        link.add_send_hook(self._sent)

    @property
    def recording(self) -> bool:
        with self._lock:
            return self._file is not None

    def start(self, path: Path) -> float:
        """Record into ``path`` (created, or replaced) from now on, beginning with the prelude;
        returns the wall time (s since 1970) of the start.  A recording in progress is stopped first."""
        self.stop()
        path.parent.mkdir(parents=True, exist_ok=True)
        fh = open(path, "wb")  # kept open until stop()
        with self._lock:
            now = self._clock()
            self._trim(now)
            for rec in self._ring:
                fh.write(rec)
            self.records, self.bytes = len(self._ring), sum(len(r) for r in self._ring)
            self.steps = 0
            self._file, self.path = fh, path
        log.info("recording the link into %s (%d packets of prelude)", path, self.records)
        return now

    def stop(self) -> Path | None:
        """Close the file being written (nothing if none); its path."""
        with self._lock:
            fh, self._file = self._file, None
        if fh is None:
            return None
        fh.close()
        log.info("link record %s closed: %d records, %d bytes", self.path, self.records, self.bytes)
        return self.path

    def step(self, t_s: float, dets: tuple[Detection, ...]) -> None:
        """A step record for the frame of vehicle time ``t_s`` with ``dets`` (only while recording)."""
        with self._lock:
            if self._file is None:
                return
            msg = step_message(self.steps, t_s, dets)
            self.steps += 1
            self._write(self._clock(), msg.pack(self._local), LINK_LOCAL, ring=False)

    def _received(self, msg: Any) -> None:
        with self._lock:
            self._write(self._clock(), msg.get_msgbuf(), LINK_RECEIVED)

    def _sent(self, msg: Any) -> None:
        with self._lock:
            self._write(self._clock(), msg.get_msgbuf(), LINK_SENT)

    def _write(self, now: float, packet: bytes, link_id: int, ring: bool = True) -> None:
        rec = tlog_record(now, packet, link_id)
        if ring:
            self._ring.append(rec)
            self._ring_t.append(now)
            self._trim(now)
        if self._file is not None:
            try:
                self._file.write(rec)
            except (OSError, ValueError) as exc:  # a full disk must not stop the link
                log.error("link record %s: write failed (%s): recording stopped", self.path, exc)
                self._file = None
                return
            self.records += 1
            self.bytes += len(rec)

    def _trim(self, now: float) -> None:
        while self._ring_t and now - self._ring_t[0] > self.prelude_s:
            self._ring_t.popleft()
            self._ring.popleft()


@dataclass
class RecordedDriverSet(DriverSet):
    """A MAVLink driver set whose every observation writes a step record into ``recorder``
    (while it records), the observation taken while the link dispatches no message
    (:attr:`MavlinkLink.dispatching`): in the tlog it lies between the same two packets as it did
    between the drivers' inputs, so that the replay observes on exactly the same state."""

    link: MavlinkLink | None = None
    recorder: TlogRecorder | None = None

    @classmethod
    def of(cls, drivers: DriverSet, link: MavlinkLink, recorder: TlogRecorder) -> RecordedDriverSet:
        return cls(pod=drivers.pod, laser=drivers.laser, datalink=drivers.datalink, detector=drivers.detector,
                   pose=drivers.pose, link=link, recorder=recorder)

    def observe(self) -> Observation:
        if self.link is None or self.recorder is None:
            return super().observe()
        with self.link.dispatching:
            obs = super().observe()
            self.recorder.step(obs.t_s, obs.detections)
        return obs


def read_tlog(path: Path | str) -> Iterator[tuple[float, int, Any]]:
    """The records of a ``.tlog`` in order: (wall time s since 1970, link id, pymavlink message),
    BAD_DATA skipped; read with pymavlink as ``mavlogdump.py`` does.

    Raises:
        OSError: the file cannot be read.
    """
    conn: Any = mavutil.mavlink_connection(str(path), dialect=DIALECT)
    try:
        while True:
            msg = conn.recv_match()
            if msg is None:
                return
            if msg.get_type() == "BAD_DATA":
                continue
            yield float(msg._timestamp), int(getattr(msg, "_link", 0)), msg
    finally:
        conn.close()


__all__ = [
    "LINK_LOCAL",
    "LINK_RECEIVED",
    "LINK_SENT",
    "LOCAL_COMPID",
    "PRELUDE_S",
    "STEP_NAME",
    "RecordedDriverSet",
    "TlogRecorder",
    "is_step_message",
    "read_tlog",
    "step_message",
    "step_of",
    "tlog_record",
]

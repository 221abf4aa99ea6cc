"""MAVLink 2 message signing: the key file, the policy on what arrives unsigned, replay
protection and the timestamp we sign with; used by the GCS's link and the simulated vehicle.

With a key, every message we send is signed, and every message received that is unsigned,
badly signed or replayed is dropped (pymavlink turns it into BAD_DATA, which nobody reads) and
counted by kind and message name (:class:`SigningCounters`, ``/api/health``).  The rules follow
the MAVLink guide ("Message Signing") and ArduPilot's ``GCS_Signing.cpp``; where they leave the
choice to the implementation, the decisions are:

* **The key file** (``--mavlink-key FILE``, :func:`load_key`) holds one of: exactly 32 raw bytes
  (that are not one line of printable ASCII); 64 hexadecimal digits (surrounding whitespace and
  a final newline allowed); or a passphrase, one line of printable ASCII without inner
  whitespace, whose SHA-256 is the key, as MAVProxy's ``signing setup PASSPHRASE`` and
  ``signing key PASSPHRASE`` derive it (``hashlib.sha256(passphrase.encode("ascii"))``;
  MAVProxy takes the first word only, hence no inner whitespace).  A 32-byte file of printable
  ASCII is read as a passphrase (a random key is that by chance with probability ~1e-14).  An
  all-zero key is refused (SETUP_SIGNING with zeros turns signing off).  A line of only hex
  digits longer than 32 but not 64 is refused as a mistyped hex key.  The form read and a
  fingerprint (the first 8 hex digits of SHA-256 of the key: enough to compare two ends, no
  help to guess the key beyond what any signed packet gives) are logged; the key never is.
* **Allowed unsigned**: RADIO_STATUS and RADIO only (what ArduPilot's accept list and MAVProxy
  allow: a SiK telemetry radio injects them itself and does not know the key); they are counted
  apart (``allowed_unsigned``) and the GCS takes nothing from them.  Everything else unsigned or
  badly signed is dropped, from every sender: a GCS's link is a radio, not a trusted USB port.
* **Check order**: the signature is checked before the timestamp, and a stream's last timestamp
  is recorded only from a good signature (as the C library does).  pymavlink records it first,
  so one forged packet with a far-future timestamp would lock the real sender out; this module
  overrides that check (:class:`SignedMAVLink`).
* **Replay**: per (link id, system, component) stream a timestamp must grow; a stream not seen
  before is accepted only within one minute behind the wall clock, older is counted as
  ``replayed``.  The guide measures that minute from our own timestamp, but ours may run up to a
  minute ahead of the clock after a restart (the bound below), which would refuse every new
  stream of a sender with a right clock that does not take our timestamp (a component signing
  on its own) until it caught up.  The stream table lives as long as the process.
* **Our timestamp** (10 µs units since 2015-01-01 UTC) is brought up to the wall clock before
  each message (as MAVProxy does every 10 s), grows by one per message, and takes a larger one
  from any well-signed message received (the guide's rule).  The wall clock alone is monotonic
  across restarts unless the clock steps back or a peer's clock was ahead; with a
  ``timestamp_file`` (the server keeps one in its data directory) it is also monotonic then:
  the file holds a bound not yet reached (the current timestamp plus one minute), written and
  flushed to disk before any message reaches it, and a restart starts at the larger of the
  wall clock and that bound (ArduPilot instead stores every 30 s and starts one minute past).
* **Link id**: 1 (one link per process).

May import pymavlink, hashlib, threading and the clock (a shell module).
"""

from __future__ import annotations

import dataclasses
import hashlib
import hmac
import logging
import os
import re
import struct
import threading
import time
from collections.abc import Callable, Collection
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

os.environ["MAVLINK20"] = "1"  # before pymavlink.mavutil, as in link.py

from pymavlink import mavutil  # noqa: E402

log = logging.getLogger(__name__)

_mavlink: Any = mavutil.mavlink

KEY_LEN = 32
#: seconds from 1970-01-01 to 2015-01-01 (UTC), the signing timestamp's epoch
EPOCH_2015_S = 1420070400
#: signing timestamp units per second (10 µs)
TIMESTAMP_PER_S = 100_000
#: a new stream may start at most this far behind our timestamp (one minute, the MAVLink guide)
NEW_STREAM_WINDOW = 60 * TIMESTAMP_PER_S
#: how far ahead of the timestamp the persisted bound is set (one minute)
TIMESTAMP_LEASE = 60 * TIMESTAMP_PER_S
DEFAULT_LINK_ID = 1
#: what may arrive unsigned (a telemetry radio's own status), as ArduPilot's accept list
ALLOWED_UNSIGNED_IDS = frozenset({int(_mavlink.MAVLINK_MSG_ID_RADIO_STATUS), int(_mavlink.MAVLINK_MSG_ID_RADIO)})
#: the dropped kinds, as counted
DROP_KINDS = ("unsigned", "bad_signature", "replayed")
_MAX_KEY_FILE_BYTES = 4096
_HEX_RE = re.compile(r"[0-9a-fA-F]+")
_SIGNATURE_BLOCK = 13  # link id (1), timestamp (6), signature (6)


def wall_timestamp(now_s: float | None = None) -> int:
    """The signing timestamp of a wall-clock time (s since 1970; None: now)."""
    t = time.time() if now_s is None else now_s
    return max(0, int((t - EPOCH_2015_S) * TIMESTAMP_PER_S))


def passphrase_key(passphrase: str) -> bytes:
    """The key of a passphrase as MAVProxy derives it: SHA-256 of its ASCII bytes.

    Raises:
        ValueError: not ASCII.
    """
    try:
        data = passphrase.encode("ascii")
    except UnicodeEncodeError as exc:
        raise ValueError("the passphrase is not ASCII (MAVProxy encodes it as ASCII)") from exc
    return hashlib.sha256(data).digest()


@dataclass(frozen=True)
class SigningKey:
    """A 32-byte signing key and where it came from.

    Attributes:
        secret: the key (never logged; left out of ``repr``).
        form: how the file held it: ``raw`` (32 bytes), ``hex`` (64 digits) or ``passphrase``.
        source: the file (or a description).
        others_can_read: the file's mode lets its group or others read it.
    """

    secret: bytes = field(repr=False)
    form: str
    source: str = ""
    others_can_read: bool = False

    def __post_init__(self) -> None:
        if len(self.secret) != KEY_LEN:
            raise ValueError(f"a signing key is {KEY_LEN} bytes, got {len(self.secret)}")
        if not any(self.secret):
            raise ValueError("the key is all zeros (a SETUP_SIGNING of zeros turns signing off)")

    @property
    def fingerprint(self) -> str:
        """The first 8 hex digits of SHA-256 of the key: to compare two ends, not to recover it."""
        return hashlib.sha256(self.secret).hexdigest()[:8]

    def describe(self) -> str:
        """The form read and the fingerprint, e.g. ``passphrase (SHA-256), fingerprint 1a2b3c4d``."""
        form = {"raw": "32 raw bytes", "hex": "64 hex digits", "passphrase": "passphrase (SHA-256)"}[self.form]
        return f"{form}, fingerprint {self.fingerprint}"


def parse_key(data: bytes, source: str = "") -> SigningKey:
    """A key from the bytes of a key file (the forms of the module docstring).

    Raises:
        ValueError: not a key file, with the reason.
    """
    if not data:
        raise ValueError("the file is empty")
    if len(data) > _MAX_KEY_FILE_BYTES:
        raise ValueError(f"the file is {len(data)} bytes: not a key file (32 raw bytes, 64 hex digits or "
                         f"a passphrase line)")
    try:
        text: str | None = data.decode("ascii")
    except UnicodeDecodeError:
        text = None
    stripped = text.strip() if text is not None else ""
    one_line = bool(stripped) and all(c.isprintable() for c in stripped)  # no inner newline: not printable
    if len(data) == KEY_LEN and not one_line:
        return SigningKey(bytes(data), "raw", source)
    if text is None:
        raise ValueError(f"the file is {len(data)} bytes of binary: a raw key is exactly {KEY_LEN} bytes")
    if not stripped:
        raise ValueError("the file holds only whitespace")
    if not all(c.isprintable() or c in "\r\n" for c in stripped):
        raise ValueError(f"the file has control characters: not a passphrase line (printable ASCII), and a raw "
                         f"key is exactly {KEY_LEN} bytes, not {len(data)}")
    if not one_line:
        raise ValueError("the file has more than one line (one passphrase or one hex key expected)")
    if _HEX_RE.fullmatch(stripped):
        if len(stripped) == 2 * KEY_LEN:
            return SigningKey(bytes.fromhex(stripped), "hex", source)
        if len(stripped) > KEY_LEN:
            raise ValueError(f"the line is {len(stripped)} hex digits: a hex key is {2 * KEY_LEN}")
    if any(c.isspace() for c in stripped):
        raise ValueError("the passphrase has whitespace in it (MAVProxy's `signing setup` takes one word)")
    return SigningKey(passphrase_key(stripped), "passphrase", source)


def load_key(path: str | os.PathLike[str]) -> SigningKey:
    """The key in a key file (nothing logged: :class:`MavlinkSigning` says which form was read).

    Raises:
        ValueError: unreadable or not a key file, with the reason (the path included).
    """
    p = Path(path)
    try:
        if p.is_dir():
            raise ValueError(f"{p} is a directory")
        data = p.read_bytes()
        mode = p.stat().st_mode
    except OSError as exc:
        raise ValueError(f"cannot read {p}: {exc.strerror or exc}") from exc
    try:
        key = parse_key(data, str(p))
    except ValueError as exc:
        raise ValueError(f"{p}: {exc}") from exc
    return dataclasses.replace(key, others_can_read=bool(mode & 0o077))


class TimestampFile:
    """A bound, kept in a file, that every timestamp we sign with stays below: a restart starts
    at the larger of the wall clock and the bound, so timestamps never repeat across restarts
    even if the clock stepped back (module docstring).  Thread-safe."""

    def __init__(self, path: str | os.PathLike[str], lease: int = TIMESTAMP_LEASE) -> None:
        self.path = Path(path)
        self.lease = lease
        self._lock = threading.Lock()
        self._bound = 0
        self._failed = False
        try:
            text = self.path.read_text().strip()
        except FileNotFoundError:
            text = ""
        except OSError as exc:
            log.warning("cannot read the signing timestamp file %s: %s", self.path, exc)
            text = ""
        if text:
            if text.isdigit():
                self._bound = int(text)
            else:
                log.warning("the signing timestamp file %s holds %r, not a number: starting from the clock",
                            self.path, text[:40])

    @property
    def bound(self) -> int:
        """The bound of the last run (or of this one, once :meth:`reserve` wrote it)."""
        return self._bound

    def reserve(self, timestamp: int) -> None:
        """Before signing with ``timestamp``: move the bound a lease past it (written and flushed
        to disk) when it would reach it.  A write that fails is logged once; signing goes on."""
        with self._lock:
            if timestamp < self._bound:
                return
            bound = timestamp + self.lease
            tmp = self.path.with_name(self.path.name + ".tmp")
            try:
                self.path.parent.mkdir(parents=True, exist_ok=True)
                with open(tmp, "w") as fh:
                    fh.write(f"{bound}\n")
                    fh.flush()
                    os.fsync(fh.fileno())
                os.replace(tmp, self.path)
            except OSError as exc:
                if not self._failed:
                    log.warning("cannot write the signing timestamp file %s (%s): timestamps are monotonic "
                                "across restarts only while the clock does not step back", self.path, exc)
                self._failed = True
            self._bound = bound


class SigningCounters:
    """What signing dropped and let through, by kind and message name.  Thread-safe (the
    receive thread counts, the server reads)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.accepted = 0
        self._dropped: dict[str, dict[str, int]] = {k: {} for k in DROP_KINDS}
        self._allowed: dict[str, int] = {}

    def good(self) -> None:
        with self._lock:
            self.accepted += 1

    def dropped(self, kind: str, name: str) -> None:
        with self._lock:
            d = self._dropped[kind]
            d[name] = d.get(name, 0) + 1

    def allowed(self, name: str) -> None:
        with self._lock:
            self._allowed[name] = self._allowed.get(name, 0) + 1

    def count(self, kind: str, name: str | None = None) -> int:
        """Dropped of one kind (``unsigned``, ``bad_signature``, ``replayed``), of one message or all."""
        with self._lock:
            d = self._dropped[kind]
            return d.get(name, 0) if name is not None else sum(d.values())

    def as_dict(self) -> dict[str, Any]:
        """``accepted`` (well signed), ``dropped`` (per kind), ``dropped_by_message`` (per kind
        and message name) and ``allowed_unsigned`` (per message name)."""
        with self._lock:
            return {"accepted": self.accepted,
                    "dropped": {k: sum(v.values()) for k, v in self._dropped.items()},
                    "dropped_by_message": {k: dict(sorted(v.items())) for k, v in self._dropped.items()},
                    "allowed_unsigned": dict(sorted(self._allowed.items()))}


def _message_name(msg_id: int) -> str:
    cls = _mavlink.mavlink_map.get(msg_id)
    return str(cls.msgname) if cls is not None else f"MSG_{msg_id}"


class MavlinkSigning:
    """One key's signing for the pymavlink objects of a process (module docstring).

    Args:
        key: the key.
        link_id: the link id we sign with.
        allow_unsigned: message ids let through unsigned (default RADIO_STATUS, RADIO).
        timestamp_file: where the bound on our timestamps is kept across restarts (None: the
            wall clock alone).
        clock: wall-clock seconds since 1970 (tests).
    """

    def __init__(self, key: SigningKey, *, link_id: int = DEFAULT_LINK_ID,
                 allow_unsigned: Collection[int] = ALLOWED_UNSIGNED_IDS,
                 timestamp_file: str | os.PathLike[str] | None = None,
                 clock: Callable[[], float] = time.time) -> None:
        if not 0 <= link_id <= 255:
            raise ValueError(f"link_id: must be 0-255, got {link_id}")
        self.key = key
        self.link_id = link_id
        self.allow_unsigned = frozenset(allow_unsigned)
        self.timestamps = TimestampFile(timestamp_file) if timestamp_file is not None else None
        self.counters = SigningCounters()
        self._clock = clock
        log.info("MAVLink signing on: key from %s, %s; link id %d", key.source or "memory", key.describe(), link_id)
        if key.others_can_read:
            log.warning("the MAVLink signing key file %s can be read by others (chmod 600 it)", key.source)

    def now(self) -> int:
        """The wall clock as a signing timestamp."""
        return wall_timestamp(self._clock())

    def start_timestamp(self) -> int:
        """Where a new signer starts: the wall clock, or the persisted bound if that is larger."""
        bound = self.timestamps.bound if self.timestamps is not None else 0
        return max(self.now(), bound)

    def mavlink(self, file: Any, src_system: int, src_component: int) -> SignedMAVLink:
        """A pymavlink encoder/decoder signing with this key (robust parsing on)."""
        return SignedMAVLink(self, file, src_system, src_component)

    def install(self, conn: Any) -> SignedMAVLink:
        """Make a pymavlink connection (``mavutil.mavlink_connection``) sign what it sends and
        check what it receives: its ``mav`` is replaced by a :class:`SignedMAVLink`."""
        mav = self.mavlink(conn, int(conn.source_system), int(conn.source_component))
        conn.mav = mav
        return mav

    def status(self) -> dict[str, Any]:
        """For ``/api/health``: on, the key's form and the counters (never the key)."""
        return {"on": True, "key_form": self.key.form, "link_id": self.link_id,
                "allowed_unsigned_messages": sorted(_message_name(i) for i in self.allow_unsigned),
                **self.counters.as_dict()}


class SignedMAVLink(_mavlink.MAVLink):
    """A pymavlink ``MAVLink`` that signs (its timestamp brought up to the wall clock and kept
    below the persisted bound before each message) and checks signatures in the order of the C
    library, counting what it drops in its :class:`MavlinkSigning`'s counters."""

    def __init__(self, signing: MavlinkSigning, file: Any, src_system: int, src_component: int) -> None:
        super().__init__(file, srcSystem=src_system, srcComponent=src_component)
        self.robust_parsing = True
        self._auslun_signing = signing
        self._failure: str | None = None  # why the last signed message failed, for the unsigned callback
        #: the timestamp is read and written by the senders and the receive thread (a larger one
        #: received): one lock, or an increment lost between them would repeat a timestamp
        self._timestamp_lock = threading.Lock()
        s = self.signing
        s.secret_key = signing.key.secret
        s.sign_outgoing = True
        s.link_id = signing.link_id
        s.timestamp = signing.start_timestamp()
        s.allow_unsigned_callback = self._unsigned

    def send(self, mavmsg: Any, force_mavlink1: bool = False) -> None:
        sig = self._auslun_signing
        with self._timestamp_lock:
            self.signing.timestamp = max(int(self.signing.timestamp), sig.now())
            if sig.timestamps is not None:
                sig.timestamps.reserve(int(self.signing.timestamp))
            super().send(mavmsg, force_mavlink1=force_mavlink1)

    def check_signature(self, msgbuf: bytearray, srcSystem: int, srcComponent: int) -> bool:  # noqa: N803
        """The signature first, then the stream's timestamp (recorded only when both pass)."""
        secret = self.signing.secret_key
        expected = hashlib.sha256(bytes(secret) + bytes(msgbuf[:-6])).digest()[:6]
        if not hmac.compare_digest(expected, bytes(msgbuf[-6:])):
            self._failure = "bad_signature"
            return False
        link_id = msgbuf[-_SIGNATURE_BLOCK]
        low, high = struct.unpack("<IH", bytes(msgbuf[-12:-6]))
        timestamp = low + (high << 32)
        stream = (link_id, srcSystem, srcComponent)
        streams = self.signing.stream_timestamps
        last = streams.get(stream)
        if last is not None:
            if timestamp <= last:
                self._failure = "replayed"
                return False
        elif timestamp + NEW_STREAM_WINDOW < self._auslun_signing.now():
            self._failure = "replayed"  # a "new" stream more than a minute old: a recording
            return False
        streams[stream] = timestamp
        with self._timestamp_lock:
            self.signing.timestamp = max(int(self.signing.timestamp), timestamp)
        self._failure = None
        self._auslun_signing.counters.good()
        return True

    def _unsigned(self, _mav: Any, msg_id: int) -> bool:
        """pymavlink's callback for a message that is unsigned or failed :meth:`check_signature`:
        let it through if allowed, else count it as dropped."""
        kind, self._failure = self._failure or "unsigned", None
        name = _message_name(msg_id)
        sig = self._auslun_signing
        if msg_id in sig.allow_unsigned:
            sig.counters.allowed(name)
            return True
        sig.counters.dropped(kind, name)
        log.debug("dropped %s %s", kind, name)
        return False


__all__ = [
    "ALLOWED_UNSIGNED_IDS",
    "DEFAULT_LINK_ID",
    "DROP_KINDS",
    "EPOCH_2015_S",
    "KEY_LEN",
    "NEW_STREAM_WINDOW",
    "TIMESTAMP_PER_S",
    "MavlinkSigning",
    "SignedMAVLink",
    "SigningCounters",
    "SigningKey",
    "TimestampFile",
    "load_key",
    "parse_key",
    "passphrase_key",
    "wall_timestamp",
]

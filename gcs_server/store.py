"""SQLite persistence (WAL) in the data directory: missions, their detector templates, runs,
events, telemetry, and the record of each run for the replay: its states (``states``: the
compact state message, JSON, a few per mission second) and its camera-view frames (``frames``:
the frame's header, JSON, and its JPEG, keyed by run and mission time; written by
:class:`gcs_server.camera_feed.FrameRecorder`).

A run that was still ``running`` when the server stopped is marked ``interrupted`` at the
next start; nothing else is touched.  Every write is its own transaction, so a crash loses at
most the row being written (``auslun bench crash``: SIGKILLs at random moments of runs, then
``PRAGMA integrity_check`` and every mission and finished run checked).

A write that fails (a full disk: ``database or disk is full``; a file-size limit: ``disk I/O
error``) raises as before and is counted in :class:`StorageHealth` (``/api/health`` under
``storage``, ``degraded`` until none has failed for ``DEGRADED_HOLD_S``; logged at once, then at
most once every ``LOG_EVERY_S`` while it goes on): the runtime stops the active run on it, the
routes answer 503 naming the storage, and reads go on.
"""

from __future__ import annotations

import functools
import json
import logging
import math
import queue
import shutil
import sqlite3
import threading
import time
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

log = logging.getLogger(__name__)

LOG_EVERY_S = 10.0  # while writes keep failing, one log line per this many seconds
DEGRADED_HOLD_S = 30.0  # the health says degraded until no write has failed for this long

SCHEMA = """
CREATE TABLE IF NOT EXISTS missions (
    id TEXT PRIMARY KEY, name TEXT NOT NULL, body TEXT NOT NULL,
    created_at REAL NOT NULL, updated_at REAL NOT NULL);
CREATE TABLE IF NOT EXISTS runs (
    id TEXT PRIMARY KEY, mission_id TEXT NOT NULL, seed INTEGER NOT NULL, scenario TEXT,
    status TEXT NOT NULL, outcome TEXT, mode TEXT, started_at REAL NOT NULL, ended_at REAL,
    summary TEXT);
CREATE TABLE IF NOT EXISTS events (
    run_id TEXT NOT NULL, seq INTEGER NOT NULL, t_s REAL NOT NULL, kind TEXT NOT NULL,
    reason TEXT NOT NULL, data TEXT NOT NULL, PRIMARY KEY (run_id, seq));
CREATE TABLE IF NOT EXISTS telemetry (
    run_id TEXT NOT NULL, t_s REAL NOT NULL, mode TEXT NOT NULL, pod_pitch_deg REAL, pod_yaw_deg REAL,
    hfov_deg REAL, target_x_m REAL, target_y_m REAL, target_sigma_m REAL, usv_x_m REAL, usv_y_m REAL,
    usv_sigma_m REAL, usv_target_distance_m REAL);
CREATE INDEX IF NOT EXISTS telemetry_run ON telemetry (run_id, t_s);
CREATE TABLE IF NOT EXISTS states (
    run_id TEXT NOT NULL, t_s REAL NOT NULL, body TEXT NOT NULL);
CREATE INDEX IF NOT EXISTS states_run ON states (run_id, t_s);
CREATE TABLE IF NOT EXISTS frames (
    run_id TEXT NOT NULL, t_s REAL NOT NULL, frame_id INTEGER NOT NULL, header TEXT NOT NULL, jpeg BLOB NOT NULL,
    PRIMARY KEY (run_id, t_s));
CREATE TABLE IF NOT EXISTS templates (
    mission_id TEXT NOT NULL, identity TEXT NOT NULL, png BLOB NOT NULL, width_px INTEGER NOT NULL,
    height_px INTEGER NOT NULL, sha256 TEXT NOT NULL, filename TEXT, updated_at REAL NOT NULL,
    PRIMARY KEY (mission_id, identity));
"""

TELEMETRY_COLUMNS = ("t_s", "mode", "pod_pitch_deg", "pod_yaw_deg", "hfov_deg", "target_x_m", "target_y_m",
                     "target_sigma_m", "usv_x_m", "usv_y_m", "usv_sigma_m", "usv_target_distance_m")


class StorageHealth:
    """What the store's writes met, thread-safe (the writer thread and the routes): the failed
    ones counted, the last error and when; ``writes_ok`` is whether the newest write succeeded,
    ``ok`` whether none failed in the last ``DEGRADED_HOLD_S`` (decision: on a nearly full disk
    small writes still fit between failing ones, and an ``ok`` that flips at each was no
    statement of the problem)."""

    def __init__(self, data_dir: Path) -> None:
        self.data_dir = data_dir
        self._lock = threading.Lock()
        self.writes_ok = True
        self.failed_writes = 0
        self.last_error: str | None = None
        self.last_error_at: float | None = None
        self._failed_mono = -math.inf
        self._logged_at = -math.inf
        self._unlogged = 0

    @property
    def ok(self) -> bool:
        return time.monotonic() - self._failed_mono >= DEGRADED_HOLD_S

    def failed(self, what: str, exc: BaseException) -> None:
        """A write (``what``: the store method) failed with ``exc``: counted and logged (the first
        of a series at once, with the free space; then a summary every ``LOG_EVERY_S``)."""
        now = time.monotonic()
        with self._lock:
            first = self.writes_ok
            self.writes_ok, self._failed_mono = False, now
            self.failed_writes += 1
            self.last_error, self.last_error_at = f"{what}: {exc}", time.time()
            self._unlogged += 1
            due = first or now - self._logged_at >= LOG_EVERY_S
            if due:
                self._logged_at, n, self._unlogged = now, self._unlogged, 0
        if first:
            log.error("storage: a write failed (%s: %s); %s bytes free in %s", what, exc, self.free_bytes(),
                      self.data_dir)
        elif due:
            log.error("storage: %d more writes failed (last: %s: %s); %d failed in all", n, what, exc,
                      self.failed_writes)

    def succeeded(self) -> None:
        if not self.writes_ok:
            with self._lock:
                was, self.writes_ok = self.writes_ok, True
            if not was:
                log.warning("storage: writes succeed again (%d failed in all)", self.failed_writes)

    def free_bytes(self) -> int | None:
        try:
            return int(shutil.disk_usage(self.data_dir).free)
        except OSError:
            return None

    def as_dict(self) -> dict[str, Any]:
        with self._lock:
            return {"ok": self.ok, "writes_ok": self.writes_ok, "failed_writes": self.failed_writes,
                    "last_error": self.last_error, "last_error_at": self.last_error_at,
                    "free_bytes": self.free_bytes()}


_F = TypeVar("_F", bound=Callable[..., Any])


def _writes(fn: _F) -> _F:
    """A store method that writes: its sqlite3 errors are counted in the store's health (and
    raised as before), its success clears the health's failing state."""

    @functools.wraps(fn)
    def wrapper(self: Store, *args: Any, **kw: Any) -> Any:
        try:
            out = fn(self, *args, **kw)
        except sqlite3.Error as exc:
            self.health.failed(fn.__name__, exc)
            raise
        self.health.succeeded()
        return out

    return wrapper  # type: ignore[return-value]


class BackgroundWriter:
    """Runs store writes on one worker thread, in order, so that the event loop never waits
    for SQLite.  ``close()`` drains the queue.  A write that fails is dropped: a sqlite3 error
    is counted and logged by the store (:class:`StorageHealth`), anything else (a bug) is logged
    with its traceback and counted in ``errors``; the writes after it go on."""

    def __init__(self) -> None:
        self._q: queue.Queue[tuple[Any, tuple[Any, ...]] | None] = queue.Queue()
        self.errors = 0
        self._thread = threading.Thread(target=self._run, name="store-writer", daemon=True)
        self._thread.start()

    @property
    def pending(self) -> int:
        """Writes queued and not yet done."""
        return self._q.qsize()

    def submit(self, fn: Any, *args: Any) -> None:
        self._q.put((fn, args))

    def _run(self) -> None:
        while True:
            item = self._q.get()
            if item is None:
                return
            fn, args = item
            try:
                fn(*args)
            except sqlite3.Error:
                pass  # counted and logged by the store's health
            except Exception:
                self.errors += 1
                log.exception("store write %s failed", getattr(fn, "__name__", fn))

    def close(self) -> None:
        self._q.put(None)
        self._thread.join(timeout=10)


class Store:
    """The GCS database.  Thread-safe (one connection, a lock)."""

    def __init__(self, data_dir: Path) -> None:
        data_dir.mkdir(parents=True, exist_ok=True)
        self.health = StorageHealth(data_dir)
        self.path = data_dir / "auslun.sqlite3"
        self._db = sqlite3.connect(self.path, check_same_thread=False, isolation_level=None)
        self._db.row_factory = sqlite3.Row
        self._lock = threading.Lock()
        with self._lock:
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=NORMAL")
            self._db.executescript(SCHEMA)
            try:
                self.interrupted = self._db.execute(
                    "UPDATE runs SET status='interrupted', ended_at=? WHERE status='running'", (time.time(),)).rowcount
            except sqlite3.Error as exc:  # e.g. a full disk: the server starts, reads, and says so
                self.interrupted = 0
                self.health.failed("mark_interrupted", exc)

    def close(self) -> None:
        with self._lock:
            self._db.close()

    def _q(self, sql: str, args: tuple[Any, ...] = ()) -> list[sqlite3.Row]:
        with self._lock:
            return list(self._db.execute(sql, args))

    # ------------------------------------------------------------------ missions
    @_writes
    def create_mission(self, name: str, body: dict[str, Any]) -> dict[str, Any]:
        mid = uuid.uuid4().hex[:12]
        now = time.time()
        self._q("INSERT INTO missions VALUES (?, ?, ?, ?, ?)", (mid, name, json.dumps(body), now, now))
        return self.get_mission(mid) or {}

    @_writes
    def update_mission(self, mid: str, name: str, body: dict[str, Any]) -> dict[str, Any] | None:
        with self._lock:
            n = self._db.execute("UPDATE missions SET name=?, body=?, updated_at=? WHERE id=?",
                                 (name, json.dumps(body), time.time(), mid)).rowcount
        return self.get_mission(mid) if n else None

    @_writes
    def delete_mission(self, mid: str) -> bool:
        with self._lock:
            self._db.execute("BEGIN")
            try:
                n = self._db.execute("DELETE FROM missions WHERE id=?", (mid,)).rowcount
                self._db.execute("DELETE FROM templates WHERE mission_id=?", (mid,))
                self._db.execute("COMMIT")
            except BaseException:
                self._db.execute("ROLLBACK")
                raise
            return bool(n)

    def get_mission(self, mid: str) -> dict[str, Any] | None:
        rows = self._q("SELECT * FROM missions WHERE id=?", (mid,))
        if not rows:
            return None
        r = rows[0]
        return {"id": r["id"], "name": r["name"], "created_at": r["created_at"], "updated_at": r["updated_at"],
                "mission": json.loads(r["body"])}

    def list_missions(self) -> list[dict[str, Any]]:
        return [{"id": r["id"], "name": r["name"], "created_at": r["created_at"], "updated_at": r["updated_at"]}
                for r in self._q("SELECT id, name, created_at, updated_at FROM missions ORDER BY created_at")]

    # ------------------------------------------------------------------ detector templates
    @_writes
    def put_template(self, mid: str, identity: str, png: bytes, width_px: int, height_px: int,
                     filename: str | None) -> dict[str, Any] | None:
        """Store (or replace) a mission's template image; None if the mission does not exist."""
        import hashlib

        digest = hashlib.sha256(png).hexdigest()
        with self._lock:
            if not self._db.execute("SELECT 1 FROM missions WHERE id=?", (mid,)).fetchone():
                return None
            self._db.execute("INSERT OR REPLACE INTO templates VALUES (?,?,?,?,?,?,?,?)",
                             (mid, identity, png, width_px, height_px, digest, filename, time.time()))
        return self.template_info(mid, identity)

    def template_info(self, mid: str, identity: str) -> dict[str, Any] | None:
        rows = self._q("SELECT mission_id, identity, width_px, height_px, sha256, filename, updated_at FROM templates "
                       "WHERE mission_id=? AND identity=?", (mid, identity))
        return dict(rows[0]) if rows else None

    def list_templates(self, mid: str) -> list[dict[str, Any]]:
        return [dict(r) for r in self._q("SELECT mission_id, identity, width_px, height_px, sha256, filename, "
                                         "updated_at FROM templates WHERE mission_id=? ORDER BY identity", (mid,))]

    def template_png(self, mid: str, identity: str) -> bytes | None:
        rows = self._q("SELECT png FROM templates WHERE mission_id=? AND identity=?", (mid, identity))
        return bytes(rows[0]["png"]) if rows else None

    @_writes
    def delete_template(self, mid: str, identity: str) -> bool:
        with self._lock:
            return bool(self._db.execute("DELETE FROM templates WHERE mission_id=? AND identity=?",
                                         (mid, identity)).rowcount)

    # ------------------------------------------------------------------ runs
    @_writes
    def create_run(self, mission_id: str, seed: int, scenario: dict[str, Any] | None) -> str:
        rid = uuid.uuid4().hex[:12]
        self._q("INSERT INTO runs (id, mission_id, seed, scenario, status, mode, started_at) VALUES (?,?,?,?,?,?,?)",
                (rid, mission_id, seed, json.dumps(scenario) if scenario else None, "running", "IDLE", time.time()))
        return rid

    @_writes
    def finish_run(self, rid: str, status: str, outcome: str | None, summary: dict[str, Any]) -> None:
        self._q("UPDATE runs SET status=?, outcome=?, ended_at=?, summary=? WHERE id=?",
                (status, outcome, time.time(), json.dumps(summary, default=float), rid))

    @_writes
    def set_run_mode(self, rid: str, mode: str) -> None:
        self._q("UPDATE runs SET mode=? WHERE id=?", (mode, rid))

    def get_run(self, rid: str) -> dict[str, Any] | None:
        rows = self._q("SELECT * FROM runs WHERE id=?", (rid,))
        if not rows:
            return None
        r = rows[0]
        modes = [{"t": e["t_s"], "mode": json.loads(e["data"]).get("to"), "reason": e["reason"]}
                 for e in self._q("SELECT t_s, reason, data FROM events WHERE run_id=? AND kind='mode' ORDER BY seq",
                                  (rid,))]
        summary = json.loads(r["summary"]) if r["summary"] else None
        return {**self._run_row(r, summary), "modes": modes, "summary": summary}

    def list_runs(self) -> list[dict[str, Any]]:
        """Every run, oldest first, with its seed, its mission's name and the figures of its summary."""
        return [self._run_row(r, json.loads(r["summary"]) if r["summary"] else None)
                for r in self._q("SELECT runs.*, missions.name AS mission_name FROM runs LEFT JOIN missions "
                                 "ON missions.id = runs.mission_id ORDER BY runs.started_at")]

    def _run_row(self, r: sqlite3.Row, summary: dict[str, Any] | None) -> dict[str, Any]:
        """A run's columns and the figures an operator compares runs by (None where the run has none)."""
        keys = r.keys()
        name = r["mission_name"] if "mission_name" in keys else self._mission_name(r["mission_id"])
        s = summary if isinstance(summary, dict) else {}
        rec = s.get("recoveries") if isinstance(s.get("recoveries"), list) else None
        return {"id": r["id"], "mission_id": r["mission_id"], "mission_name": name, "seed": r["seed"],
                "status": r["status"], "outcome": r["outcome"], "mode": r["mode"], "started_at": r["started_at"],
                "ended_at": r["ended_at"], "time_to_handoff_s": _number(s.get("time_to_handoff_s")),
                "target_error_m": _number(s.get("target_error_m")),
                "recoveries": None if rec is None else len(rec),
                "recoveries_succeeded": None if rec is None else sum(1 for x in rec if isinstance(x, dict)
                                                                     and x.get("success")),
                "mission_time_s": _number(s.get("sim_time_s"))}

    def delete_run(self, rid: str) -> bool:
        """Delete a run and everything recorded of it (events, telemetry, states, camera frames), in
        one transaction; False for an unknown run.  The caller makes sure it is not the active one."""
        with self._lock:
            self._db.execute("BEGIN")
            try:
                n = self._db.execute("DELETE FROM runs WHERE id=?", (rid,)).rowcount
                for table in ("events", "telemetry", "states", "frames"):
                    self._db.execute(f"DELETE FROM {table} WHERE run_id=?", (rid,))  # noqa: S608 - fixed names
                self._db.execute("COMMIT")
            except BaseException:
                self._db.execute("ROLLBACK")
                raise
            return bool(n)

    def _mission_name(self, mid: str) -> str | None:
        rows = self._q("SELECT name FROM missions WHERE id=?", (mid,))
        return rows[0]["name"] if rows else None

    # ------------------------------------------------------------------ events and telemetry
    @_writes
    def add_events(self, rid: str, first_seq: int, events: list[dict[str, Any]]) -> None:
        rows = [(rid, first_seq + i, float(e["t_s"]), e["kind"], e["reason"], json.dumps(e.get("data", {}),
                                                                                          default=float))
                for i, e in enumerate(events)]
        with self._lock:
            self._db.executemany("INSERT INTO events VALUES (?,?,?,?,?,?)", rows)

    def events(self, rid: str) -> list[dict[str, Any]]:
        return [{"t_s": r["t_s"], "kind": r["kind"], "reason": r["reason"], **json.loads(r["data"])}
                for r in self._q("SELECT * FROM events WHERE run_id=? ORDER BY seq", (rid,))]

    @_writes
    def add_telemetry(self, rid: str, row: dict[str, Any]) -> None:
        self._q(f"INSERT INTO telemetry (run_id, {', '.join(TELEMETRY_COLUMNS)}) VALUES "
                f"(?, {', '.join('?' * len(TELEMETRY_COLUMNS))})", (rid, *(row.get(c) for c in TELEMETRY_COLUMNS)))

    def telemetry(self, rid: str) -> list[tuple[Any, ...]]:
        return [tuple(r) for r in self._q(f"SELECT {', '.join(TELEMETRY_COLUMNS)} FROM telemetry WHERE run_id=? "
                                          "ORDER BY t_s", (rid,))]

    # ------------------------------------------------------------------ the replay record
    @_writes
    def add_state(self, rid: str, t_s: float, state: dict[str, Any]) -> None:
        """One recorded state of a run (the compact state message, for the replay)."""
        self._q("INSERT INTO states VALUES (?, ?, ?)", (rid, float(t_s), json.dumps(state, separators=(",", ":"))))

    def state_count(self, rid: str) -> int:
        return int(self._q("SELECT COUNT(*) FROM states WHERE run_id=?", (rid,))[0][0])

    @_writes
    def thin_states(self, rid: str) -> int:
        """Halve a run's record: drop every other state (the first and last are kept); returns
        the number left.  The runtime calls it when a run's record reaches its bound."""
        with self._lock:
            self._db.execute("DELETE FROM states WHERE rowid IN (SELECT rowid FROM (SELECT rowid, ROW_NUMBER() "
                             "OVER (ORDER BY t_s, rowid) AS n, COUNT(*) OVER () AS c FROM states WHERE run_id=?) "
                             "WHERE n % 2 = 0 AND n < c)", (rid,))
            return int(self._db.execute("SELECT COUNT(*) FROM states WHERE run_id=?", (rid,)).fetchone()[0])

    def last_state(self, rid: str) -> dict[str, Any] | None:
        """A run's last recorded state (None without one)."""
        rows = self._q("SELECT body FROM states WHERE run_id=? ORDER BY t_s DESC, rowid DESC LIMIT 1", (rid,))
        return json.loads(rows[0]["body"]) if rows else None

    def states(self, rid: str) -> list[dict[str, Any]]:
        """A run's recorded states, in mission time order."""
        return [json.loads(r["body"]) for r in self._q("SELECT body FROM states WHERE run_id=? ORDER BY t_s, rowid",
                                                       (rid,))]

    # ------------------------------------------------------------------ the replay's camera frames
    def add_frame(self, rid: str, t_s: float, frame_id: int, header: dict[str, Any], jpeg: bytes) -> None:
        """One recorded camera-view frame of a run (a second one at the same mission time replaces it)."""
        self._q("INSERT OR REPLACE INTO frames VALUES (?, ?, ?, ?, ?)",
                (rid, float(t_s), int(frame_id), json.dumps(header, separators=(",", ":"), allow_nan=False),
                 sqlite3.Binary(jpeg)))

    def frame_index(self, rid: str) -> list[tuple[float, int, int]]:
        """(mission time, frame id, JPEG bytes) of each recorded frame of a run, in time order."""
        return [(float(r[0]), int(r[1]), int(r[2])) for r in
                self._q("SELECT t_s, frame_id, length(jpeg) FROM frames WHERE run_id=? ORDER BY t_s", (rid,))]

    def frame_at(self, rid: str, t_s: float) -> tuple[dict[str, Any], bytes] | None:
        """(header, JPEG) of the run's frame recorded at or just before mission time ``t_s``; None
        without one."""
        rows = self._q("SELECT header, jpeg FROM frames WHERE run_id=? AND t_s<=? ORDER BY t_s DESC LIMIT 1",
                       (rid, float(t_s)))
        return (json.loads(rows[0]["header"]), bytes(rows[0]["jpeg"])) if rows else None

    def frame_count(self, rid: str) -> int:
        return int(self._q("SELECT COUNT(*) FROM frames WHERE run_id=?", (rid,))[0][0])

    def thin_frames(self, rid: str) -> int:
        """Halve a run's recorded frames: drop every other one (the first and last are kept);
        returns the number left (the recorder calls it when a run's frames reach their bound)."""
        with self._lock:
            self._db.execute("DELETE FROM frames WHERE rowid IN (SELECT rowid FROM (SELECT rowid, ROW_NUMBER() "
                             "OVER (ORDER BY t_s) AS n, COUNT(*) OVER () AS c FROM frames WHERE run_id=?) "
                             "WHERE n % 2 = 0 AND n < c)", (rid,))
            return int(self._db.execute("SELECT COUNT(*) FROM frames WHERE run_id=?", (rid,)).fetchone()[0])


def _number(v: Any) -> float | None:
    """A finite number of a stored summary, else None."""
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) and v == v and abs(v) != float("inf") \
        else None

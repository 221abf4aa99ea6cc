"""A store that cannot write (a full disk, here SQLite's ``max_page_count`` on the store's own
connection, the in-process stand-in for the real full disk of ``tests/integration/test_reliability.py``):
the failures are counted and logged, the run stops with a ``storage`` event, ``/api/health`` says
``degraded`` with the error, writes answer 503 naming the storage, reads go on; with room again
the store takes writes and the aborted run's end."""

from __future__ import annotations

import json
import logging
import sqlite3
import time
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from gcs_server import store as store_module
from gcs_server.app import create_app
from gcs_server.settings import Settings
from gcs_server.store import Store

CASES = Path(__file__).resolve().parents[2] / "auslun_core" / "cases"


def _limit(store: Store, pages: int | None) -> None:
    """No page more than now (None), then the free room of those filled to the last bytes; or
    ``pages`` pages allowed."""
    with store._lock:  # the test's hand on the store's connection
        n = pages if pages is not None else store._db.execute("PRAGMA page_count").fetchone()[0]
        store._db.execute(f"PRAGMA max_page_count={int(n)}")
        if pages is not None:
            return
        for size in (4000, 1000, 250, 60, 1):
            try:
                while True:
                    store._db.execute("INSERT INTO states VALUES ('filler', 0, ?)", ("x" * size,))
            except sqlite3.OperationalError:
                pass


def test_store_health_counts_failed_writes_and_recovers(tmp_path: Path, caplog: pytest.LogCaptureFixture,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    store = Store(tmp_path)
    try:
        assert store.health.as_dict()["ok"] is True
        _limit(store, None)
        with pytest.raises(sqlite3.OperationalError, match="full"):
            store.add_state("r1", 0.0, {"blob": "x" * 4000})
        h = store.health.as_dict()
        assert h["ok"] is False and h["writes_ok"] is False and h["failed_writes"] == 1
        assert "add_state: database or disk is full" in h["last_error"]
        assert any("storage: a write failed" in r.getMessage() for r in caplog.records if r.levelno >= logging.ERROR)
        assert store.list_missions() == []  # reads go on
        _limit(store, 10**6)
        store.add_state("r1", 9999.0, {"ok": True})
        h = store.health.as_dict()
        assert h["writes_ok"] is True and h["ok"] is False and h["failed_writes"] == 1  # still degraded for a while
        monkeypatch.setattr(store_module, "DEGRADED_HOLD_S", 0.0)
        assert store.health.as_dict()["ok"] is True
    finally:
        store.close()


def test_a_full_store_stops_the_run_with_a_storage_event(tmp_path: Path) -> None:
    settings = Settings(data_dir=tmp_path / "var", speed=20.0, viser_port=0, scene=False)
    with TestClient(create_app(settings)) as c:
        hdr = {"Authorization": f"Bearer {c.app.state.token}"}
        mission = json.loads((CASES / "bay.json").read_text())
        mid = c.post("/api/missions", json={"mission": mission}, headers=hdr).json()["id"]
        events: list[dict[str, Any]] = []
        with c.websocket_connect("/ws/state") as ws:
            ws.receive_json()
            rid = c.post("/api/runs", json={"mission_id": mid}, headers=hdr).json()["id"]
            _limit(c.app.state.store, None)  # from now on the disk is full
            t0 = time.monotonic()
            st = ws.receive_json()
            while st["status"] == "running" and time.monotonic() - t0 < 30:
                events.extend(st["events"])
                st = ws.receive_json()
            events.extend(st["events"])
        assert st["status"] == "aborted" and st["mode"] == "ABORTED", st["status"]
        storage = [e for e in events if e["kind"] == "storage"]
        assert storage and "storage failed" in storage[0]["reason"] and "full" in storage[0]["reason"]
        h = c.get("/api/health").json()
        assert h["status"] == "degraded" and h["storage"]["ok"] is False and h["storage"]["failed_writes"] >= 1
        assert "database or disk is full" in h["storage"]["last_error"]
        big = dict(mission, notes="m" * 8000)  # kept and ignored: more than the free room left in the pages
        r = c.post("/api/missions", json={"mission": big}, headers=hdr)
        assert r.status_code == 503 and r.json()["detail"].startswith("storage: database or disk is full")
        assert c.get("/api/missions").status_code == 200 and c.get(f"/api/runs/{rid}").status_code == 200
        # room again: writes go through, and the next start stores the aborted run's end first
        _limit(c.app.state.store, 10**6)
        with c.app.state.store._lock:
            c.app.state.store._db.execute("DELETE FROM states WHERE run_id='filler'")
        assert c.post("/api/missions", json={"mission": big}, headers=hdr).status_code == 201
        h = c.get("/api/health").json()
        assert h["storage"]["writes_ok"] is True and h["status"] == "degraded"  # until 30 s without a failure
        nxt = c.post("/api/runs", json={"mission_id": mid}, headers=hdr)
        assert nxt.status_code == 201
        t0 = time.monotonic()
        while c.get(f"/api/runs/{rid}").json()["status"] == "running" and time.monotonic() - t0 < 10:
            time.sleep(0.05)
        assert c.get(f"/api/runs/{rid}").json()["status"] == "aborted"
        c.post(f"/api/runs/{nxt.json()['id']}/abort", headers=hdr)

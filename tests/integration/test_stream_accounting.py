"""The state stream's accounting (``gcs_server.api.ws``): numbered messages, never two sends back
to back after a stall of the loop, and the events of a message replaced in a slow client's
mailbox carried over to the one that replaced it."""

from __future__ import annotations

import asyncio
import json
import time
from typing import Any

import pytest

from gcs_server.api import ws
from gcs_server.api.ws import Broadcaster


def _events(n: int) -> Any:
    """A take_events callable that gives one new event per call."""
    count = {"n": 0}

    def take() -> list[dict[str, Any]]:
        count["n"] += 1
        return [{"t_s": float(count["n"]), "kind": "mode", "reason": f"event {count['n']}"}][:n]

    return take


def test_a_client_that_keeps_up_sees_every_number_even_after_a_stall() -> None:
    """After the loop stalled (here 0.3 s of blocking work, as when the process is descheduled)
    the late slot's send and the next one came back to back, and every client lost one."""

    async def main() -> tuple[list[int], int]:
        b = Broadcaster(lambda: {"status": "running", "events": []}, rate_hz=10.0)
        q: asyncio.Queue[Any] = asyncio.Queue(maxsize=1)
        b.clients.add(q)
        seqs: list[int] = []

        async def consume() -> None:
            while True:
                seqs.append(json.loads((await q.get()).text)["seq"])

        async def publish() -> None:  # a run publishing states at 200 Hz
            while True:
                b.notify()
                await asyncio.sleep(0.005)

        tasks = [asyncio.create_task(consume()), asyncio.create_task(publish())]
        b.start()
        await asyncio.sleep(0.35)
        for _ in range(3):
            time.sleep(0.3)  # the stall: nothing on this loop runs
            await asyncio.sleep(0.4)
        await b.stop()
        for t in tasks:
            t.cancel()
        return seqs, b.replaced

    seqs, replaced = asyncio.run(main())
    assert len(seqs) >= 10
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs))), seqs  # no gap
    assert replaced == 0


def test_a_replaced_message_hands_its_events_on() -> None:
    async def main() -> tuple[Any, Broadcaster]:
        b = Broadcaster(lambda: {"status": "running", "t_s": 1.0}, rate_hz=100.0, take_events=_events(1))
        q: asyncio.Queue[Any] = asyncio.Queue(maxsize=1)
        b.clients.add(q)  # a client that does not read
        b.start()
        for _ in range(3):
            b.notify()
            await asyncio.sleep(0.05)
        await b.stop()
        return json.loads(q.get_nowait().text), b

    msg, b = asyncio.run(main())
    assert msg["seq"] == b.seq == 3
    assert [e["reason"] for e in msg["events"]] == ["event 1", "event 2", "event 3"]
    assert b.replaced == 2 and b.delivered == 3 and b.events_dropped == 0
    assert b.stats() == {"viewers": 1, "published": 3, "delivered": 3, "replaced": 2, "events_dropped": 0}


def test_events_waiting_for_a_stuck_client_are_bounded_and_counted(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(ws, "MAX_MERGED_EVENTS", 2)

    async def main() -> tuple[Any, Broadcaster]:
        b = Broadcaster(lambda: {"status": "running"}, rate_hz=100.0, take_events=_events(1))
        q: asyncio.Queue[Any] = asyncio.Queue(maxsize=1)
        b.clients.add(q)
        b.start()
        for _ in range(4):
            b.notify()
            await asyncio.sleep(0.05)
        await b.stop()
        return json.loads(q.get_nowait().text), b

    msg, b = asyncio.run(main())
    assert [e["reason"] for e in msg["events"]] == ["event 3", "event 4"]  # the newest kept
    assert b.events_dropped == 2

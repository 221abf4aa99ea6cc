"""WS /ws/state: the live state at the configured rate, to every client; GET /api/state: the
latest one, for scripts that poll.  Both carry one message type,
:class:`~gcs_server.schemas.StateMessage` (in the OpenAPI schema).  Who may read them (open on
loopback, a token off it; pages of other origins never): :mod:`gcs_server.access`.

One broadcaster task sends the runtime's state when a new one is published (the runtime
calls :meth:`Broadcaster.notify`), at most ``state_rate_hz`` times a second, and once a
second while idle; each client has a one-slot mailbox that always holds the newest state
(older ones are dropped), so a slow client only loses its own stale states and never slows
the runtime or the others.  A client that connects mid-run gets the current state at once.

Events are not states: each broadcast message carries every event of the run since the
previous broadcast (taken from the runtime, so each goes out once), and a message replaced
in a client's mailbox hands its events on to the one that replaces it, so a slow client gets
the newest state *and* every event (up to ``MAX_MERGED_EVENTS`` waiting for one client: past
that the oldest are dropped and counted in ``events_dropped``, for a client that stopped
reading without closing).

Accounting (the reliability evidence, ``auslun bench soak``): every broadcast message carries
``seq``, 1, 2, ... from the server's start (the catch-up state sent at connection carries none,
nor does ``GET /api/state``).  A client that keeps up sees every number; a gap is states that
were replaced in its mailbox before it took them, which the server counts (``replaced``, in
``/api/health`` under ``stream``).  So a "lost" message is one published and never delivered
to a client connected at the time; replacement is its one cause (the socket is TCP), and it is
counted on both sides.
"""

from __future__ import annotations

import asyncio
import json
import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from fastapi import APIRouter, WebSocket, WebSocketDisconnect

from gcs_server.api.deps import RuntimeDep
from gcs_server.schemas import StateMessage

log = logging.getLogger(__name__)

router = APIRouter(tags=["stream"])


MAX_MERGED_EVENTS = 1000


@dataclass
class _Message:
    """A message in a client's mailbox: its text, and the state and events it was made of
    (kept to merge the events into a message that replaces it)."""

    text: str
    state: dict[str, Any] = field(default_factory=dict)
    events: list[dict[str, Any]] = field(default_factory=list)
    seq: int | None = None


class Broadcaster:
    """The state stream's sender (the module docstring).

    Args:
        get_state: the runtime's newest state (a JSON-ready dict).
        rate_hz: the highest message rate.
        take_events: the events since the last call (each once); None: the state's own ``events``.
    """

    def __init__(self, get_state: Callable[[], dict[str, Any]], rate_hz: float,
                 take_events: Callable[[], list[dict[str, Any]]] | None = None) -> None:
        self.get_state = get_state
        self.period_s = 1.0 / rate_hz
        self.take_events = take_events
        self.clients: set[asyncio.Queue[_Message]] = set()
        self._task: asyncio.Task[None] | None = None
        self._new = asyncio.Event()
        self.seq = 0  # the last broadcast message's number
        self.delivered = 0  # messages put into a client's mailbox
        self.replaced = 0  # of them, replaced by a newer one before the client took them
        self.events_dropped = 0  # events of replaced messages past MAX_MERGED_EVENTS for one client

    def stats(self) -> dict[str, int]:
        """For ``/api/health``: viewers connected, messages published and put into mailboxes,
        how many of those were replaced unsent, and events dropped (the module docstring)."""
        return {"viewers": len(self.clients), "published": self.seq, "delivered": self.delivered,
                "replaced": self.replaced, "events_dropped": self.events_dropped}

    def notify(self) -> None:
        """A new state is available (call from the event loop's thread)."""
        self._new.set()

    def start(self) -> None:
        self._task = asyncio.get_running_loop().create_task(self._run(), name="broadcaster")

    async def stop(self) -> None:
        """Cancel the loop and wait for it; cancelled again (each second) if a cancellation was
        lost, so the server's shutdown cannot hang on it."""
        task = self._task
        if task is None:
            return
        task.cancel()
        while not task.done():
            done, _ = await asyncio.wait({task}, timeout=1.0)
            if not done:
                log.warning("broadcaster still running 1 s after its cancellation: cancelled again")
                task.cancel()
        try:
            await task
        except asyncio.CancelledError:
            pass

    def current(self) -> str:
        return json.dumps(self.get_state(), default=float)

    async def _run(self) -> None:
        loop = asyncio.get_running_loop()
        next_slot = loop.time()
        last_sent = -float("inf")
        while True:
            try:
                # asyncio.timeout, not wait_for: Python 3.11's wait_for returns normally when it is
                # cancelled just as the event is set, and the server's shutdown then waited forever
                async with asyncio.timeout(1.0):
                    await self._new.wait()
            except TimeoutError:
                pass  # idle: send the (unchanged) state as a heartbeat
            self._new.clear()
            # rate limit on a grid of slots one period apart, a half-period early allowed: a
            # late send does not delay every later one; but never two sends less than half a
            # period apart: after a stall of the loop (the process descheduled, ~100 ms) the late
            # slot's send and the next one came back to back, the second before any client had
            # taken the first, and every client lost a message (``bench soak``)
            earliest = max(next_slot - 0.5 * self.period_s, last_sent + 0.5 * self.period_s)
            now = loop.time()
            if now < earliest:
                await asyncio.sleep(earliest - now)
            next_slot = max(next_slot + self.period_s, loop.time())
            last_sent = loop.time()
            self.seq += 1
            st = self.get_state()
            events = list(st.get("events") or []) if self.take_events is None else self.take_events()
            msg = _Message(json.dumps({**st, "events": events, "seq": self.seq}, default=float), st, events, self.seq)
            for q in list(self.clients):
                self._put(q, msg)
            await asyncio.sleep(0)  # the clients' senders take it before anything else runs here

    def _put(self, q: asyncio.Queue[_Message], msg: _Message) -> None:
        """Into a client's mailbox; a message still there is replaced, its events carried over."""
        if q.full():
            try:
                old = q.get_nowait()
            except asyncio.QueueEmpty:
                pass
            else:
                self.replaced += 1
                if old.events:
                    events = old.events + msg.events
                    if len(events) > MAX_MERGED_EVENTS:
                        self.events_dropped += len(events) - MAX_MERGED_EVENTS
                        events = events[-MAX_MERGED_EVENTS:]
                    msg = _Message(json.dumps({**msg.state, "events": events, "seq": msg.seq}, default=float),
                                   msg.state, events, msg.seq)
        q.put_nowait(msg)
        self.delivered += 1


@router.websocket("/ws/state")
async def state(ws: WebSocket) -> None:
    b: Broadcaster = ws.app.state.broadcaster
    await ws.accept()
    q: asyncio.Queue[_Message] = asyncio.Queue(maxsize=1)
    q.put_nowait(_Message(b.current()))
    b.clients.add(q)
    try:
        while True:
            msg = await q.get()
            await ws.send_text(msg.text)
    except (WebSocketDisconnect, RuntimeError):
        pass
    finally:
        b.clients.discard(q)


@router.get("/api/state", response_model=StateMessage)
def current_state(runtime: RuntimeDep) -> dict[str, Any]:
    """The latest live state: the message ``/ws/state`` streams (its ``events`` are those not yet
    streamed).  Read-only, like the stream, so no token is needed."""
    return runtime.state

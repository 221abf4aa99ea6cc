"""WS /ws/state: the live state at the configured rate, to every client; GET /api/state: the
latest one, for scripts that poll.  Both carry one message type,
:class:`~gcs_server.schemas.StateMessage` (in the OpenAPI schema).  Who may read them (open on
loopback, a token off it; pages of other origins never): :mod:`gcs_server.access`.

One broadcaster task sends the runtime's state when a new one is published (the runtime
calls :meth:`Broadcaster.notify`), at most ``state_rate_hz`` times a second, and once a
second while idle; each client has a one-slot mailbox that always holds the newest state
(older ones are dropped), so a slow client only loses its own stale messages and never slows
the runtime or the others.  A client that connects mid-run gets the current state at once.
"""

from __future__ import annotations

import asyncio
import json
import logging
from typing import Any

from fastapi import APIRouter, WebSocket, WebSocketDisconnect

from gcs_server.api.deps import RuntimeDep
from gcs_server.schemas import StateMessage

log = logging.getLogger(__name__)

router = APIRouter(tags=["stream"])


class Broadcaster:
    def __init__(self, get_state: Any, rate_hz: float, after_send: Any = None) -> None:
        self.get_state = get_state
        self.period_s = 1.0 / rate_hz
        self.after_send = after_send
        self.clients: set[asyncio.Queue[str]] = set()
        self._task: asyncio.Task[None] | None = None
        self._new = asyncio.Event()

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
            # late send does not delay every later one
            earliest = next_slot - 0.5 * self.period_s
            now = loop.time()
            if now < earliest:
                await asyncio.sleep(earliest - now)
            next_slot = max(next_slot + self.period_s, loop.time())
            msg = self.current()
            if self.after_send is not None:
                self.after_send()
            for q in list(self.clients):
                if q.full():
                    try:
                        q.get_nowait()
                    except asyncio.QueueEmpty:
                        pass
                q.put_nowait(msg)


@router.websocket("/ws/state")
async def state(ws: WebSocket) -> None:
    b: Broadcaster = ws.app.state.broadcaster
    await ws.accept()
    q: asyncio.Queue[str] = asyncio.Queue(maxsize=1)
    q.put_nowait(b.current())
    b.clients.add(q)
    try:
        while True:
            msg = await q.get()
            await ws.send_text(msg)
    except (WebSocketDisconnect, RuntimeError):
        pass
    finally:
        b.clients.discard(q)


@router.get("/api/state", response_model=StateMessage)
def current_state(runtime: RuntimeDep) -> dict[str, Any]:
    """The latest live state: the message ``/ws/state`` streams (its ``events`` are those not yet
    streamed).  Read-only, like the stream, so no token is needed."""
    return runtime.state

"""WS /ws/video: the pod's live image with that frame's detection boxes, for the console's camera
view; GET /api/video: the feed's counters.  Read-only, like ``/ws/state`` (open on loopback, a
token off it: :mod:`gcs_server.access`).

Each frame is one binary message (:func:`gcs_server.camera_feed.pack`: 4-byte big-endian header
length, UTF-8 JSON header, JPEG).  A text message ``{"type": "status", ...}`` comes at the
connection and then each second without a frame, saying why (``state``: no run, run ended,
waiting for the video stream, ...).  ``?fps=N`` asks for a lower rate than the server's
``--video-view-fps`` (the cap).  Frames for the view are made only while a client is connected
(those of the run's record for the replay are made anyway: ``GET /api/runs/{id}/frames``); each
client has a one-slot mailbox holding the newest frame (:class:`gcs_server.camera_feed.VideoClient`).

Flow control: one frame in flight per client.  The client sends the text message ``ack`` when
it has drawn a frame; the next frame (the newest in its mailbox) is sent then, or after
``ACK_TIMEOUT_S`` without an acknowledgement.  Without it the socket buffers would hold many
frames (100 kB each) for a client slower than the feed, and every one of them would be drawn
late: the newest-wins mailbox must be the only queue.
"""

from __future__ import annotations

import asyncio
import logging
from typing import Any

from fastapi import APIRouter, Request, WebSocket, WebSocketDisconnect

from gcs_server.api.deps import RuntimeDep
from gcs_server.camera_feed import CameraFeed
from gcs_server.runtime import Runtime

log = logging.getLogger(__name__)

router = APIRouter(tags=["stream"])

#: a status message after this long without a frame (s)
STATUS_PERIOD_S = 1.0
#: the next frame goes to a client that has not acknowledged the last one after this long (s)
ACK_TIMEOUT_S = 1.0


def _status(feed: CameraFeed, runtime: Runtime, fps: float) -> dict[str, Any]:
    return {"type": "status", "state": feed.describe(runtime.simulator, runtime.active), "fps": fps,
            "max_fps": feed.max_fps, "source": "video" if feed.video is not None else "sim"}


async def _read_acks(ws: WebSocket, acked: asyncio.Event) -> None:
    """Read the client's messages until it closes: each ``ack`` (a frame drawn) sets ``acked``."""
    while True:
        msg = await ws.receive()
        if msg.get("type") == "websocket.disconnect":
            return
        text = msg.get("text")
        if text is not None and text.startswith("ack"):
            acked.set()


@router.websocket("/ws/video")
async def video(ws: WebSocket, fps: float | None = None) -> None:
    feed: CameraFeed = ws.app.state.camera_feed
    runtime: Runtime = ws.app.state.runtime
    await ws.accept()
    client = feed.add_client(fps)
    loop = asyncio.get_running_loop()
    acked = asyncio.Event()
    acked.set()
    closed = loop.create_task(_read_acks(ws, acked), name="video-client-reader")
    try:
        await ws.send_json(_status(feed, runtime, client.fps))
        last_sent = loop.time()
        while not closed.done():
            getter = loop.create_task(client.queue.get())
            done, _ = await asyncio.wait({getter, closed}, timeout=STATUS_PERIOD_S,
                                         return_when=asyncio.FIRST_COMPLETED)
            if getter in done:
                msg = getter.result()
                await _until_acked(acked, closed)
                if client.queue.full():  # a newer frame came while the client was drawing the last one
                    msg = client.queue.get_nowait()
                    client.replaced += 1
                acked.clear()
                await ws.send_bytes(msg)
                last_sent = loop.time()
                continue
            getter.cancel()  # an item put meanwhile stays in the mailbox
            if not closed.done() and loop.time() - last_sent >= STATUS_PERIOD_S:
                await ws.send_json(_status(feed, runtime, client.fps))
                last_sent = loop.time()
    except (WebSocketDisconnect, RuntimeError):
        pass
    finally:
        feed.remove_client(client)
        closed.cancel()


async def _until_acked(acked: asyncio.Event, closed: asyncio.Task[None]) -> None:
    """Wait until the client has drawn the frame sent last (or ``ACK_TIMEOUT_S``, or it closes)."""
    if acked.is_set():
        return
    waiter = asyncio.get_running_loop().create_task(acked.wait())
    try:
        await asyncio.wait({waiter, closed}, timeout=ACK_TIMEOUT_S, return_when=asyncio.FIRST_COMPLETED)
    finally:
        waiter.cancel()


@router.get("/api/video")
def video_status(request: Request, runtime: RuntimeDep) -> dict[str, Any]:
    """The camera view's feed: clients, rate, frames rendered/skipped/sent, mean render and
    encode times, mean JPEG size, the record's rate and frames recorded, and why there may be no
    frame (``state``)."""
    feed: CameraFeed = request.app.state.camera_feed
    return {**feed.status(), "state": feed.describe(runtime.simulator, runtime.active)}

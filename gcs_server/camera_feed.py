"""The pod's live image for the console's camera view (``WS /ws/video``, :mod:`gcs_server.api.video_view`).

One :class:`CameraFeed` per server makes the frames; each client takes them from a one-slot
mailbox that always holds the newest (like the state stream), so a slow client only loses its
own stale frames and never slows the run loop or the others.

Where the image comes from:

* ``--link sim``: the simulator's world is drawn by
  :class:`~auslun_core.drivers.vehicle_sim.render.FrameRenderer` (the renderer of the simulated
  video link).  After each tick the runtime publishes its state and the feed takes, in the event
  loop and at once, a snapshot of that same tick (:class:`SimSnapshot`: the camera pose and the
  vessels of :func:`~auslun_core.drivers.vehicle_sim.video_source.world_scene`, the world's
  detections of that frame, the latest laser return, the mode); the snapshot is drawn and
  JPEG-encoded in the feed's own thread (at ``render_scale`` of 1280x720, scaled up: see
  :data:`RENDER_SCALE`).  The boxes are the simulated detector's output of the tick the image
  shows.
* ``--link mavlink`` with ``--video``: the decoded frames of the stream.  The feed keeps the
  last few (:data:`VIDEO_RING`) and sends the one the detector has boxes for, with those boxes
  (detector frame time = frame time); without a detector (no templates loaded yet), or when it
  has fallen behind for :data:`VIDEO_DETECTOR_WAIT_S`, the newest frame goes out with
  ``boxes: null`` (no detector output for that frame).  While the view takes the stream's
  frames, the stream's own ``frames_dropped`` no longer counts the frames the detector skipped
  (the detector's ``dropped_frames`` still does).

Frames for the view are made only while at least one client is connected, at most at the
highest rate a client asked for (capped by ``--video-view-fps``), on a grid of slots one period
apart (a half-period early allowed, so that the ticks' jitter does not skip every other one; a
late frame moves the grid, so no burst follows it).  A snapshot taken while the previous one is
still being drawn replaces any not yet drawn (``frames_skipped``).  The record's snapshots have
a slot of their own: one taken for the view never replaces one the record is waiting for, so a
recorded frame always shows the tick of its slot (a tick taken for both is drawn once).

The record for the replay (:class:`FrameRecorder`, ``--record-video-fps``, 0: off): while a run
is active, a frame every ``max(1, speed) / fps`` mission seconds is also written to the store
(``frames``, keyed by run and mission time), whether or not a client is connected.  It is the
frame of the view with the same header (and ``recorded: true``), but smaller: scaled to
:data:`RECORD_WIDTH_PX` wide (the simulator's half-size render as drawn, before the view scales it
up) and encoded at :data:`RECORD_JPEG_QUALITY`, about 20 kB, against 75 kB for the view's.  On the
simulator a frame that only the record wants is still a render (about 25-30 ms of CPU at half
size on a 2-core AMD EPYC), made in the feed's thread like the others, so the run loop never
waits for it; the default 2 frames/s cost 5-6 % of a core.  The encoding is done there too and
the write goes through the store's background writer.  At :data:`RECORD_MAX_FRAMES` of a run the
stored frames are thinned to half and the period doubled (like the state record).

Wire format (one binary WebSocket message per frame, so that image and boxes cannot be
mismatched): a 4-byte big-endian header length, the UTF-8 JSON header, then the JPEG bytes
(:func:`pack`, :func:`unpack`).  The header: ``source`` (``sim`` or ``video``), ``frame_id``
(increasing), ``run_id``, ``t_s`` (mission time of the frame), ``wall_time`` (server Unix time
when the frame was rendered, or received decoded: the console's latency counts from it),
``boxes`` (that frame's detections: ``identity``, ``confidence``, ``u``, ``v``, ``width``
normalised as in :class:`~auslun_core.observation.Detection`; null: no detector output for it),
``box_aspect`` (width over height of each identity's vessel, where known: a detection has no
height), ``laser`` (the latest laser return, on the boresight: ``u``, ``v``, ``range_m``,
``t_s``, ``new`` when it arrived with this frame; null: none within a laser period), ``hfov_deg``,
``mode``, ``width`` and ``height`` of the JPEG, ``encode_ms``; on the simulator also
``tick_wall_time`` (when the tick was taken), ``pitch_deg``/``yaw_deg`` of the pod,
``render_ms`` and ``render_size``.  The endpoint sends a client its next frame once it has
acknowledged the last one (:mod:`gcs_server.api.video_view`).

The headers and JPEG bytes of the last :data:`FRAME_RING` frames made are kept by frame id
(:meth:`CameraFeed.frame`, :meth:`CameraFeed.frame_image`; about 10-20 MB), so that an operator's
designation drawn on a frame is resolved in that frame's pose (its mission time, the pod's angles
and HFOV) and, on the video link, its template cropped from that frame's pixels (the JPEG the
operator saw, quality :data:`JPEG_QUALITY`).
"""

from __future__ import annotations

import asyncio
import json
import logging
import math
import struct
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import cv2
import numpy as np

from auslun_core.drivers.vehicle_sim.render import FrameRenderer, RenderParams
from auslun_core.drivers.vehicle_sim.video_source import CameraScene, world_scene
from auslun_core.observation import Detection
from auslun_core.sim.runner import Simulator
from auslun_core.sim.world import Arrival
from gcs_server.store import BackgroundWriter, Store

log = logging.getLogger(__name__)

HEADER_LEN = struct.Struct(">I")
#: JPEG quality of the frames (libjpeg-turbo: about 3 ms and 100 kB for a rendered 1280x720 frame at 80).
JPEG_QUALITY = 80
#: size of the simulator's camera-view frames (px)
FRAME_SIZE = (1280, 720)
#: the simulator draws the camera view at this fraction of :data:`FRAME_SIZE` and scales it up
#: (bilinear): the full-size render costs about 100 ms of CPU a frame on a 2-core AMD EPYC (a whole
#: core at 10 frames/s, beside the run), a half-size one about a quarter of it.  The vessels keep
#: their projected size and place (boxes are normalised); only pixel-sized clutter (whitecaps,
#: glint, sensor noise) comes out twice as coarse.  ``--video-view-scale 1`` for full detail.
RENDER_SCALE = 0.5
#: decoded video frames kept to find the one the detector's boxes belong to
VIDEO_RING = 16
#: on the video link, the newest frame goes out without boxes when the detector has had none
#: matching a kept frame for this long
VIDEO_DETECTOR_WAIT_S = 0.5
#: frame headers kept by frame id for the operator's designations (10 s at 10 frames/s)
FRAME_RING = 100
#: width of the frames recorded for the replay (px; the height keeps the image's aspect): half the view's
RECORD_WIDTH_PX = 640
#: JPEG quality of the recorded frames (a 640x360 render: about 20 kB at 70, against 25 kB at the view's 80)
RECORD_JPEG_QUALITY = 70
#: a run's recorded frames are thinned to half (and the record period doubled) when they reach this
#: (30 min of mission at 2 frames/s, about 70 MB)
RECORD_MAX_FRAMES = 3600


def pack(header: dict[str, Any], jpeg: bytes) -> bytes:
    """One frame message: header length (4 bytes, big-endian), UTF-8 JSON header, JPEG bytes."""
    head = json.dumps(header, separators=(",", ":"), allow_nan=False).encode()
    return HEADER_LEN.pack(len(head)) + head + jpeg


def unpack(msg: bytes) -> tuple[dict[str, Any], bytes]:
    """(header, JPEG bytes) of a frame message (:func:`pack`).

    Raises:
        ValueError: a truncated message.
    """
    if len(msg) < HEADER_LEN.size:
        raise ValueError(f"frame message of {len(msg)} bytes: shorter than its header length")
    (n,) = HEADER_LEN.unpack_from(msg)
    if len(msg) < HEADER_LEN.size + n:
        raise ValueError(f"frame message of {len(msg)} bytes: its header says {n} bytes of header")
    header: dict[str, Any] = json.loads(msg[HEADER_LEN.size:HEADER_LEN.size + n].decode())
    return header, msg[HEADER_LEN.size + n:]


def box_of(d: Detection) -> dict[str, Any]:
    """A detection as the header carries it (floats unrounded: the test compares them exactly)."""
    return {"identity": d.identity.value, "confidence": float(d.confidence), "u": float(d.u), "v": float(d.v),
            "width": float(d.width)}


@dataclass(frozen=True)
class SimSnapshot:
    """What one simulator tick shows, taken in the event loop right after the tick."""

    frame_id: int
    run_id: str | None
    seed: int
    scene: CameraScene
    detections: tuple[Detection, ...]
    laser: Arrival | None
    laser_period_s: float
    mode: str
    tick_wall_time: float


class VideoTap(Protocol):
    """What the feed reads of a video link (:class:`VehicleVideoTap` over the server's
    :class:`~gcs_server.vehicle.VehicleLink`; tests give their own)."""

    def source(self) -> Any:
        """The stream (``wait_newer(seen, timeout_s)``, ``state``), or None while there is none."""
        ...

    def detections(self) -> tuple[float, tuple[Detection, ...]]:
        """The detector's (frame time, boxes)."""
        ...

    def detector_running(self) -> bool: ...

    def hfov_rad_at(self, t_s: float) -> float | None: ...


class VehicleVideoTap:
    """:class:`VideoTap` over a vehicle link with a video stream."""

    def __init__(self, vehicle: Any) -> None:
        self._vehicle = vehicle

    def source(self) -> Any:
        video = self._vehicle.video
        return None if video is None else video.source

    def detections(self) -> tuple[float, tuple[Detection, ...]]:
        out: tuple[float, tuple[Detection, ...]] = self._vehicle.video.detections()
        return out

    def detector_running(self) -> bool:
        return self._vehicle.video.status().get("detector") is not None

    def hfov_rad_at(self, t_s: float) -> float | None:
        pod = self._vehicle.drivers.pod
        at = getattr(pod, "feedback_at", None)
        try:
            _, fb = at(t_s) if callable(at) else pod.feedback()
        except Exception:  # pragma: no cover - a pod without feedback yet
            return None
        return float(fb.hfov_rad)


class VideoClient:
    """One ``/ws/video`` client: its rate and its one-slot mailbox (newest wins)."""

    def __init__(self, fps: float) -> None:
        self.fps = fps
        self.period_s = 1.0 / fps
        self.queue: asyncio.Queue[bytes] = asyncio.Queue(maxsize=1)
        self._next_slot = -math.inf
        self.offered = self.replaced = 0

    def offer(self, msg: bytes, now: float) -> None:
        """Put ``msg`` in the mailbox if this client's slot has come (an unsent older frame is dropped)."""
        if now < self._next_slot - 0.5 * self.period_s:
            return
        self._next_slot = max(self._next_slot, now) + self.period_s
        if self.queue.full():
            try:
                self.queue.get_nowait()
                self.replaced += 1
            except asyncio.QueueEmpty:  # pragma: no cover - single consumer, same thread
                pass
        self.queue.put_nowait(msg)
        self.offered += 1


class FrameRecorder:
    """Which frames of a run go into its record for the replay, and their writing (module docstring).

    A frame every :attr:`period_s` of mission time (``max(1, speed) / fps``: at most ``fps`` per
    mission second and per wall second), on a grid like the state record's (a late frame moves it,
    no burst follows).  :meth:`due` is asked with each frame the feed could make (from the event
    loop on the simulator, from the feed's thread on the video link); :meth:`put` encodes a frame
    small and hands the write to the store's background writer (from the feed's thread).

    Args:
        fps: recorded frames per second (> 0; ``--record-video-fps``).
        writer: the store's background writer (the runtime's).
        store: the store.
        speed: simulated time per wall second (1 on the MAVLink link).
        width_px: width of the recorded frames (the height keeps the aspect; never scaled up).
        jpeg_quality: their JPEG quality, 1-100.
        max_frames: a run's frames are thinned to half (and the period doubled) at this many.
    """

    def __init__(self, fps: float, writer: BackgroundWriter, store: Store, *, speed: float = 1.0,
                 width_px: int = RECORD_WIDTH_PX, jpeg_quality: int = RECORD_JPEG_QUALITY,
                 max_frames: int = RECORD_MAX_FRAMES) -> None:
        if not (math.isfinite(fps) and fps > 0):
            raise ValueError(f"fps: must be > 0, got {fps!r}")
        if not (math.isfinite(speed) and speed > 0):
            raise ValueError(f"speed: must be > 0, got {speed!r}")
        if not 1 <= jpeg_quality <= 100:
            raise ValueError(f"jpeg_quality: must be in 1..100, got {jpeg_quality!r}")
        if width_px < 16 or max_frames < 2:
            raise ValueError(f"width_px: must be >= 16 and max_frames >= 2, got {width_px!r}, {max_frames!r}")
        self.fps = float(fps)
        self.writer, self.store = writer, store
        self.base_period_s = max(1.0, float(speed)) / self.fps
        self.width_px, self.jpeg_quality, self.max_frames = int(width_px), int(jpeg_quality), int(max_frames)
        self._lock = threading.Lock()
        self._run: str | None = None
        self._next_t = -math.inf
        self.period_s = self.base_period_s
        self.count = 0  # the current run's frames stored (after any thinning)
        self.frames_recorded = self.bytes_total = 0
        self.encode_s_total = 0.0

    def due(self, run_id: str, t_s: float) -> bool:
        """Whether the frame of mission time ``t_s`` of run ``run_id`` goes into the record (takes
        its slot).  A new run starts a new grid."""
        with self._lock:
            if run_id != self._run:
                self._run, self._next_t, self.period_s, self.count = run_id, -math.inf, self.base_period_s, 0
            if t_s < self._next_t - 1e-9:
                return False
            start = t_s if self._next_t == -math.inf else max(self._next_t, t_s - self.period_s)
            self._next_t = start + self.period_s
            return True

    def put(self, run_id: str, header: dict[str, Any], img: Any) -> None:
        """Record the frame ``img`` (BGR) of ``header`` (the view's header, unchanged): scaled to
        :attr:`width_px` wide, JPEG-encoded, written through the background writer."""
        t0 = time.perf_counter()
        h, w = img.shape[:2]
        if w > self.width_px:
            size = (self.width_px, max(1, round(h * self.width_px / w)))
            img = cv2.resize(img, size, interpolation=cv2.INTER_AREA)
        ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality])
        if not ok:
            raise ValueError("cv2.imencode refused the recorded frame")
        encode_s = time.perf_counter() - t0
        jpeg = buf.tobytes()
        rh, rw = img.shape[:2]
        rec = {**header, "recorded": True, "width": int(rw), "height": int(rh), "encode_ms": round(1e3 * encode_s, 2)}
        self.writer.submit(self.store.add_frame, run_id, float(header["t_s"]), int(header["frame_id"]), rec, jpeg)
        with self._lock:
            self.frames_recorded += 1
            self.bytes_total += len(jpeg)
            self.encode_s_total += encode_s
            if run_id != self._run:
                return
            self.count += 1
            if self.count >= self.max_frames:
                self.writer.submit(self.store.thin_frames, run_id)
                self.count = (self.count + 1) // 2
                self.period_s *= 2
                log.info("run %s: camera frames of the record thinned, now %.2f s between frames", run_id,
                         self.period_s)

    def status(self) -> dict[str, Any]:
        n = self.frames_recorded
        return {"record_fps": self.fps, "record_period_s": round(self.period_s, 3), "frames_recorded": n,
                "record_kb_mean": round(self.bytes_total / n / 1024, 1) if n else None,
                "record_encode_ms_mean": round(1e3 * self.encode_s_total / n, 2) if n else None}


class CameraFeed:
    """Makes the camera view's frames, and those of the run's record (module docstring).

    Args:
        max_fps: the highest frame rate a client may have (``--video-view-fps``).
        video: the video link's tap (None: the simulator link, or no ``--video``).
        get_mode: the run's current mode (for the video link's header).
        jpeg_quality: JPEG quality, 1-100.
        frame_size: (width, height) of the simulator's frames (px).
        render_scale: the simulator draws its frames at this fraction of ``frame_size`` and scales
            them up (1: full detail; see :data:`RENDER_SCALE`).
        unavailable: why this server has no image at all (e.g. a MAVLink link without ``--video``),
            for the clients' status messages; None: it has one.
        recorder: records the active run's frames for the replay (None: no record).
        get_run_id: the active run's id, None between runs (the video link's record and headers;
            the simulator's comes with each tick).
    """

    def __init__(self, max_fps: float, *, video: VideoTap | None = None,
                 get_mode: Callable[[], str | None] | None = None, jpeg_quality: int = JPEG_QUALITY,
                 frame_size: tuple[int, int] = FRAME_SIZE, render_scale: float = RENDER_SCALE,
                 unavailable: str | None = None, recorder: FrameRecorder | None = None,
                 get_run_id: Callable[[], str | None] | None = None) -> None:
        if not (math.isfinite(max_fps) and max_fps > 0):
            raise ValueError(f"max_fps: must be > 0, got {max_fps!r}")
        if not 1 <= jpeg_quality <= 100:
            raise ValueError(f"jpeg_quality: must be in 1..100, got {jpeg_quality!r}")
        if not (math.isfinite(render_scale) and 0.1 <= render_scale <= 1.0):
            raise ValueError(f"render_scale: must be in [0.1, 1], got {render_scale!r}")
        self.max_fps = float(max_fps)
        self.video = video
        self.get_mode = get_mode or (lambda: None)
        self.jpeg_quality = int(jpeg_quality)
        self.frame_size = (int(frame_size[0]), int(frame_size[1]))
        self.render_scale = float(render_scale)
        self.render_params = RenderParams(width_px=max(64, round(self.frame_size[0] * render_scale)),
                                          height_px=max(64, round(self.frame_size[1] * render_scale)))
        self.unavailable = unavailable
        self.recorder = recorder
        self.get_run_id = get_run_id or (lambda: None)
        self.clients: set[VideoClient] = set()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._cond = threading.Condition()
        self._pending: SimSnapshot | None = None  # the newest snapshot for the view, not yet drawn
        self._pending_record: SimSnapshot | None = None  # the newest for the record, not yet drawn
        self._stop = False
        self._thread: threading.Thread | None = None
        self._next_slot = -math.inf
        self._frame_id = 0
        self._renderer: tuple[int, FrameRenderer, np.random.Generator] | None = None
        self._last_sim: Simulator | None = None
        self._last_tick_t = -math.inf
        self.frames_rendered = self.frames_skipped = self.frames_sent = 0
        self.render_s_total = self.encode_s_total = 0.0
        self.bytes_total = 0
        self.last_error = ""
        self._frames: deque[dict[str, Any]] = deque(maxlen=FRAME_RING)

    # ------------------------------------------------------------------ frames made
    def _remember(self, header: dict[str, Any], jpeg: bytes) -> None:
        kept = {k: header.get(k) for k in ("frame_id", "source", "run_id", "t_s", "pitch_deg", "yaw_deg", "hfov_deg",
                                           "mode", "width", "height")}
        kept["jpeg"] = jpeg
        self._frames.append(kept)

    def frame(self, frame_id: int) -> dict[str, Any] | None:
        """The header (frame id, source, run id, mission time, pod angles and HFOV in degrees,
        mode, image size) of a frame among the last :data:`FRAME_RING` made; None if unknown or too old."""
        for h in reversed(list(self._frames)):
            if h["frame_id"] == frame_id:
                return {k: v for k, v in h.items() if k != "jpeg"}
        return None

    def frame_image(self, frame_id: int) -> np.ndarray | None:
        """The image (BGR, as sent: the JPEG decoded) of a frame among the last :data:`FRAME_RING`
        made; None if unknown or too old.  The operator's designation crops its template from it."""
        for h in reversed(list(self._frames)):
            if h["frame_id"] == frame_id:
                img = cv2.imdecode(np.frombuffer(h["jpeg"], np.uint8), cv2.IMREAD_COLOR)
                return None if img is None else np.asarray(img)
        return None

    @property
    def frame_ids(self) -> tuple[int, int] | None:
        """The oldest and newest frame ids held (None: none)."""
        frames = list(self._frames)
        return (frames[0]["frame_id"], frames[-1]["frame_id"]) if frames else None

    # ------------------------------------------------------------------ lifetime
    def start(self) -> None:
        """Start the worker thread (call from the event loop)."""
        self._loop = asyncio.get_running_loop()
        self._thread = threading.Thread(target=self._run, name="camera-feed", daemon=True)
        self._thread.start()

    async def stop(self) -> None:
        with self._cond:
            self._stop = True
            self._cond.notify_all()
        thread = self._thread
        if thread is not None and thread.is_alive():
            await asyncio.to_thread(thread.join, 5.0)
            if thread.is_alive():  # pragma: no cover - a render stuck for 5 s
                log.warning("camera feed thread still running 5 s after its stop")

    # ------------------------------------------------------------------ clients
    def add_client(self, fps: float | None = None) -> VideoClient:
        """A new client at ``fps`` (None or above the cap: the cap; at least 0.1)."""
        rate = self.max_fps if fps is None or not math.isfinite(fps) else min(max(fps, 0.1), self.max_fps)
        client = VideoClient(rate)
        with self._cond:
            self.clients.add(client)
            self._cond.notify_all()
        return client

    def remove_client(self, client: VideoClient) -> None:
        with self._cond:
            self.clients.discard(client)

    @property
    def wanted_fps(self) -> float:
        """The highest rate a connected client asked for (0: no client)."""
        clients = list(self.clients)
        return max((c.fps for c in clients), default=0.0)

    def _due(self) -> bool:
        """Whether a frame is due now at :attr:`wanted_fps` (takes the slot)."""
        fps = self.wanted_fps
        if fps <= 0:
            return False
        period = 1.0 / fps
        now = time.monotonic()
        if now < self._next_slot - 0.5 * period:
            return False
        self._next_slot = max(self._next_slot, now) + period
        return True

    # ------------------------------------------------------------------ the simulator
    def on_tick(self, sim: Simulator | None, run_id: str | None) -> None:
        """After a simulator tick (event loop, right after the runtime published the tick's state):
        take the snapshot of this tick if a frame is due, for the view or the run's record.  Cheap;
        nothing is drawn here."""
        recorder = self.recorder if run_id is not None else None
        if sim is None or (not self.clients and recorder is None):
            return
        world = sim.world
        if sim is self._last_sim and world.t_s == self._last_tick_t:
            return  # the same tick published again (the run's final state)
        self._last_sim, self._last_tick_t = sim, world.t_s
        live = bool(self.clients) and self._due()
        record = recorder is not None and run_id is not None and recorder.due(run_id, world.t_s)
        if not (live or record):
            return
        self._frame_id += 1
        snap = SimSnapshot(frame_id=self._frame_id, run_id=run_id, seed=sim.seed, scene=world_scene(world),
                           detections=tuple(world.detections), laser=world.laser_arrival,
                           laser_period_s=1.0 / world.params.laser_rate_hz, mode=sim.run.supervisor.mode.value,
                           tick_wall_time=time.time())
        with self._cond:
            if live:
                self.frames_skipped += self._pending is not None
                self._pending = snap
            if record:
                self.frames_skipped += self._pending_record is not None
                self._pending_record = snap
            self._cond.notify_all()

    def _renderer_for(self, seed: int) -> tuple[FrameRenderer, np.random.Generator]:
        """The run's renderer: sprites and noise from generators of their own (the world's is not touched)."""
        if self._renderer is None or self._renderer[0] != seed:
            renderer = FrameRenderer(self.render_params, rng=np.random.default_rng([seed, 15, 1]))
            self._renderer = (seed, renderer, np.random.default_rng([seed, 15, 2]))
        return self._renderer[1], self._renderer[2]

    def _render_sim(self, snap: SimSnapshot, live: bool = True, record: bool = False) -> bytes | None:
        """Draw a snapshot: the record's frame (``record``) and the view's message (``live``; else None)."""
        renderer, rng = self._renderer_for(snap.seed)
        scene = snap.scene
        t0 = time.perf_counter()
        drawn = renderer.render(scene.pose, scene.vessels, rng)
        img = drawn
        if live and (img.shape[1] != self.frame_size[0] or img.shape[0] != self.frame_size[1]):
            img = cv2.resize(img, self.frame_size, interpolation=cv2.INTER_LINEAR)
        render_s = time.perf_counter() - t0
        wall = time.time()
        self.frames_rendered += 1
        self.render_s_total += render_s
        laser = None
        arr = snap.laser
        if arr is not None and scene.t_s - arr.t_s < snap.laser_period_s + 1e-6:
            laser = {"u": 0.0, "v": 0.0, "range_m": float(arr.range_m), "t_s": float(arr.t_s),
                     "new": bool(arr.t_s == scene.t_s)}
        aspects: dict[str, float] = {}
        for sprite in renderer.sprites.values():
            aspects.setdefault(sprite.identity.value, float(sprite.aspect))
        pose = scene.pose
        header = {"source": "sim", "frame_id": snap.frame_id, "run_id": snap.run_id, "t_s": float(scene.t_s),
                  "wall_time": wall, "tick_wall_time": snap.tick_wall_time,
                  "boxes": [box_of(d) for d in snap.detections], "box_aspect": aspects, "laser": laser,
                  "hfov_deg": math.degrees(pose.hfov_rad), "pitch_deg": math.degrees(pose.pitch_down_rad),
                  "yaw_deg": math.degrees(pose.yaw_left_rad), "mode": snap.mode,
                  "render_ms": round(1e3 * render_s, 2),
                  "render_size": [self.render_params.width_px, self.render_params.height_px]}
        if record and self.recorder is not None and snap.run_id is not None:
            self._record(snap.run_id, header, drawn)  # the render as drawn: never scaled up for the record
        if not live:
            return None
        return self._encode(header, img)

    # ------------------------------------------------------------------ the video link
    def _video_loop(self, tap: VideoTap) -> None:
        ring: deque[tuple[float, Any, float]] = deque(maxlen=VIDEO_RING)  # (frame time, image, wall time)
        seen = 0
        source_id: int | None = None
        last_sent_t = -math.inf
        last_sent_wall = last_match_wall = time.monotonic()
        while True:
            with self._cond:
                while not self._stop and not self.clients and not self._recording():
                    self._cond.wait(0.5)
                if self._stop:
                    return
            source = tap.source()
            if source is None:
                with self._cond:
                    self._cond.wait(0.2)
                continue
            if id(source) != source_id:
                source_id, seen = id(source), 0
                ring.clear()
            got = source.wait_newer(seen, 0.1)
            if got is not None:
                seen, t_s, img, _counter = got
                ring.append((float(t_s), img, time.time()))
            else:  # no new frame (or a closed stream, which answers at once): do not spin
                with self._cond:
                    self._cond.wait(0.01)
            if not ring:
                continue
            running = tap.detector_running()
            pick: tuple[float, Any, float] | None = None
            boxes: list[dict[str, Any]] | None = None
            if running:
                t_det, dets = tap.detections()
                match = next((f for f in ring if f[0] == t_det), None)
                if match is not None:
                    last_match_wall = time.monotonic()
                    if match[0] > last_sent_t:
                        pick, boxes = match, [box_of(d) for d in dets]
            # "fallen behind": no detector output matching a kept frame for VIDEO_DETECTOR_WAIT_S (not the
            # time since the last frame went out: the record alone takes one every 0.5 s)
            behind = time.monotonic() - max(last_sent_wall, last_match_wall) > VIDEO_DETECTOR_WAIT_S
            if pick is None and ring[-1][0] > last_sent_t and (not running or behind):
                pick = ring[-1]
            if pick is None:
                continue
            run_id = self.get_run_id()
            live = bool(self.clients) and self._due()
            record = self.recorder is not None and run_id is not None and self.recorder.due(run_id, pick[0])
            if not (live or record):
                continue
            last_sent_t, last_sent_wall = pick[0], time.monotonic()
            self._frame_id += 1
            t_s, img, wall = pick
            hfov = tap.hfov_rad_at(t_s)
            header: dict[str, Any] = {
                "source": "video", "frame_id": self._frame_id, "run_id": run_id, "t_s": t_s, "wall_time": wall,
                "boxes": boxes, "box_aspect": {}, "laser": None,
                "hfov_deg": None if hfov is None else math.degrees(hfov), "mode": self.get_mode(),
                "stream_state": getattr(source, "state", None)}
            if record and run_id is not None:
                self._record(run_id, header, img)
            if not live:
                continue
            try:
                self._deliver(self._encode(header, img))
            except Exception as exc:
                self.last_error = f"encode: {exc}"
                log.exception("camera view: encoding the video frame at t=%.3f s failed", t_s)

    # ------------------------------------------------------------------ common
    def _recording(self) -> bool:
        """Whether the video link's frames are wanted for a run's record now."""
        return self.recorder is not None and self.get_run_id() is not None

    def _record(self, run_id: str, header: dict[str, Any], img: Any) -> None:
        """Hand a frame to the record (a failure is logged and kept in ``last_error``; the view goes on)."""
        assert self.recorder is not None
        try:
            self.recorder.put(run_id, header, img)
        except Exception as exc:
            self.last_error = f"record: {exc}"
            log.exception("camera view: recording the frame at t=%.3f s failed", header.get("t_s", math.nan))

    def _encode(self, header: dict[str, Any], img: Any) -> bytes:
        t0 = time.perf_counter()
        ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality])
        if not ok:
            raise ValueError("cv2.imencode refused the frame")
        encode_s = time.perf_counter() - t0
        self.encode_s_total += encode_s
        h, w = img.shape[:2]
        header.update(width=int(w), height=int(h), encode_ms=round(1e3 * encode_s, 2))
        jpeg = buf.tobytes()
        self.bytes_total += len(jpeg)
        self._remember(header, jpeg)
        return pack(header, jpeg)

    def _deliver(self, msg: bytes) -> None:
        """From the worker thread: hand the message to the event loop, which fills the mailboxes."""
        loop = self._loop
        if loop is None or loop.is_closed():
            return
        try:
            loop.call_soon_threadsafe(self._fan_out, msg)
        except RuntimeError:  # the loop closed meanwhile (shutdown)
            pass

    def _fan_out(self, msg: bytes) -> None:
        now = time.monotonic()
        self.frames_sent += 1
        for client in list(self.clients):
            client.offer(msg, now)

    def _run(self) -> None:
        if self.video is not None:
            try:
                self._video_loop(self.video)
            except Exception:  # pragma: no cover - a bug must not pass silently
                log.exception("camera view: the video loop failed")
            return
        while True:
            with self._cond:
                while self._pending is None and self._pending_record is None and not self._stop:
                    self._cond.wait(0.5)
                if self._stop:
                    return
                view, rec = self._pending, self._pending_record
                self._pending = self._pending_record = None
            # the record's snapshot is never newer than the view's: drawn first (once, if it is the same)
            jobs = [(rec, view is rec, True)] if rec is not None else []
            if view is not None and view is not rec:
                jobs.append((view, True, False))
            for snap, live, record in jobs:
                try:
                    msg = self._render_sim(snap, live=live, record=record)
                    if msg is not None:
                        self._deliver(msg)
                except Exception as exc:
                    self.last_error = f"render: {exc}"
                    log.exception("camera view: rendering the frame at t=%.2f s failed", snap.scene.t_s)

    def describe(self, sim: Simulator | None, run_active: bool) -> str:
        """Why there may be no frame, for the clients' status messages."""
        if self.unavailable is not None:
            return self.unavailable
        if self.video is not None:
            source = self.video.source()
            return "waiting for the video stream" if source is None else f"video {source.state}"
        if sim is None:
            return "no run"
        return "run active" if run_active else "run ended"

    def status(self) -> dict[str, Any]:
        """Counters and mean timings (``GET /api/video``)."""
        n = self.frames_rendered
        encoded = max(1, self.frames_sent)
        return {"source": "video" if self.video is not None else "sim", "clients": len(self.clients),
                "max_fps": self.max_fps, "fps": self.wanted_fps, "jpeg_quality": self.jpeg_quality,
                "frames_rendered": n, "frames_skipped": self.frames_skipped, "frames_sent": self.frames_sent,
                "render_ms_mean": round(1e3 * self.render_s_total / n, 2) if n else None,
                "encode_ms_mean": round(1e3 * self.encode_s_total / encoded, 2) if self.frames_sent else None,
                "jpeg_kb_mean": round(self.bytes_total / encoded / 1024, 1) if self.frames_sent else None,
                "last_error": self.last_error,
                **(self.recorder.status() if self.recorder is not None else {"record_fps": 0.0,
                                                                              "frames_recorded": 0})}


def video_tap(vehicle: Any) -> VehicleVideoTap | None:
    """The tap of a vehicle link with a video stream (None without one)."""
    if vehicle is None or getattr(vehicle, "video", None) is None:
        return None
    return VehicleVideoTap(vehicle)


__all__ = ["FRAME_SIZE", "HEADER_LEN", "JPEG_QUALITY", "RECORD_JPEG_QUALITY", "RECORD_MAX_FRAMES", "RECORD_WIDTH_PX",
           "RENDER_SCALE", "CameraFeed", "FrameRecorder", "SimSnapshot", "VehicleVideoTap", "VideoClient", "VideoTap",
           "box_of", "pack", "unpack", "video_tap"]

"""The GCS-side vision detector on the camera video (:mod:`auslun_core.drivers.video.source` brings it).

:class:`VisionDetector` is a :class:`~auslun_core.interfaces.DetectorDriver`: a worker thread
runs the operator's :class:`~auslun_core.drivers.video.matching.TemplateDetector` on the newest
frame of a :class:`FrameSource` (a :class:`~auslun_core.drivers.video.source.StreamSource`):
a full-frame search when nothing is tracked, otherwise a region-of-interest search
(:meth:`Roi.around`) around the last confirmed detection of each tracked identity (the target
and the USV), falling back to a full-frame search every ``full_search_every_n_frames`` frames
and on the frame after a track is lost (``lost_after_frames`` ROI searches without a confirmed
detection).  A detection is confirmed at the supervisor's visual-confidence threshold tau_c
(:data:`auslun_core.params.CONFIDENCE_MIN`) by default.  Frames that arrive while a frame is
processed are skipped (``dropped_frames``).  The target template can be replaced at run time
(:meth:`VisionDetector.set_target_template`).
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from auslun_core.drivers.video.image import Image
from auslun_core.drivers.video.matching import DetectorParams, Roi, TemplateDetector
from auslun_core.observation import Detection, Identity
from auslun_core.params import CONFIDENCE_MIN

log = logging.getLogger(__name__)


class FrameSource(Protocol):
    """Where the vision detector takes frames from (a
    :class:`~auslun_core.drivers.video.source.StreamSource`)."""

    def latest(self) -> tuple[float, Image, int] | None:
        """(frame time s, BGR frame, counter) of the newest frame; None before the first."""
        ...

    def wait_newer(self, seen: int, timeout_s: float) -> tuple[int, float, Image, int] | None:
        """Block until more than ``seen`` frames have been received (at most ``timeout_s``);
        (frames received so far, t_s, frame, counter) of the newest, None on time-out."""
        ...


@dataclass(frozen=True)
class TrackingParams:
    """How :class:`VisionDetector` alternates full-frame and ROI searches.

    Attributes:
        confirm_confidence: a detection at least this confident (re)starts or keeps a track
            (the supervisor's tau_c by default).
        tracked: identities tracked with an ROI.
        full_search_every_n_frames: a full-frame search at least every N processed frames.
        lost_after_frames: a track is dropped after this many ROI searches without a
            confirmed detection of it.
        roi_grow, roi_width_ratio: :meth:`Roi.around` settings.
    """

    confirm_confidence: float = CONFIDENCE_MIN
    tracked: tuple[Identity, ...] = (Identity.TARGET, Identity.USV)
    full_search_every_n_frames: int = 10
    lost_after_frames: int = 2
    roi_grow: float = 1.0
    roi_width_ratio: float = 1.3

    def __post_init__(self) -> None:
        if not 0.0 <= self.confirm_confidence <= 1.0:
            raise ValueError(f"confirm_confidence: must be in [0, 1], got {self.confirm_confidence!r}")
        for name in ("full_search_every_n_frames", "lost_after_frames"):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= 1):
                raise ValueError(f"{name}: must be an integer >= 1, got {v!r}")
        if not (math.isfinite(self.roi_grow) and self.roi_grow >= 0):
            raise ValueError(f"roi_grow: must be >= 0, got {self.roi_grow!r}")
        if not (math.isfinite(self.roi_width_ratio) and self.roi_width_ratio > 1.0):
            raise ValueError(f"roi_width_ratio: must be > 1, got {self.roi_width_ratio!r}")


@dataclass(frozen=True)
class VisionStats:
    """Counters of a :class:`VisionDetector`.

    Attributes:
        frames_processed: frames the detector ran on.
        dropped_frames: frames received but never processed (a newer one was taken).
        full_searches, roi_searches: frames searched whole / by ROI.
        fps: processed frames per wall second over the last 30.
        full_ms_mean, roi_ms_mean: mean wall time of a full-frame / ROI frame (ms; 0 if none).
        last_latency_s: wall time from handing the newest frame over to its detections (decode
            excluded).
    """

    frames_processed: int
    dropped_frames: int
    full_searches: int
    roi_searches: int
    fps: float
    full_ms_mean: float
    roi_ms_mean: float
    last_latency_s: float


TemplateImages = Mapping[Identity, Image | Sequence[Image]]


def _template_lists(templates: TemplateImages) -> dict[Identity, list[Image]]:
    out: dict[Identity, list[Image]] = {}
    for identity, imgs in templates.items():
        out[Identity(identity)] = [imgs] if isinstance(imgs, np.ndarray) else list(imgs)
    return out


def _same_vessel(a: Detection, b: Detection, aspect_ratio: float) -> bool:
    """Centres within half the larger box width (u spans 2 over the image)."""
    return math.hypot(a.u - b.u, (a.v - b.v) / aspect_ratio) < max(a.width, b.width)


class VisionDetector:
    """The operator's template detector on the video stream, as a DetectorDriver (module docstring).

    Args:
        source: where frames come from (a started :class:`~auslun_core.drivers.video.source.StreamSource`).
        templates: template images per identity (TARGET required), e.g.
            :meth:`~auslun_core.drivers.vehicle_sim.render.FrameRenderer.templates`.
        params: template detector settings.
        tracking: ROI tracking settings.

    :meth:`start` starts the worker thread; :meth:`process` runs one frame synchronously (what
    the worker does), for harnesses without threads.
    """

    def __init__(self, source: FrameSource | None, templates: TemplateImages, *, params: DetectorParams | None = None,
                 tracking: TrackingParams | None = None) -> None:
        self._source = source
        self.params = params or DetectorParams()
        self.tracking = tracking or TrackingParams()
        self._lock = threading.Lock()
        self._templates = _template_lists(templates)
        self._detector = TemplateDetector(self._templates, self.params)
        self._tracks: dict[Identity, Detection] = {}
        self._misses: dict[Identity, int] = {}
        self._since_full = 0
        self._force_full = True
        self._frame: tuple[float, tuple[Detection, ...]] | None = None
        self._seen = 0
        self._frames_processed = 0
        self._dropped = 0
        self._full = 0
        self._roi = 0
        self._full_s = 0.0
        self._roi_s = 0.0
        self._latency_s = 0.0
        self._done_times: deque[float] = deque(maxlen=30)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="vision-detector", daemon=True)
        self._started = False

    # ------------------------------------------------------------------ DetectorDriver
    def detections(self) -> tuple[float, tuple[Detection, ...]]:
        """(frame time, detections) of the latest processed frame; before any, an empty frame
        stamped with the newest received frame's time (0 before any frame)."""
        with self._lock:
            frame = self._frame
        if frame is not None:
            return frame
        newest = self._source.latest() if self._source is not None else None
        return (newest[0] if newest is not None else 0.0), ()

    # ------------------------------------------------------------------ control
    def start(self) -> VisionDetector:
        if self._source is None:
            raise ValueError("source: a frame source is needed to run the worker thread")
        if not self._started:
            self._started = True
            self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=5.0)

    def __enter__(self) -> VisionDetector:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def set_templates(self, templates: TemplateImages) -> None:
        """Replace every template (thread-safe; the tracks restart with a full-frame search).

        Raises:
            ValueError: unusable templates (the old ones stay).
        """
        lists = _template_lists(templates)
        detector = TemplateDetector(lists, self.params)  # validates before anything changes
        with self._lock:
            self._templates = lists
            self._detector = detector
            self._tracks.clear()
            self._misses.clear()
            self._force_full = True
        log.info("vision templates replaced: %s", {k.value: len(v) for k, v in lists.items()})

    def set_target_template(self, images: Image | Sequence[Image]) -> None:
        """Replace the target's template(s), keeping the others (thread-safe)."""
        with self._lock:
            lists = dict(self._templates)
        lists[Identity.TARGET] = [images] if isinstance(images, np.ndarray) else list(images)
        self.set_templates(lists)

    def stats(self) -> VisionStats:
        with self._lock:
            times = list(self._done_times)
            fps = (len(times) - 1) / (times[-1] - times[0]) if len(times) >= 2 and times[-1] > times[0] else 0.0
            return VisionStats(
                frames_processed=self._frames_processed, dropped_frames=self._dropped, full_searches=self._full,
                roi_searches=self._roi, fps=fps, full_ms_mean=1e3 * self._full_s / self._full if self._full else 0.0,
                roi_ms_mean=1e3 * self._roi_s / self._roi if self._roi else 0.0, last_latency_s=self._latency_s)

    @property
    def frames_processed(self) -> int:
        return self._frames_processed

    @property
    def dropped_frames(self) -> int:
        return self._dropped

    @property
    def fps(self) -> float:
        return self.stats().fps

    # ------------------------------------------------------------------ one frame
    def process(self, t_s: float, frame_bgr: Image) -> tuple[Detection, ...]:
        """Detect on one frame (full-frame or ROI per the tracking state), publish the result
        as the latest frame and return its detections, best first."""
        t0 = time.perf_counter()
        with self._lock:
            detector = self._detector
            tracks = dict(self._tracks)
            full = self._force_full or not tracks or self._since_full + 1 >= self.tracking.full_search_every_n_frames
        tr = self.tracking
        h, w = frame_bgr.shape[:2]
        aspect = w / h
        if full:
            dets = detector.detect(frame_bgr)
        else:
            found: list[Detection] = []
            for track in tracks.values():
                roi = Roi.around(track, aspect_ratio=aspect, grow=tr.roi_grow, width_ratio=tr.roi_width_ratio)
                found.extend(detector.detect(frame_bgr, roi))
            kept: list[Detection] = []
            for d in sorted(found, key=lambda x: -x.confidence):  # overlapping ROIs see a vessel twice
                if not any(_same_vessel(d, k, aspect) for k in kept):
                    kept.append(d)
            dets = tuple(kept)
        elapsed = time.perf_counter() - t0
        with self._lock:
            if detector is self._detector:  # templates not swapped meanwhile
                self._update_tracks(dets, full)
            if full:
                self._full += 1
                self._full_s += elapsed
            else:
                self._roi += 1
                self._roi_s += elapsed
            self._frames_processed += 1
            self._done_times.append(time.monotonic())
            self._frame = (float(t_s), dets)
        return dets

    def _update_tracks(self, dets: tuple[Detection, ...], full: bool) -> None:
        tr = self.tracking
        if full:
            self._since_full = 0
            self._force_full = False
            self._tracks.clear()
            self._misses.clear()
        else:
            self._since_full += 1
        for ident in tr.tracked:
            best = next((d for d in dets if d.identity is ident and d.confidence >= tr.confirm_confidence), None)
            if best is not None:
                self._tracks[ident] = best
                self._misses[ident] = 0
            elif not full and ident in self._tracks:
                self._misses[ident] = self._misses.get(ident, 0) + 1
                if self._misses[ident] >= tr.lost_after_frames:
                    log.debug("vision track of %s lost", ident.value)
                    del self._tracks[ident]
                    del self._misses[ident]
                    self._force_full = True

    # ------------------------------------------------------------------ thread
    def _run(self) -> None:
        assert self._source is not None
        while not self._stop.is_set():
            got = self._source.wait_newer(self._seen, 0.2)
            if got is None:
                continue
            received, t_s, frame, _counter = got
            t_got = time.perf_counter()
            with self._lock:
                if self._frames_processed > 0 or self._seen > 0:
                    self._dropped += max(0, received - self._seen - 1)
                self._seen = received
            try:
                self.process(t_s, frame)
            except Exception:
                log.exception("vision detector failed on the frame at t=%.3f s", t_s)
                continue
            with self._lock:
                self._latency_s = time.perf_counter() - t_got


__all__ = ["FrameSource", "TemplateImages", "TrackingParams", "VisionDetector", "VisionStats"]

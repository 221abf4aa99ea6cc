"""Vessel detector on camera frames: multi-scale template matching by normalized cross-correlation.

The operator's target image template (and the USV's own template, and optionally templates of
other vessels) are matched with ``cv2.matchTemplate(..., TM_CCOEFF_NORMED)`` over a ladder of
apparent widths chosen from the expected width range (fraction of the image width):

1. **Coarse search.**  For each width on a geometric ladder the grayscale frame is taken from
   an image pyramid level (``cv2.pyrDown``) at which the template is ``coarse_template_px`` to
   twice that wide, so every width costs about the same small correlation.  Local maxima above
   ``coarse_score_min`` become candidates; greedy non-maximum suppression keeps the best few.
   Suppression here is over the union, so that a partial match at a smaller width does not
   hide the candidate at the vessel's full width, and per identity (``candidates_per_identity``
   each), so that many other vessels cannot crowd out the target's candidates.
2. **Refinement.**  Around each candidate a window of the full-resolution frame is resampled so
   the template is about ``refine_template_px`` wide; every template (every identity) is matched
   there at finely spaced widths.  The best score gives the identity; the peak is located to
   sub-pixel by a parabola through the score map.
3. Final non-maximum suppression; the score s is mapped to a confidence
   c = clip((s - score_zero) / (score_full - score_zero), 0, 1), scaled down by the margin over
   the best other identity when that margin is below ``identity_margin``.

Outputs are :class:`~auslun_core.observation.Detection`: box centre ``u`` right / ``v`` down
in [-1, 1], width as a fraction of the image width.  A region of interest (:class:`Roi`, e.g.
:meth:`Roi.around` the last detection) restricts both the search window and the width range,
which is the tracking mode.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from auslun_core.observation import Detection, Identity
from auslun_core.params import ASPECT_RATIO

log = logging.getLogger(__name__)

ImageF32 = NDArray[Any]  # float32 images (OpenCV's stubs type their results loosely)


@dataclass(frozen=True)
class DetectorParams:
    """Template detector settings.

    Attributes:
        width_min_fraction, width_max_fraction: range of apparent widths searched (fraction of
            the image width).
        min_width_px: smallest apparent width searched in pixels, whatever the fraction says (a
            template narrower than this matches sea glint and whitecaps).
        scale_step: ratio of neighbouring widths on the coarse ladder.
        coarse_template_px: smallest template width in the coarse search image (px).
        coarse_score_min: NCC a coarse peak needs to become a candidate.
        max_candidates: candidates refined per frame.
        candidates_per_identity: of those, at most this many per identity (the best coarse peaks
            of each identity's templates).
        refine_template_px: template width in the refinement window (px; never upsampled).
        refine_scale_step, refine_scale_span: width ratio between refinement steps, and the
            largest ratio searched either side of the candidate width.
        score_zero, score_full: NCC mapped to confidence 0 and 1.
        identity_margin: NCC margin over the best other identity below which the confidence
            is scaled down proportionally.
        nms_overlap: intersection over the smaller box's area above which the weaker box is suppressed.
    """

    width_min_fraction: float = 0.04
    min_width_px: int = 40
    width_max_fraction: float = 0.6
    scale_step: float = 1.18
    coarse_template_px: int = 24
    coarse_score_min: float = 0.4
    max_candidates: int = 9
    candidates_per_identity: int = 3
    refine_template_px: int = 72
    refine_scale_step: float = 1.03
    refine_scale_span: float = 1.15
    score_zero: float = 0.35
    score_full: float = 0.87
    identity_margin: float = 0.10
    nms_overlap: float = 0.3

    def __post_init__(self) -> None:
        if not (0.0 < self.width_min_fraction < self.width_max_fraction <= 1.0):
            raise ValueError(f"width_min_fraction, width_max_fraction: need 0 < min < max <= 1, got "
                             f"{self.width_min_fraction!r}, {self.width_max_fraction!r}")
        for name in ("scale_step", "refine_scale_step", "refine_scale_span"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 1.0 < value < 2.0):
                raise ValueError(f"{name}: must be in (1, 2), got {value!r}")
        for name in ("coarse_template_px", "refine_template_px", "max_candidates"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= 1):
                raise ValueError(f"{name}: must be an integer >= 1, got {value!r}")
        for name in ("coarse_score_min", "score_zero", "score_full", "identity_margin", "nms_overlap"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.0 <= value <= 1.0):
                raise ValueError(f"{name}: must be in [0, 1], got {value!r}")
        if self.score_full <= self.score_zero:
            raise ValueError(f"score_full: must exceed score_zero, got {self.score_full!r} <= {self.score_zero!r}")


@dataclass(frozen=True)
class Roi:
    """A search region in normalised image coordinates and the apparent widths expected there."""

    u_min: float
    u_max: float
    v_min: float
    v_max: float
    width_min: float
    width_max: float

    def __post_init__(self) -> None:
        if not (self.u_min < self.u_max and self.v_min < self.v_max):
            raise ValueError(f"roi: need u_min < u_max and v_min < v_max, got {self!r}")
        if not (0.0 < self.width_min <= self.width_max):
            raise ValueError(f"roi: need 0 < width_min <= width_max, got {self.width_min!r}, {self.width_max!r}")

    @classmethod
    def around(cls, det: Detection, *, aspect_ratio: float = ASPECT_RATIO, grow: float = 1.0,
               width_ratio: float = 1.3) -> Roi:
        """Window around a previous detection for tracking: the box plus ``grow`` box widths on
        each side (horizontally; the same pixel margin vertically), widths within ``width_ratio``."""
        half_u = det.width * (0.5 + grow)
        half_v = half_u * aspect_ratio
        return cls(det.u - half_u, det.u + half_u, det.v - half_v, det.v + half_v,
                   det.width / width_ratio, det.width * width_ratio)


@dataclass(frozen=True)
class _Template:
    identity: Identity
    gray: ImageF32  # full-resolution grayscale template

    @property
    def aspect(self) -> float:
        return self.gray.shape[1] / self.gray.shape[0]


@dataclass(frozen=True)
class _Hit:
    score: float
    cx: float  # box centre, full-resolution pixels
    cy: float
    w: float  # box size, full-resolution pixels
    h: float
    template: int
    margin: float = 1.0


def _gray(img: NDArray[np.generic]) -> ImageF32:
    if img.ndim == 3:
        img = cv2.cvtColor(np.ascontiguousarray(img), cv2.COLOR_BGR2GRAY)
    return np.asarray(img, dtype=np.float32)


def _overlap(a: _Hit, b: _Hit, union: bool = False) -> float:
    """Intersection over the smaller box's area (a box inside another is suppressed), or over
    the union (``union``: boxes of very different sizes both survive)."""
    ix = min(a.cx + a.w / 2, b.cx + b.w / 2) - max(a.cx - a.w / 2, b.cx - b.w / 2)
    iy = min(a.cy + a.h / 2, b.cy + b.h / 2) - max(a.cy - a.h / 2, b.cy - b.h / 2)
    if ix <= 0.0 or iy <= 0.0:
        return 0.0
    inter = ix * iy
    if union:
        return inter / (a.w * a.h + b.w * b.h - inter)
    return inter / min(a.w * a.h, b.w * b.h)


def _nms(hits: Sequence[_Hit], overlap: float, keep: int, union: bool = False) -> list[_Hit]:
    out: list[_Hit] = []
    for h in sorted(hits, key=lambda x: -x.score):
        if all(_overlap(h, k, union) <= overlap for k in out):
            out.append(h)
            if len(out) >= keep:
                break
    return out


def _subpixel(res: ImageF32, x: int, y: int) -> tuple[float, float]:
    """Parabolic sub-pixel offset of a peak of ``res`` at (x, y)."""

    def off(m: float, c: float, p: float) -> float:
        d = m - 2.0 * c + p
        return 0.0 if d >= 0.0 else float(np.clip(0.5 * (m - p) / d, -0.5, 0.5))

    dx = off(res[y, x - 1], res[y, x], res[y, x + 1]) if 0 < x < res.shape[1] - 1 else 0.0
    dy = off(res[y - 1, x], res[y, x], res[y + 1, x]) if 0 < y < res.shape[0] - 1 else 0.0
    return dx, dy


class TemplateDetector:
    """Multi-scale NCC template detector (module docstring).

    Args:
        templates: template images (BGR or grayscale) per identity; several per identity are
            allowed (e.g. several kinds of other vessels).  TARGET is required.
        params: search settings.
    """

    def __init__(self, templates: Mapping[Identity, NDArray[np.generic] | Sequence[NDArray[np.generic]]],
                 params: DetectorParams | None = None) -> None:
        self.params = params or DetectorParams()
        self._templates: list[_Template] = []
        for identity, imgs in templates.items():
            seq = [imgs] if isinstance(imgs, np.ndarray) else list(imgs)
            for img in seq:
                g = _gray(img)
                if g.shape[0] < 4 or g.shape[1] < 4 or float(g.std()) < 1.0:
                    raise ValueError(f"templates[{Identity(identity).value}]: need an image of at least 4x4 px "
                                     f"with some contrast, got shape {g.shape}")
                self._templates.append(_Template(Identity(identity), g))
        if not any(t.identity is Identity.TARGET for t in self._templates):
            raise ValueError("templates: a TARGET template is required")
        self._cache: dict[tuple[int, int, int], ImageF32] = {}

    # ------------------------------------------------------------------ public
    def detect(self, frame_bgr: NDArray[np.generic], roi: Roi | None = None) -> tuple[Detection, ...]:
        """Detections on one frame (BGR or grayscale), best first.

        Args:
            frame_bgr: the camera frame.
            roi: search only this region and width range (tracking mode); None: the whole frame
                over the parameters' width range.
        """
        p = self.params
        gray = _gray(frame_bgr)
        H, W = gray.shape
        w_lo, w_hi = p.width_min_fraction, p.width_max_fraction
        x_off = y_off = 0
        if roi is not None:
            w_lo, w_hi = roi.width_min, roi.width_max
            max_aspect = min(t.aspect for t in self._templates)
            mx = 0.5 * w_hi * W
            my = mx / max_aspect
            x0 = max(0, math.floor((roi.u_min + 1.0) * 0.5 * W - mx))
            x1 = min(W, math.ceil((roi.u_max + 1.0) * 0.5 * W + mx))
            y0 = max(0, math.floor((roi.v_min + 1.0) * 0.5 * H - my))
            y1 = min(H, math.ceil((roi.v_max + 1.0) * 0.5 * H + my))
            if x1 - x0 < 8 or y1 - y0 < 8:
                return ()
            gray = gray[y0:y1, x0:x1]
            x_off, y_off = x0, y0
        w_lo = max(w_lo, p.min_width_px / W)  # fewer pixels than this cannot tell a vessel from glint
        if w_lo >= w_hi:
            return ()
        candidates = self._coarse(gray, W, w_lo, w_hi)
        hits = [h for h in (self._refine(gray, c) for c in candidates) if h is not None]
        hits = _nms(hits, p.nms_overlap, p.max_candidates)
        out = []
        for h in hits:
            conf = float(np.clip((h.score - p.score_zero) / (p.score_full - p.score_zero), 0.0, 1.0))
            if h.margin < p.identity_margin:
                conf *= max(h.margin, 0.0) / p.identity_margin
            out.append(Detection(identity=self._templates[h.template].identity, confidence=conf,
                                 u=(h.cx + x_off + 0.5) / W * 2.0 - 1.0, v=(h.cy + y_off + 0.5) / H * 2.0 - 1.0,
                                 width=h.w / W))
        out.sort(key=lambda d: -d.confidence)
        return tuple(out)

    # ------------------------------------------------------------------ stages
    def _scaled(self, k: int, width_px: int) -> ImageF32:
        """Template ``k`` resized to ``width_px`` wide (cached)."""
        t = self._templates[k]
        h_px = max(3, round(width_px / t.aspect))
        key = (k, width_px, h_px)
        img = self._cache.get(key)
        if img is None:
            interp = cv2.INTER_AREA if width_px < t.gray.shape[1] else cv2.INTER_LINEAR
            img = cv2.resize(t.gray, (width_px, h_px), interpolation=interp)
            if len(self._cache) < 4096:
                self._cache[key] = img
        return img

    def _coarse(self, gray: ImageF32, frame_w: int, w_lo: float, w_hi: float) -> list[_Hit]:
        p = self.params
        n = max(1, math.ceil(math.log(w_hi / w_lo) / math.log(p.scale_step)) + 1)
        widths = [w_lo * (w_hi / w_lo) ** (i / max(1, n - 1)) for i in range(n)]
        pyramid = [gray]
        hits: list[_Hit] = []
        for w in widths:
            w_px = w * frame_w
            level = max(0, math.floor(math.log2(w_px / p.coarse_template_px))) if w_px > p.coarse_template_px else 0
            while len(pyramid) <= level:
                if min(pyramid[-1].shape) < 8:
                    break
                pyramid.append(cv2.pyrDown(pyramid[-1]))
            level = min(level, len(pyramid) - 1)
            img = pyramid[level]
            s = img.shape[1] / gray.shape[1]
            tw = max(4, round(w_px * s))
            for k in range(len(self._templates)):
                tpl = self._scaled(k, tw)
                th = tpl.shape[0]
                if tw >= img.shape[1] or th >= img.shape[0]:
                    continue
                res = cv2.matchTemplate(img, tpl, cv2.TM_CCOEFF_NORMED)
                hits.extend(self._peaks(res, tw, th, s, k))
        # over the union: a strong partial match at a smaller width (a vessel's detail) must
        # not suppress the candidate at the vessel's own width, which refinement then prefers;
        # per identity: a scene full of other vessels must not crowd the target's candidates out
        out: list[_Hit] = []
        for ident in dict.fromkeys(t.identity for t in self._templates):
            mine = [h for h in hits if self._templates[h.template].identity is ident]
            out += _nms(mine, p.nms_overlap, p.candidates_per_identity, union=True)
        return sorted(out, key=lambda h: -h.score)[:p.max_candidates]

    def _peaks(self, res: ImageF32, tw: int, th: int, s: float, k: int, keep: int = 3) -> list[_Hit]:
        """Up to ``keep`` peaks of ``res`` above ``coarse_score_min``, each blanking a box-sized area."""
        p = self.params
        out: list[_Hit] = []
        for _ in range(keep):
            _, score, _, (x, y) = cv2.minMaxLoc(res)
            if score < p.coarse_score_min:
                break
            out.append(_Hit(score=float(score), cx=(x + 0.5 * tw) / s - 0.5, cy=(y + 0.5 * th) / s - 0.5,
                            w=tw / s, h=th / s, template=k))
            res[max(0, y - th // 2):y + th // 2 + 1, max(0, x - tw // 2):x + tw // 2 + 1] = -1.0
        return out

    def _refine(self, gray: ImageF32, c: _Hit) -> _Hit | None:
        """Best match of every template at fine widths in a window around candidate ``c``."""
        p = self.params
        H, W = gray.shape
        s = min(1.0, p.refine_template_px / c.w)
        span = p.refine_scale_span
        aspect_max = max(t.aspect for t in self._templates)
        aspect_min = min(t.aspect for t in self._templates)
        half_w = 0.5 * c.w * span + 0.3 * c.w + 2.0
        half_h = 0.5 * c.w * span / aspect_min + 0.3 * c.w / aspect_max + 2.0
        x0, x1 = max(0, math.floor(c.cx - half_w)), min(W, math.ceil(c.cx + half_w) + 1)
        y0, y1 = max(0, math.floor(c.cy - half_h)), min(H, math.ceil(c.cy + half_h) + 1)
        win = gray[y0:y1, x0:x1]
        if s < 1.0:
            win = cv2.resize(win, (max(1, round(win.shape[1] * s)), max(1, round(win.shape[0] * s))),
                             interpolation=cv2.INTER_AREA)
        sx, sy = win.shape[1] / (x1 - x0), win.shape[0] / (y1 - y0)

        def match(k: int, factor: float) -> _Hit | None:
            tw = max(4, round(c.w * sx * factor))
            tpl = self._scaled(k, tw)
            th = tpl.shape[0]
            if tw >= win.shape[1] or th >= win.shape[0]:
                return None
            res = cv2.matchTemplate(win, tpl, cv2.TM_CCOEFF_NORMED)
            _, score, _, (bx, by) = cv2.minMaxLoc(res)
            dx, dy = _subpixel(res, bx, by)
            return _Hit(score=float(score), cx=x0 + (bx + dx + 0.5 * tw) / sx - 0.5,
                        cy=y0 + (by + dy + 0.5 * th) / sy - 0.5, w=tw / sx, h=th / sy, template=k)

        # every template at double steps, then the best one at the single steps in between
        step2 = p.refine_scale_step**2
        n = math.ceil(math.log(span) / math.log(step2))
        best_by_identity: dict[Identity, _Hit] = {}
        top: tuple[_Hit, int] | None = None
        for k, t in enumerate(self._templates):
            for j in range(-n, n + 1):
                h = match(k, step2**j)
                if h is None:
                    continue
                prev = best_by_identity.get(t.identity)
                if prev is None or h.score > prev.score:
                    best_by_identity[t.identity] = h
                if top is None or h.score > top[0].score:
                    top = (h, j)
        if top is not None:
            for half in (-1, 1):
                h = match(top[0].template, p.refine_scale_step ** (2 * top[1] + half))
                ident = self._templates[top[0].template].identity
                if h is not None and h.score > best_by_identity[ident].score:
                    best_by_identity[ident] = h
        if not best_by_identity:
            return None
        ranked = sorted(best_by_identity.values(), key=lambda h: -h.score)
        best = ranked[0]
        margin = best.score - ranked[1].score if len(ranked) > 1 else 1.0
        return _Hit(best.score, best.cx, best.cy, best.w, best.h, best.template, margin)

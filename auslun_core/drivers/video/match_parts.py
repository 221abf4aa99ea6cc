"""The template detector's building blocks: templates and hits, grey conversion, background
masks, box overlap and non-maximum suppression, sub-pixel peaks and the image pyramid
(:mod:`auslun_core.drivers.video.matching` uses them)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from auslun_core.observation import Identity

ImageF32 = NDArray[Any]  # float32 images (OpenCV's stubs type their results loosely)
ImageU8 = NDArray[Any]  # 8-bit grayscale images


@dataclass(frozen=True)
class Template:
    identity: Identity
    gray: ImageF32  # full-resolution grayscale template
    mask: ImageF32 | None  # full-resolution foreground mask (1 vessel, 0 flat background), or None
    neutral: ImageF32 | None  # the template with its flat background at the vessel's mean, or None

    @property
    def aspect(self) -> float:
        return self.gray.shape[1] / self.gray.shape[0]


@dataclass(frozen=True)
class Hit:
    score: float
    cx: float  # box centre, full-resolution pixels
    cy: float
    w: float  # box size, full-resolution pixels
    h: float
    template: int
    margin: float = 1.0
    neutral: bool = False  # found with the template's neutral-background version (coarse search)


def to_gray(img: NDArray[np.generic]) -> ImageU8:
    """8-bit grayscale of a BGR or grayscale image."""
    if img.ndim == 3:
        return cv2.cvtColor(np.ascontiguousarray(img), cv2.COLOR_BGR2GRAY)
    if img.dtype != np.uint8:
        return np.clip(np.asarray(img, dtype=np.float32), 0, 255).astype(np.uint8)
    return np.ascontiguousarray(img)


def background_mask(gray: ImageF32, threshold_dn: float) -> ImageF32 | None:
    """Foreground mask of a template whose border is a flat background (grey levels within
    ``threshold_dn`` of the border's median), or None when the border is not flat or the
    foreground covers almost all or almost none of the template."""
    if threshold_dn <= 0.0:
        return None
    border = np.concatenate([gray[0], gray[-1], gray[:, 0], gray[:, -1]])
    bg = float(np.median(border))
    if float(np.mean(np.abs(border - bg) <= threshold_dn)) < 0.6:
        return None  # a cluttered background: no mask
    fg: ImageU8 = (np.abs(gray - bg) > threshold_dn).astype(np.uint8)
    fg = cv2.morphologyEx(fg, cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8))
    fg = cv2.dilate(fg, np.ones((3, 3), np.uint8))
    share = float(fg.mean())
    if not 0.2 <= share <= 0.92:
        return None
    return fg.astype(np.float32)


def box_overlap(a: Hit, b: Hit, union: bool = False) -> float:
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


def nms(hits: Sequence[Hit], overlap: float, keep: int, union: bool = False,
         width_ratio: float = math.inf, ordered: bool = False) -> list[Hit]:
    """Greedy non-maximum suppression, best score first (``ordered``: in the order given); only
    boxes whose widths are within ``width_ratio`` of each other suppress one another."""
    out: list[Hit] = []
    for h in (hits if ordered else sorted(hits, key=lambda x: -x.score)):
        if all(box_overlap(h, k, union) <= overlap or max(h.w, k.w) >= width_ratio * min(h.w, k.w) for k in out):
            out.append(h)
            if len(out) >= keep:
                break
    return out


def subpixel(res: ImageF32, x: int, y: int) -> tuple[float, float]:
    """Parabolic sub-pixel offset of a peak of ``res`` at (x, y)."""

    def off(m: float, c: float, p: float) -> float:
        d = m - 2.0 * c + p
        return 0.0 if d >= 0.0 else min(0.5, max(-0.5, 0.5 * (m - p) / d))

    dx = off(float(res[y, x - 1]), float(res[y, x]), float(res[y, x + 1])) if 0 < x < res.shape[1] - 1 else 0.0
    dy = off(float(res[y - 1, x]), float(res[y, x]), float(res[y + 1, x])) if 0 < y < res.shape[0] - 1 else 0.0
    return dx, dy


class SpectralImage:
    """One 8-bit image prepared for many correlations by FFT: its spectrum (``cv2.dft`` at an
    optimal size) and, per template size, the root of the windows' summed squared deviations.
    :meth:`ncc` gives what ``cv2.matchTemplate(..., TM_CCOEFF_NORMED)`` gives (to float rounding),
    at about a fifth of its cost on a 320x180 image once the template's spectrum is known: the
    image's transform and the windows' statistics are shared by every template of a size."""

    def __init__(self, img: ImageU8) -> None:
        self.shape: tuple[int, int] = (int(img.shape[0]), int(img.shape[1]))
        self.dft_shape = (cv2.getOptimalDFTSize(self.shape[0]), cv2.getOptimalDFTSize(self.shape[1]))
        self._f = img.astype(np.float32)
        pad = np.zeros(self.dft_shape, np.float32)
        pad[:self.shape[0], :self.shape[1]] = self._f
        self._spectrum = cv2.dft(pad)
        self._sq: ImageF32 | None = None
        self._den: dict[tuple[int, int], ImageF32] = {}

    def template_spectrum(self, tpl: ImageU8) -> tuple[ImageF32, float]:
        """The spectrum of a template's deviations from its mean, at this image's transform size,
        and their norm (what :meth:`ncc` needs of a template; the same for images of a size)."""
        t = tpl.astype(np.float32)
        t -= float(t.mean())
        pad = np.zeros(self.dft_shape, np.float32)
        pad[:t.shape[0], :t.shape[1]] = t
        return cv2.dft(pad), float(np.sqrt(np.sum(t * t, dtype=np.float64)))

    def _inverse_deviation(self, tw: int, th: int) -> ImageF32:
        """1 / sqrt(sum over each tw x th window of (pixel - window mean)^2), the window's
        standard deviation floored at 0.5 DN (cached per size)."""
        got = self._den.get((tw, th))
        if got is None:
            if self._sq is None:
                self._sq = self._f * self._f
            oh, ow = self.shape[0] - th + 1, self.shape[1] - tw + 1
            mean = cv2.boxFilter(self._f, -1, (tw, th), anchor=(0, 0), borderType=cv2.BORDER_CONSTANT)[:oh, :ow]
            mean_sq = cv2.boxFilter(self._sq, -1, (tw, th), anchor=(0, 0), borderType=cv2.BORDER_CONSTANT)[:oh, :ow]
            var = mean_sq - mean * mean
            np.maximum(var, 0.25, out=var)  # a flat window (std below 0.5 DN) correlates with nothing
            got = cv2.pow(var, -0.5) * np.float32(1.0 / math.sqrt(tw * th))
            self._den[(tw, th)] = got
        return got

    def ncc(self, spectrum: ImageF32, norm: float, tw: int, th: int) -> ImageF32:
        """TM_CCOEFF_NORMED of a tw x th template (its :meth:`template_spectrum`) over the image
        (to float rounding: a score may exceed 1 by a few 1e-7)."""
        num = cv2.idft(cv2.mulSpectrums(self._spectrum, spectrum, 0, conjB=True),
                       flags=cv2.DFT_REAL_OUTPUT | cv2.DFT_SCALE)
        inv = self._inverse_deviation(tw, th)
        return cv2.multiply(num[:inv.shape[0], :inv.shape[1]], inv, scale=1.0 / norm)


class Pyramid:
    """Lazily built ``cv2.pyrDown`` levels of one 8-bit image (level 0 the image itself)."""

    def __init__(self, base: ImageU8) -> None:
        self.levels: list[ImageU8] = [base]

    def level(self, k: int) -> tuple[ImageU8, int]:
        """Level ``k`` or the coarsest one at least 8 px a side below it, and its index."""
        while len(self.levels) <= k and min(self.levels[-1].shape[:2]) >= 16:
            self.levels.append(cv2.pyrDown(self.levels[-1]))
        k = min(k, len(self.levels) - 1)
        return self.levels[k], k


__all__ = ["Hit", "ImageF32", "ImageU8", "Pyramid", "SpectralImage", "Template", "background_mask", "box_overlap",
           "nms", "subpixel", "to_gray"]

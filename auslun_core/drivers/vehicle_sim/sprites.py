"""Procedural, seeded side-view vessel sprites: what the frame renderer draws and the detector's templates.

:func:`make_sprite` draws ``target``, ``usv`` (with a checker marker on its mast), ``other`` (a
cargo ship) and ``other_b`` (a fishing boat): each type has its own hull colour, boot band and
superstructure pattern; the ``numpy.random.Generator`` passed in jitters the layout and
textures the paint, so two seeds give similar but not identical vessels.  A :class:`Sprite`'s
width spans the vessel's length and its box centre is the vessel's image point
(:mod:`auslun_core.drivers.vehicle_sim.render`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from auslun_core.observation import Identity

ImageU8 = NDArray[Any]  # uint8 BGR (OpenCV's stubs type their results loosely)
ImageF32 = NDArray[Any]  # float32

#: Sprite names drawn by default and the identity each one is.
SPRITE_IDENTITIES: Mapping[str, Identity] = {
    "target": Identity.TARGET,
    "usv": Identity.USV,
    "other": Identity.OTHER,
    "other_b": Identity.OTHER,
}


@dataclass(frozen=True)
class Sprite:
    """A side-view vessel image: BGR pixels, opacity in [0, 1], and who it is.

    The sprite's width spans the vessel's length; its box centre is the vessel's image point.
    """

    name: str
    identity: Identity
    bgr: ImageU8
    alpha: ImageF32

    @property
    def aspect(self) -> float:
        """Width over height of the sprite box."""
        return self.bgr.shape[1] / self.bgr.shape[0]


def _noisy_fill(img: ImageU8, mask: NDArray[np.bool_], bgr: tuple[int, int, int], sigma_dn: float,
                rng: np.random.Generator) -> None:
    n = int(mask.sum())
    if n == 0:
        return
    noise = rng.normal(0.0, sigma_dn, size=(n, 1))
    img[mask] = np.clip(np.array(bgr, dtype=float)[None, :] + noise, 0, 255).astype(np.uint8)


def _poly_mask(shape: tuple[int, int], pts: Sequence[tuple[float, float]]) -> NDArray[np.bool_]:
    m = np.zeros(shape, dtype=np.uint8)
    cv2.fillPoly(m, [np.round(np.array(pts)).astype(np.int32)], 1)
    return m.astype(bool)


def _rect_mask(shape: tuple[int, int], x0: float, y0: float, x1: float, y1: float) -> NDArray[np.bool_]:
    return _poly_mask(shape, [(x0, y0), (x1, y0), (x1, y1), (x0, y1)])


@dataclass(frozen=True)
class _HullStyle:
    aspect: float
    deck_frac: float  # deck line height from the top, fraction of sprite height
    hull_bgr: tuple[int, int, int]
    band_bgr: tuple[int, int, int]
    bow_rake: float  # fraction of width


_STYLES: Mapping[str, _HullStyle] = {
    "target": _HullStyle(4.0, 0.55, (35, 35, 150), (235, 235, 235), 0.10),
    "usv": _HullStyle(4.5, 0.62, (0, 140, 250), (40, 40, 40), 0.16),
    "other": _HullStyle(3.6, 0.50, (185, 185, 175), (60, 60, 60), 0.07),
    "other_b": _HullStyle(3.2, 0.58, (40, 110, 30), (230, 230, 230), 0.14),
}


def make_sprite(name: str, rng: np.random.Generator, *, width_px: int = 256) -> Sprite:
    """A procedural side-view sprite for ``name`` (one of :data:`SPRITE_IDENTITIES`), seeded by ``rng``.

    Each type has its own hull colour, boot band and superstructure pattern; ``rng`` jitters the
    layout and textures the paint, so two seeds give similar but not identical vessels.
    """
    if name not in _STYLES:
        raise ValueError(f"sprite: unknown vessel type {name!r}, expected one of {sorted(_STYLES)}")
    st = _STYLES[name]
    W = int(width_px)
    H = max(8, round(W / st.aspect))
    shape = (H, W)
    img = np.zeros((H, W, 3), dtype=np.uint8)
    solid = np.zeros(shape, dtype=bool)
    deck = st.deck_frac * H
    j = rng.uniform(-0.02, 0.02, size=8)

    def paint(mask: NDArray[np.bool_], bgr: tuple[int, int, int], sigma: float = 6.0) -> None:
        nonlocal solid
        _noisy_fill(img, mask, bgr, sigma, rng)
        solid |= mask

    # hull: raked bow on the right, a small sheer, transom on the left
    bow = st.bow_rake * W
    hull = _poly_mask(shape, [(0.01 * W, deck), (W - 1, deck - 0.06 * H), (W - 1 - bow, H - 1), (0.04 * W, H - 1)])
    paint(hull, st.hull_bgr)
    band = hull & _rect_mask(shape, 0, deck, W, deck + 0.09 * H)
    _noisy_fill(img, band, st.band_bgr, 5.0, rng)
    boot = hull & _rect_mask(shape, 0, H - 0.08 * H, W, H)
    _noisy_fill(img, boot, (25, 25, 25), 4.0, rng)

    if name == "target":  # white superstructure aft, two tiers of windows, black funnel, mast
        x0, x1 = (0.08 + j[0]) * W, (0.40 + j[1]) * W
        paint(_rect_mask(shape, x0, 0.22 * H, x1, deck), (230, 230, 225))
        paint(_rect_mask(shape, x0 + 0.05 * W, 0.08 * H, x1 - 0.08 * W, 0.22 * H), (220, 220, 215))
        for k in range(6):
            wx = x0 + (k + 0.5) * (x1 - x0) / 6.0
            window = _rect_mask(shape, wx - 0.012 * W, 0.30 * H, wx + 0.012 * W, 0.38 * H)
            _noisy_fill(img, window, (40, 30, 20), 3, rng)
        paint(_rect_mask(shape, (0.45 + j[2]) * W, 0.12 * H, (0.51 + j[2]) * W, deck), (20, 20, 20))
        paint(_rect_mask(shape, (0.75 + j[3]) * W, 0.0, (0.765 + j[3]) * W, deck), (60, 60, 60), 3)
        paint(_rect_mask(shape, (0.62 + j[4]) * W, 0.42 * H, (0.86 + j[4]) * W, deck), (50, 90, 50))
    elif name == "usv":  # low grey cabin, mast with a 2x2 black/white checker marker
        paint(_rect_mask(shape, (0.30 + j[0]) * W, 0.40 * H, (0.62 + j[1]) * W, deck), (150, 150, 150))
        mx = (0.46 + j[2]) * W
        paint(_rect_mask(shape, mx - 0.01 * W, 0.05 * H, mx + 0.01 * W, 0.40 * H), (90, 90, 90), 3)
        s = 0.16 * H
        for a in range(2):
            for b in range(2):
                colour = (245, 245, 245) if (a + b) % 2 == 0 else (10, 10, 10)
                paint(_rect_mask(shape, mx + (a - 1) * s, b * s, mx + a * s, (b + 1) * s), colour, 2)
    elif name == "other":  # cargo: coloured container stacks mid-ship, dark blue bridge forward
        n_stacks = 7
        for k in range(n_stacks):
            cx0 = (0.12 + 0.06 * k) * W
            top = (0.22 + 0.06 * rng.integers(0, 3)) * H
            c3 = rng.integers(30, 230, size=3)
            paint(_rect_mask(shape, cx0, top, cx0 + 0.055 * W, deck), (int(c3[0]), int(c3[1]), int(c3[2])))
        x0 = (0.58 + j[0]) * W
        paint(_rect_mask(shape, x0, 0.10 * H, x0 + 0.14 * W, deck), (120, 50, 20))
        _noisy_fill(img, _rect_mask(shape, x0 + 0.01 * W, 0.15 * H, x0 + 0.13 * W, 0.22 * H), (235, 235, 235), 3, rng)
        paint(_rect_mask(shape, (0.80 + j[1]) * W, 0.28 * H, (0.83 + j[1]) * W, deck), (200, 200, 200), 3)
    else:  # fishing boat: tall white wheelhouse forward of mid, mast with a boom, net drum aft
        x0 = (0.52 + j[0]) * W
        paint(_rect_mask(shape, x0, 0.12 * H, x0 + 0.20 * W, deck), (235, 235, 235))
        _noisy_fill(img, _rect_mask(shape, x0 + 0.02 * W, 0.18 * H, x0 + 0.18 * W, 0.28 * H), (60, 40, 30), 3, rng)
        mx = (0.35 + j[1]) * W
        paint(_rect_mask(shape, mx - 0.01 * W, 0.0, mx + 0.01 * W, deck), (70, 70, 70), 3)
        boom = np.zeros(shape, dtype=np.uint8)
        cv2.line(boom, (round(mx), round(0.05 * H)), (round(0.08 * W), round(0.45 * H)), 1, max(1, W // 128))
        paint(boom.astype(bool), (70, 70, 70), 3)
        paint(_rect_mask(shape, 0.10 * W, 0.35 * H, 0.24 * W, deck), (30, 120, 200))

    alpha = cv2.GaussianBlur(solid.astype(np.float32), (3, 3), 0.7)
    return Sprite(name=name, identity=SPRITE_IDENTITIES[name], bgr=img, alpha=alpha)


def default_sprites(rng: np.random.Generator, *, width_px: int = 256) -> dict[str, Sprite]:
    """One sprite of each type of :data:`SPRITE_IDENTITIES`."""
    return {name: make_sprite(name, rng, width_px=width_px) for name in SPRITE_IDENTITIES}


__all__ = ["SPRITE_IDENTITIES", "ImageF32", "ImageU8", "Sprite", "default_sprites", "make_sprite"]

"""Camera frames of the simulated scene, so that the vision detector runs on real pixels.

:class:`FrameRenderer` draws a BGR frame from the pod pose: sky and sea (a gradient in the
depression angle plus a seeded wave texture), the horizon line, whitecaps, sun-glint patches,
then the vessels as textured side-view sprites at their projected size and position, far ones
first, and sensor noise.

Projection is the pinhole model of :mod:`auslun_core.camera`: a local point p_L seen from the
UAV at p_uav is p_C = R_L_C^T (p_L - p_uav) (camera forward-left-up, x the optical axis, depth
x = p_C[0]); its image point is u = -y / (x tan(H/2)) = -tan(alpha) / tan(H/2) and
v = -z / (x tan(V/2)) = tan(epsilon) / tan(V/2), and a vessel of length L has the apparent
width fraction w = L / (2 x tan(H/2)).  The sprite's box (width w, the sprite's aspect ratio)
is centred on the projected vessel position: that box centre is the truth the detector is
scored against (:meth:`FrameRenderer.project`).

The sprites are procedural and seeded (:mod:`auslun_core.drivers.vehicle_sim.sprites`).  Every
random draw uses the ``numpy.random.Generator`` passed in.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from auslun_core.camera import vfov_from_hfov
from auslun_core.drivers.vehicle_sim.sprites import ImageF32, ImageU8, Sprite, default_sprites
from auslun_core.frames import R_L_C
from auslun_core.observation import Identity


@dataclass(frozen=True)
class RenderParams:
    """Frame renderer settings.

    Attributes:
        width_px, height_px: frame size (the image aspect ratio is their quotient).
        sprite_width_px: resolution of the procedural sprites.
        sea_texture_sigma_dn: wave-texture standard deviation (digital numbers, 0..255 scale).
        sensor_noise_sigma_dn: per-pixel sensor noise.
        whitecap_count: small bright specks scattered over the sea.
        glint_patch_max: up to this many sun-glint patches per frame (uniform 0..max).
        glint_speck_count: bright specks per glint patch.
        haze_depression_rad: depression angle over which the sea goes from the horizon haze
            colour to its deep colour.
    """

    width_px: int = 1280
    height_px: int = 720
    sprite_width_px: int = 256
    sea_texture_sigma_dn: float = 9.0
    sensor_noise_sigma_dn: float = 3.0
    whitecap_count: int = 60
    glint_patch_max: int = 3
    glint_speck_count: int = 120
    haze_depression_rad: float = 0.04

    def __post_init__(self) -> None:
        for name in ("width_px", "height_px"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= 64):
                raise ValueError(f"{name}: must be an integer >= 64, got {value!r}")
        if not (isinstance(self.sprite_width_px, int) and self.sprite_width_px >= 32):
            raise ValueError(f"sprite_width_px: must be an integer >= 32, got {self.sprite_width_px!r}")
        for name in ("sea_texture_sigma_dn", "sensor_noise_sigma_dn"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.0 <= value <= 100.0):
                raise ValueError(f"{name}: must be in [0, 100], got {value!r}")
        for name in ("whitecap_count", "glint_patch_max", "glint_speck_count"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= 0):
                raise ValueError(f"{name}: must be an integer >= 0, got {value!r}")
        if not (math.isfinite(self.haze_depression_rad) and self.haze_depression_rad > 0.0):
            raise ValueError(f"haze_depression_rad: must be > 0, got {self.haze_depression_rad!r}")

    @property
    def aspect_ratio(self) -> float:
        return self.width_px / self.height_px


@dataclass(frozen=True)
class PodPose:
    """Where the camera looks from.

    Attributes:
        pitch_down_rad, yaw_left_rad: pod angles (stabilised: relative to a level body unless
            ``attitude_rad`` says otherwise).
        hfov_rad: horizontal field of view.
        uav_position_m: camera position in L (ENU, the water at z = 0).
        attitude_rad: body (roll, pitch down, yaw left), R_L_B = Rz Ry Rx.
    """

    pitch_down_rad: float
    yaw_left_rad: float
    hfov_rad: float
    uav_position_m: tuple[float, float, float] = (0.0, 0.0, 100.0)
    attitude_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.hfov_rad) and 0.0 < self.hfov_rad < math.pi):
            raise ValueError(f"hfov_rad: must be in (0, pi), got {self.hfov_rad!r}")
        if len(self.uav_position_m) != 3 or self.uav_position_m[2] <= 0.0:
            raise ValueError(f"uav_position_m: need (x, y, z) with z > 0, got {self.uav_position_m!r}")

    def R_L_C(self) -> NDArray[np.float64]:
        """Camera-to-local rotation."""
        roll, pitch, yaw = self.attitude_rad
        return R_L_C(self.pitch_down_rad, self.yaw_left_rad, roll, pitch, yaw)


@dataclass(frozen=True)
class RenderVessel:
    """A vessel to draw: position of its centre in L (z = 0 on the water), length, sprite name."""

    position_m: tuple[float, float, float]
    length_m: float
    sprite: str

    def __post_init__(self) -> None:
        if not (math.isfinite(self.length_m) and self.length_m > 0.0):
            raise ValueError(f"length_m: must be > 0, got {self.length_m!r}")


@dataclass(frozen=True)
class ProjectedVessel:
    """Projected truth of one vessel: box centre (u right, v down), width fraction, box height
    fraction of the image height, camera depth (m; <= 0 behind the camera), identity."""

    u: float
    v: float
    width: float
    height: float
    depth_m: float
    identity: Identity
    sprite: str

    @property
    def in_front(self) -> bool:
        return self.depth_m > 1e-3

    @property
    def fully_in_image(self) -> bool:
        return (self.in_front and abs(self.u) + self.width <= 1.0 and abs(self.v) + self.height <= 1.0)


# --------------------------------------------------------------------------- renderer
class FrameRenderer:
    """Draws camera frames of the sea, the horizon and the vessels (module docstring).

    Args:
        params: frame size and clutter settings.
        sprites: the vessel sprites by name (default: :func:`default_sprites` from ``rng``).
        rng: generator for the default sprites (required when ``sprites`` is None).
    """

    #: Sea, horizon haze and sky colours (BGR).
    SEA_DEEP_BGR = (95, 70, 35)
    SEA_HAZE_BGR = (150, 135, 115)
    SKY_HORIZON_BGR = (215, 205, 190)
    SKY_ZENITH_BGR = (200, 150, 95)

    def __init__(self, params: RenderParams | None = None, *, sprites: Mapping[str, Sprite] | None = None,
                 rng: np.random.Generator | None = None) -> None:
        self.params = params or RenderParams()
        if sprites is None:
            if rng is None:
                raise ValueError("rng: a generator is needed to draw the default sprites")
            sprites = default_sprites(rng, width_px=self.params.sprite_width_px)
        self.sprites: dict[str, Sprite] = dict(sprites)

    # ------------------------------------------------------------------ truth
    def project(self, pose: PodPose, vessels: Sequence[RenderVessel]) -> list[ProjectedVessel]:
        """Projected truth of each vessel, in the order given (eq. camera_coordinate, pinhole)."""
        p = self.params
        th = math.tan(0.5 * pose.hfov_rad)
        tv = math.tan(0.5 * vfov_from_hfov(pose.hfov_rad, p.aspect_ratio))
        R = pose.R_L_C()
        p_uav = np.asarray(pose.uav_position_m, dtype=float)
        out: list[ProjectedVessel] = []
        for ves in vessels:
            sprite = self._sprite(ves.sprite)
            pc = R.T @ (np.asarray(ves.position_m, dtype=float) - p_uav)
            x = float(pc[0])
            xs = x if x > 1e-3 else 1e-3
            w = ves.length_m / (2.0 * xs * th)
            h_frac = w * p.aspect_ratio / sprite.aspect  # height as a fraction of the image height
            out.append(ProjectedVessel(u=float(-pc[1] / (xs * th)), v=float(-pc[2] / (xs * tv)), width=w,
                                       height=h_frac, depth_m=x, identity=sprite.identity, sprite=ves.sprite))
        return out

    def template(self, identity: Identity | str, *, width_px: int | None = None) -> ImageU8:
        """The template image the detector uses for ``identity`` (or a sprite name): the sprite
        over a flat sea colour, cropped to its box, ``width_px`` wide (default: sprite size)."""
        name = identity.value if isinstance(identity, Identity) else str(identity)
        sprite = self._sprite(name)
        bg = np.empty_like(sprite.bgr)
        bg[:] = self.SEA_DEEP_BGR
        a = sprite.alpha[..., None]
        img: ImageU8 = (sprite.bgr.astype(np.float32) * a + bg.astype(np.float32) * (1.0 - a)).astype(np.uint8)
        if width_px is not None and width_px != img.shape[1]:
            h = max(4, round(width_px / sprite.aspect))
            img = cv2.resize(img, (int(width_px), h), interpolation=cv2.INTER_AREA)
        return img

    def templates(self) -> dict[Identity, list[ImageU8]]:
        """Templates of every sprite grouped by identity (what :class:`TemplateDetector` takes)."""
        out: dict[Identity, list[ImageU8]] = {}
        for name, sprite in self.sprites.items():
            out.setdefault(sprite.identity, []).append(self.template(name))
        return out

    # ------------------------------------------------------------------ drawing
    def render(self, pose: PodPose, vessels: Sequence[RenderVessel], rng: np.random.Generator) -> ImageU8:
        """A BGR uint8 frame of ``height_px`` x ``width_px`` seen from ``pose``."""
        p = self.params
        img, sea = self._background(pose, rng)
        proj = self.project(pose, vessels)
        for k in sorted(range(len(vessels)), key=lambda i: -proj[i].depth_m):
            if proj[k].in_front:
                self._draw_sprite(img, self._sprite(vessels[k].sprite), proj[k])
        if p.sensor_noise_sigma_dn > 0:
            img += rng.normal(0.0, p.sensor_noise_sigma_dn, size=img.shape[:2]).astype(np.float32)[..., None]
        return np.clip(img, 0, 255).astype(np.uint8)

    def _sprite(self, name: str) -> Sprite:
        try:
            return self.sprites[name]
        except KeyError:
            raise ValueError(f"sprite: unknown sprite {name!r}, have {sorted(self.sprites)}") from None

    def _background(self, pose: PodPose, rng: np.random.Generator) -> tuple[ImageF32, NDArray[np.bool_]]:
        """Sky, sea gradient, wave texture, horizon, whitecaps and glint; float32 BGR and the sea mask."""
        p = self.params
        W, H = p.width_px, p.height_px
        th = math.tan(0.5 * pose.hfov_rad)
        tv = th / p.aspect_ratio
        R = pose.R_L_C()
        u = (np.arange(W, dtype=np.float32) + 0.5) / W * 2.0 - 1.0
        v = (np.arange(H, dtype=np.float32) + 0.5) / H * 2.0 - 1.0
        # ray (1, -u th, -v tv) in C; its up component in L and its norm
        dz = (R[2, 0] - R[2, 1] * th * u[None, :] - R[2, 2] * tv * v[:, None]).astype(np.float32)
        norm = np.sqrt(1.0 + (th * u[None, :]) ** 2 + (tv * v[:, None]) ** 2).astype(np.float32)
        sin_el = dz / norm  # sine of the ray's elevation above the horizon
        sea = sin_el < 0.0
        # colour ramps: sea from haze at the horizon to deep; sky from horizon haze to zenith blue
        f_sea = 1.0 - np.exp(np.minimum(sin_el, 0.0) / p.haze_depression_rad)
        f_sky = np.clip(sin_el / 0.3, 0.0, 1.0)
        deep, haze = np.array(self.SEA_DEEP_BGR, np.float32), np.array(self.SEA_HAZE_BGR, np.float32)
        sky0, sky1 = np.array(self.SKY_HORIZON_BGR, np.float32), np.array(self.SKY_ZENITH_BGR, np.float32)
        img = np.where(sea[..., None], haze + (deep - haze) * f_sea[..., None], sky0 + (sky1 - sky0) * f_sky[..., None])
        img = img.astype(np.float32)
        # wave texture: horizontally stretched low-frequency noise plus a finer octave
        if p.sea_texture_sigma_dn > 0:
            tex = np.zeros((H, W), np.float32)
            for gw, gh, amp in ((W // 16, H // 24, 0.8), (W // 4, H // 6, 0.6)):
                g = rng.normal(0.0, 1.0, size=(gh, gw)).astype(np.float32)
                tex += amp * cv2.resize(g, (W, H), interpolation=cv2.INTER_CUBIC)
            tex *= p.sea_texture_sigma_dn * (0.3 + 0.7 * f_sea)
            img += np.where(sea, tex, 0.0)[..., None]
        # horizon haze line: a bright thin band where the elevation crosses zero
        band = np.exp(-((sin_el / (0.6 * tv * 2.0 / H)) ** 2)).astype(np.float32)
        img += 25.0 * band[..., None]
        self._specks(img, sea, rng)
        return img, sea

    def _specks(self, img: ImageF32, sea: NDArray[np.bool_], rng: np.random.Generator) -> None:
        """Whitecaps over the whole sea and clustered sun-glint patches."""
        p = self.params
        H, W = sea.shape
        rows = np.flatnonzero(sea.any(axis=1))
        if len(rows) == 0:
            return
        layer: ImageF32 = np.zeros((H, W), np.float32)

        def speck(x: float, y: float, rx: float, ry: float, level: float) -> None:
            cv2.ellipse(layer, (round(x), round(y)), (max(1, round(rx)), max(1, round(ry))), 0.0, 0.0, 360.0,
                        float(level), -1)

        y_lo, y_hi = float(rows[0]), float(rows[-1])
        for _ in range(p.whitecap_count):
            y = rng.uniform(y_lo, y_hi)
            scale = 0.5 + 3.0 * (y - y_lo) / max(1.0, y_hi - y_lo)
            speck(rng.uniform(0, W), y, scale * rng.uniform(1.0, 3.0), scale * rng.uniform(0.5, 1.2),
                  rng.uniform(40.0, 110.0))
        for _ in range(int(rng.integers(0, p.glint_patch_max + 1))):
            cx, cy = rng.uniform(0, W), rng.uniform(y_lo, y_hi)
            sx, sy = rng.uniform(0.03, 0.15) * W, rng.uniform(0.02, 0.08) * H
            for _ in range(p.glint_speck_count):
                speck(cx + sx * rng.normal(), cy + sy * rng.normal(), rng.uniform(1.0, 5.0), rng.uniform(0.5, 2.0),
                      rng.uniform(120.0, 220.0))
        layer = cv2.GaussianBlur(layer, (0, 0), 0.8)
        img += np.where(sea, layer, 0.0)[..., None]

    def _draw_sprite(self, img: ImageF32, sprite: Sprite, pv: ProjectedVessel) -> None:
        p = self.params
        W, H = p.width_px, p.height_px
        w_px = pv.width * W
        if w_px < 2.0 or w_px > 4.0 * W:
            return
        h_px = w_px / sprite.aspect
        cx, cy = (pv.u + 1.0) * 0.5 * W, (pv.v + 1.0) * 0.5 * H
        x0, y0 = cx - 0.5 * w_px, cy - 0.5 * h_px
        # the sprite mapped by scale + sub-pixel translation onto the covered window of the frame
        ix0, iy0 = max(0, math.floor(x0)), max(0, math.floor(y0))
        ix1, iy1 = min(W, math.ceil(x0 + w_px) + 1), min(H, math.ceil(y0 + h_px) + 1)
        if ix1 <= ix0 or iy1 <= iy0:
            return
        sx = w_px / sprite.bgr.shape[1]
        sy = h_px / sprite.bgr.shape[0]
        M = np.array([[sx, 0.0, x0 - ix0 + 0.5 * sx - 0.5], [0.0, sy, y0 - iy0 + 0.5 * sy - 0.5]], dtype=np.float64)
        size = (ix1 - ix0, iy1 - iy0)
        src_bgr = sprite.bgr
        src_a = sprite.alpha
        if sx < 0.5:  # pre-shrink to avoid aliasing, then warp the rest of the way
            f = max(sx, sy) * 2.0
            nw, nh = max(2, round(src_bgr.shape[1] * f)), max(2, round(src_bgr.shape[0] * f))
            src_bgr = cv2.resize(src_bgr, (nw, nh), interpolation=cv2.INTER_AREA)
            src_a = cv2.resize(src_a, (nw, nh), interpolation=cv2.INTER_AREA)
            kx, ky = sprite.bgr.shape[1] / nw, sprite.bgr.shape[0] / nh
            M = M @ np.array([[kx, 0.0, 0.5 * kx - 0.5], [0.0, ky, 0.5 * ky - 0.5], [0.0, 0.0, 1.0]])
        bgr = cv2.warpAffine(src_bgr.astype(np.float32), M, size, flags=cv2.INTER_LINEAR,
                             borderMode=cv2.BORDER_CONSTANT, borderValue=(0, 0, 0))
        a = cv2.warpAffine(src_a, M, size, flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        win = img[iy0:iy1, ix0:ix1]
        win *= 1.0 - a[..., None]
        win += bgr * a[..., None]


__all__ = ["FrameRenderer", "PodPose", "ProjectedVessel", "RenderParams", "RenderVessel"]

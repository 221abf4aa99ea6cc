"""Base layers from georeferenced files: a GeoTIFF or an MBTiles file becomes one north-up image
in the mission's local frame (x east, y north, metres: the tangent plane at the mission's
geodetic origin, the frame :mod:`gcs_server.geo` puts imported polygons in, with pymap3d), and
the corners of that image in local metres (west, south, east, north).

Decisions where the requirement is silent:

* **Decoded here, not in the browser**: browsers read neither TIFF nor SQLite.  The route copies
  the upload into a temporary directory for the request and deletes it after; nothing is kept.
* **Warped, not placed by its corners.**  Each output pixel's centre (local metres) goes to
  latitude / longitude (pymap3d, the inverse of ``geo.polygon_to_local``), to the file's CRS
  (pyproj: any geographic or projected CRS with an EPSG code, e.g. EPSG:4326, web mercator
  EPSG:3857, UTM EPSG:326xx / 327xx, national grids), to the file's pixel, and OpenCV's
  ``remap`` samples it (bilinear).  The exact chain is evaluated on a grid of about
  ``MAP_NODES`` x ``MAP_NODES`` nodes and interpolated bilinearly in between (under 0.01 px off,
  checked in tests/unit/test_base_layer.py).  Placing the file's north-up image by the bounding
  box of its corners instead would be off by the convergence of the meridians: for a 10 km
  square at 24.5 deg N, by up to 3.6 m (EPSG:4326 or 3857, centred on the origin), 10.7 m
  (centred 10 km east of it) and 177 m (UTM zone 40N, 2.4 deg of longitude west of its central
  meridian, where the grid is turned 1 deg from true north): BOX_PLACEMENT_ERROR_M, measured by
  the same test.  The warp also places a rotated ``ModelTransformation`` (GDAL writes one for a
  rotated grid), which the corners cannot.
* **Libraries**: tifffile reads the TIFF and its GeoKeys; imagecodecs (its codec package, ~80 MB
  installed) decodes LZW, JPEG, PackBits, WebP and ZSTD tiles, which tifffile alone cannot (it
  has Deflate and LZMA only), and LZW / JPEG are what GDAL and QGIS exports commonly use.
  pyproj (~33 MB) rather than hand-written projections: any EPSG CRS, UTM included.  PROJ's
  network is off (its default), so a datum shift without a local grid is PROJ's ballpark
  (WGS84-based CRSs, which the targets of this console use, need none).
* **What is shown**: the file's extent within the area of interest: the saved mission's polygon
  and UAV padded by ``AREA_PAD_M`` (``mission_id`` given), else the square of +-``RANGE_M``
  around the origin (far beyond the pod camera's reach; the tangent plane is still a good map
  there).  A file that does not reach it is refused.  At most ``MAX_OUT_PX`` a side, never finer
  than the file's own pixel; a finer file is averaged down (``INTER_AREA``) before the warp, and
  of a GeoTIFF's overviews (reduced-resolution pages, as in a cloud-optimized GeoTIFF) the
  coarsest one still at least as fine as the output is decoded.
* **Samples**: 8-bit grey, grey + alpha, RGB, RGBA and palette rasters as they are; any other
  type (16-bit, 32-bit, float) is stretched linearly from its 0.5th to its 99.5th percentile (all
  bands together, nodata left out) to 8 bits; of more than four bands the first three are shown
  as RGB.  GDAL_NODATA pixels, the file's alpha and everything outside the file are transparent.
  The result is a PNG (lossless, with alpha).
* **MBTiles** (raster tiles, PNG / JPEG / WebP): the zoom level is the finest whose tiles over
  the area of interest (within the metadata ``bounds`` when given) fit ``MAX_OUT_PX`` a side;
  when even the coarsest does not, the coarsest, if its mosaic stays under ``MAX_MOSAIC_PX`` a
  side.  The tiles are mosaicked in web mercator and warped like an EPSG:3857 GeoTIFF.  Rows are
  TMS (south first) unless the metadata says ``scheme: xyz``.

Every refusal is a :class:`BaseLayerError` with the reason; the route turns it into a 422 naming
``file``.  Angles are degrees here (the edge); the frame is metres.
"""

from __future__ import annotations

import logging
import math
import sqlite3
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pymap3d
import pyproj
import tifffile
from pyproj.exceptions import CRSError

logger = logging.getLogger(__name__)

#: Bounds in local metres: (west, south, east, north).
Bounds = tuple[float, float, float, float]

MAX_FILE_BYTES = 256_000_000
#: the largest raster (one overview level) decoded in memory
MAX_DECODED_BYTES = 512_000_000
MAX_OUT_PX = 4096
MAX_MOSAIC_PX = 8192
MAP_NODES = 65
AREA_PAD_M = 2000.0
RANGE_M = 25_000.0
#: mean Earth radius, only for the tangent plane's drop below the origin's height (see _ground_up)
EARTH_RADIUS_M = 6_371_008.8
WEB_MERCATOR_HALF_M = 20_037_508.342789244
#: the largest pixel offset (m) of a 10 km square at 24.5 deg N placed by its corners' bounding box
#: instead of warped: EPSG:4326 centred on the origin, centred 10 km east of it, and UTM 40N at
#: 54.6 deg E (tests/unit/test_base_layer.py measures them; quoted in the module docstring)
BOX_PLACEMENT_ERROR_M = (3.6, 10.7, 177.0)

_TIFF_MAGIC = (b"II*\x00", b"MM\x00*", b"II+\x00", b"MM\x00+")
_SQLITE_MAGIC = b"SQLite format 3\x00"
_PNG_JPEG_MAGIC = (b"\x89PNG", b"\xff\xd8\xff")
_USER_DEFINED = 32767
_GDAL_NODATA = 42113


class BaseLayerError(ValueError):
    """A file that cannot be a base layer; ``reason`` says why (the route names ``file``)."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


@dataclass(frozen=True)
class Origin:
    """Geodetic origin of the local frame (WGS84; degrees, metres)."""

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0


@dataclass(frozen=True)
class BaseLayer:
    """The image (PNG bytes) and where it goes on the map, in local metres."""

    png: bytes
    bounds_m: Bounds
    width_px: int
    height_px: int
    pixel_m: float
    description: str


class LocalFrame:
    """A CRS and the mission's local frame: points both ways (numpy arrays)."""

    def __init__(self, crs: pyproj.CRS, origin: Origin) -> None:
        self.origin = origin
        self._to_lonlat = pyproj.Transformer.from_crs(crs, "EPSG:4326", always_xy=True)
        self._from_lonlat = pyproj.Transformer.from_crs("EPSG:4326", crs, always_xy=True)

    def lonlat_to_local(self, lon: np.ndarray, lat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """East, north (m) of ground points (at the origin's height); NaN beyond 90 deg of arc
        from the origin, whose tangent-plane place would fold back onto the near side."""
        o = self.origin
        e, n, u = pymap3d.geodetic2enu(lat, lon, o.alt_m, o.lat_deg, o.lon_deg, o.alt_m)
        near = np.asarray(u, float) > -EARTH_RADIUS_M
        return np.where(near, np.asarray(e, float), np.nan), np.where(near, np.asarray(n, float), np.nan)

    def local_to_lonlat(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        o = self.origin
        lat, lon, _ = pymap3d.enu2geodetic(x, y, _ground_up(x, y), o.lat_deg, o.lon_deg, o.alt_m)
        return np.asarray(lon, float), np.asarray(lat, float)

    def to_local(self, cx: np.ndarray, cy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """CRS coordinates to local metres (non-finite where the CRS has no such point)."""
        lon, lat = self._to_lonlat.transform(np.asarray(cx, float), np.asarray(cy, float), errcheck=False)
        lon, lat = np.asarray(lon, float), np.asarray(lat, float)
        ok = np.isfinite(lon) & np.isfinite(lat) & (np.abs(lat) <= 90)
        x, y = self.lonlat_to_local(np.where(ok, lon, 0.0), np.where(ok, lat, 0.0))
        return np.where(ok, x, np.nan), np.where(ok, y, np.nan)

    def from_local(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        lon, lat = self.local_to_lonlat(np.asarray(x, float), np.asarray(y, float))
        cx, cy = self._from_lonlat.transform(lon, lat, errcheck=False)
        return np.asarray(cx, float), np.asarray(cy, float)


def _ground_up(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The up coordinate of the ground (the origin's height) under the tangent-plane point
    (x, y): the plane leaves the sphere by (x^2 + y^2) / 2R.  With it, local -> geodetic -> local
    returns (x, y) to a millimetre at 25 km (without it, ~0.2 m)."""
    return -(np.square(x) + np.square(y)) / (2 * EARTH_RADIUS_M)


@dataclass
class _Source:
    """A georeferenced raster before decoding.

    ``affine`` maps level-0 pixel-edge coordinates (u right, v down; (0, 0) is the upper-left
    corner of the upper-left pixel, (width, height) the lower-right corner) to the CRS:
    ``[X, Y] = affine @ [u, v, 1]``.  ``load(window, factor)`` gives the RGBA uint8 pixels of a
    level-0 window (u0, v0, u1, v1), possibly from a reduced level up to ``factor`` times
    coarser, as (array, su, sv, a0, b0): array edge coordinate a = u * su - a0, b = v * sv - b0.
    """

    crs: pyproj.CRS
    affine: np.ndarray
    width_px: int
    height_px: int
    description: str
    load: Callable[[tuple[int, int, int, int], float], tuple[np.ndarray, float, float, float, float]]
    close: Callable[[], None] = lambda: None
    #: what ``load`` chose (an overview level), for the description
    notes: list[str] = field(default_factory=list)


# ---------------------------------------------------------------------------------------- the area

def mission_area(mission: dict[str, Any]) -> Bounds:
    """The area of interest of a mission-file object: its polygon and UAV, padded by AREA_PAD_M."""
    pts = [(float(p[0]), float(p[1])) for p in mission.get("polygon") or []]
    uav = mission.get("uav") or {}
    if "x" in uav and "y" in uav:
        pts.append((float(uav["x"]), float(uav["y"])))
    if not pts:
        return default_area()
    xs, ys = [p[0] for p in pts], [p[1] for p in pts]
    return (min(xs) - AREA_PAD_M, min(ys) - AREA_PAD_M, max(xs) + AREA_PAD_M, max(ys) + AREA_PAD_M)


def default_area() -> Bounds:
    """Without a mission: the square of +-RANGE_M around the origin."""
    return (-RANGE_M, -RANGE_M, RANGE_M, RANGE_M)


def _fmt_bounds(b: Bounds) -> str:
    return f"x {b[0]:.0f}..{b[2]:.0f} m, y {b[1]:.0f}..{b[3]:.0f} m"


def _rect_points(b: Bounds, n: int) -> tuple[np.ndarray, np.ndarray]:
    """An n x n grid over the rectangle b (edges included)."""
    gx, gy = np.meshgrid(np.linspace(b[0], b[2], n), np.linspace(b[1], b[3], n))
    return gx.ravel(), gy.ravel()


# ---------------------------------------------------------------------------------------- the warp

def _apply(affine: np.ndarray, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return affine[0, 0] * u + affine[0, 1] * v + affine[0, 2], affine[1, 0] * u + affine[1, 1] * v + affine[1, 2]


def _inverse(affine: np.ndarray) -> np.ndarray:
    full = np.vstack([affine, [0.0, 0.0, 1.0]])
    inv: np.ndarray = np.linalg.inv(full)[:2]
    return inv


def _cover(width: int, height: int, n: int = 33) -> tuple[np.ndarray, np.ndarray]:
    """An n x n grid of pixel-edge points over the whole raster (its outline included)."""
    gu, gv = np.meshgrid(np.linspace(0.0, width, n), np.linspace(0.0, height, n))
    return gu.ravel(), gv.ravel()


def dense_map(frame: LocalFrame, to_array: np.ndarray, ext: Bounds, out_w: int, out_h: int,
              nodes: int = MAP_NODES) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """The source pixel (array centre coordinates, as ``cv2.remap`` wants) of every output pixel:
    (map_x, map_y, where valid or None if everywhere).

    The exact chain (local -> lon/lat -> CRS -> pixel) is evaluated at nodes every ``step``
    output pixels, one node beyond each edge, and ``cv2.resize`` interpolates them bilinearly:
    for an upscale it puts node k at output pixel (k + 0.5) step - 0.5 - step, which the slice
    [step, step + out) then starts at pixel 0 (so no border pixel is held constant)."""
    step = max(1, math.ceil(max(out_w, out_h) / (nodes - 3)))
    mx, my = math.ceil(out_w / step) + 2, math.ceil(out_h / step) + 2
    xd = (np.arange(mx) + 0.5) * step - 0.5 - step
    yd = (np.arange(my) + 0.5) * step - 0.5 - step
    res_x, res_y = (ext[2] - ext[0]) / out_w, (ext[3] - ext[1]) / out_h
    gx, gy = np.meshgrid(ext[0] + (xd + 0.5) * res_x, ext[3] - (yd + 0.5) * res_y)
    a, b = _apply(to_array, *frame.from_local(gx, gy))
    good = np.isfinite(a) & np.isfinite(b)
    a, b = np.where(good, a - 0.5, -1e6), np.where(good, b - 0.5, -1e6)  # -1e6: outside, transparent

    def dense(v: np.ndarray) -> np.ndarray:
        big = cv2.resize(v.astype(np.float32), (mx * step, my * step), interpolation=cv2.INTER_LINEAR)
        out: np.ndarray = big[step:step + out_h, step:step + out_w]
        return np.ascontiguousarray(out)

    valid = None if good.all() else dense(good.astype(np.float32)) >= 1.0 - 1e-6
    return dense(a), dense(b), valid


def warp(src: _Source, origin: Origin, area: Bounds) -> tuple[np.ndarray, Bounds, float]:
    """The source's RGBA image over its extent within ``area`` in the local frame:
    (image, bounds, pixel size in metres)."""
    frame = LocalFrame(src.crs, origin)
    to_level0 = _inverse(src.affine)  # CRS -> level-0 pixel edges
    ou, ov = _cover(src.width_px, src.height_px)
    lx, ly = frame.to_local(*_apply(src.affine, ou, ov))
    ok = np.isfinite(lx) & np.isfinite(ly)
    if not ok.any():
        raise BaseLayerError(f"its corners do not map to latitude / longitude ({_crs_name(src.crs)})")
    spans: Bounds = (float(lx[ok].min()), float(ly[ok].min()), float(lx[ok].max()), float(ly[ok].max()))
    ext: Bounds = (max(spans[0], area[0]), max(spans[1], area[1]), min(spans[2], area[2]), min(spans[3], area[3]))
    if not (ext[2] > ext[0] and ext[3] > ext[1]):
        raise BaseLayerError(f"no overlap with the mission area: the file spans {_fmt_bounds(spans)} "
                             f"in the mission's frame, the area is {_fmt_bounds(area)}")
    # the level-0 window under the extent
    gx, gy = _rect_points(ext, 17)
    pu, pv = _apply(to_level0, *frame.from_local(gx, gy))
    good = np.isfinite(pu) & np.isfinite(pv)
    if not good.any():
        raise BaseLayerError("no overlap with the mission area (its CRS has no such points)")
    u0 = int(np.clip(math.floor(pu[good].min()) - 2, 0, src.width_px))
    v0 = int(np.clip(math.floor(pv[good].min()) - 2, 0, src.height_px))
    u1 = int(np.clip(math.ceil(pu[good].max()) + 2, 0, src.width_px))
    v1 = int(np.clip(math.ceil(pv[good].max()) + 2, 0, src.height_px))
    if u1 <= u0 or v1 <= v0:
        raise BaseLayerError(f"no overlap with the mission area ({_fmt_bounds(area)})")
    # the file's own pixel (m) at the window's centre: geometric mean of its two sides
    uc, vc = (u0 + u1) / 2, (v0 + v1) / 2
    qx, qy = frame.to_local(*_apply(src.affine, np.array([uc, uc + 1, uc]), np.array([vc, vc, vc + 1])))
    native_m = math.sqrt(math.hypot(qx[1] - qx[0], qy[1] - qy[0]) * math.hypot(qx[2] - qx[0], qy[2] - qy[0]))
    if not (math.isfinite(native_m) and native_m > 0):
        raise BaseLayerError("its pixel size in the mission's frame is not finite")
    width_m, height_m = ext[2] - ext[0], ext[3] - ext[1]
    pixel_m = max(native_m, max(width_m, height_m) / MAX_OUT_PX)
    out_w = int(min(MAX_OUT_PX, max(2, round(width_m / pixel_m))))
    out_h = int(min(MAX_OUT_PX, max(2, round(height_m / pixel_m))))
    factor = pixel_m / native_m

    img, su, sv, a0, b0 = src.load((u0, v0, u1, v1), factor)
    # a file much finer than the output is averaged down first (remap alone would alias); remap
    # also takes at most 32767 px a side.  The array's pixel is native_m / sqrt(su sv).
    shrink = max(factor * math.sqrt(su * sv), max(img.shape[:2]) / 32000.0)
    if shrink >= 1.5:
        h, w = img.shape[:2]
        nw, nh = max(1, math.ceil(w / shrink)), max(1, math.ceil(h / shrink))
        img = cv2.resize(img, (nw, nh), interpolation=cv2.INTER_AREA)
        ku, kv = nw / w, nh / h
        su, sv, a0, b0 = su * ku, sv * kv, a0 * ku, b0 * kv
    # CRS -> array edge coordinates: a = u * su - a0
    to_array = np.array([[su, 0.0, -a0], [0.0, sv, -b0]]) @ np.vstack([to_level0, [0.0, 0.0, 1.0]])
    map_x, map_y, valid = dense_map(frame, to_array, ext, out_w, out_h)
    out = cv2.remap(img, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=(0, 0, 0, 0))
    if valid is not None:  # pixels next to a point the CRS cannot hold
        out[~valid, 3] = 0
    if int(out[:, :, 3].max()) == 0:
        raise BaseLayerError(f"no data over the mission area ({_fmt_bounds(area)}): every pixel there is "
                             "nodata, transparent or outside the file")
    return out, ext, width_m / out_w


# ---------------------------------------------------------------------------------------- pixels

def _to_rgba(arr: np.ndarray, *, alpha_band: bool, nodata: float | None,
             colormap: np.ndarray | None, min_is_white: bool) -> np.ndarray:
    """(H, W, S) samples of any numeric type to RGBA uint8 (see the module docstring)."""
    h, w, s = arr.shape
    if colormap is not None and s == 1:
        cmap = np.asarray(colormap)
        if cmap.ndim != 2 or cmap.shape[0] != 3:
            raise BaseLayerError(f"a palette of shape {cmap.shape} (expected 3 x N)")
        lut = (cmap >> 8).astype(np.uint8) if cmap.dtype != np.uint8 else cmap
        idx = np.clip(arr[:, :, 0].astype(np.int64), 0, lut.shape[1] - 1)
        rgba = np.empty((h, w, 4), np.uint8)
        rgba[:, :, :3] = lut.T[idx]
        rgba[:, :, 3] = 255
        if nodata is not None:
            rgba[arr[:, :, 0] == nodata, 3] = 0
        return rgba
    colour_bands = 1 if s <= 2 else 3
    has_alpha = alpha_band and s in (2, 4)
    colour = arr[:, :, :colour_bands]
    valid = np.ones((h, w), bool)
    if nodata is not None:
        if math.isnan(nodata):
            hit = np.isnan(colour) if colour.dtype.kind == "f" else np.zeros(colour.shape, bool)
        else:
            hit = colour == nodata
        valid &= ~np.all(hit, axis=2)
    if colour.dtype.kind == "f":
        valid &= np.all(np.isfinite(colour), axis=2)
    if colour.dtype == np.bool_:
        c8 = colour.astype(np.uint8) * 255
    elif colour.dtype == np.uint8:
        c8 = colour
    else:
        vals = colour[valid]
        if vals.size == 0:
            raise BaseLayerError("every pixel over the mission area is nodata")
        step = max(1, vals.size // 2_000_000)
        lo, hi = (float(q) for q in np.percentile(vals[::step].astype(np.float64), [0.5, 99.5]))
        if not hi > lo:
            hi = lo + 1.0
        scaled = (colour.astype(np.float32) - np.float32(lo)) * np.float32(255.0 / (hi - lo))
        c8 = np.clip(np.nan_to_num(scaled, nan=0.0), 0, 255).astype(np.uint8)
    if min_is_white:
        c8 = 255 - c8
    rgba = np.empty((h, w, 4), np.uint8)
    rgba[:, :, :3] = c8 if colour_bands == 3 else c8[:, :, :1]
    if has_alpha:
        a = arr[:, :, s - 1]
        if a.dtype == np.uint8:
            rgba[:, :, 3] = a
        else:
            top = float(np.iinfo(a.dtype).max) if a.dtype.kind in "ui" else 1.0
            rgba[:, :, 3] = np.clip(a.astype(np.float64) * (255.0 / top), 0, 255).astype(np.uint8)
    else:
        rgba[:, :, 3] = 255
    rgba[~valid, 3] = 0
    return rgba


# ---------------------------------------------------------------------------------------- GeoTIFF

def _crs_name(crs: pyproj.CRS) -> str:
    code = crs.to_epsg()
    return f"EPSG:{code}" if code else crs.name


def _geotiff_crs(keys: dict[str, Any]) -> pyproj.CRS:
    def key(name: str) -> int | None:
        v = keys.get(name)
        return None if v is None else int(v)

    model = key("GTModelTypeGeoKey")
    if model == 3:
        raise BaseLayerError("a geocentric (ECEF) model is not supported: use a geographic or projected CRS")
    projected, geographic = key("ProjectedCSTypeGeoKey"), key("GeographicTypeGeoKey")
    code = projected if model == 1 else geographic if model == 2 else (projected or geographic)
    if code is None:
        raise BaseLayerError("its GeoKeys name no CRS (no ProjectedCSTypeGeoKey / GeographicTypeGeoKey)")
    if code == _USER_DEFINED:
        raise BaseLayerError("unsupported CRS: user-defined (GeoKey 32767); export it with an EPSG code "
                             "(e.g. EPSG:4326, EPSG:3857 or a UTM zone)")
    try:
        crs = pyproj.CRS.from_epsg(code)
    except CRSError as exc:
        raise BaseLayerError(f"unsupported CRS: EPSG:{code} is not a known EPSG code") from exc
    if not (crs.is_geographic or crs.is_projected):
        raise BaseLayerError(f"unsupported CRS: EPSG:{code} ({crs.name}) is neither geographic nor projected")
    return crs


def _tag(page: Any, code: int) -> Any:
    t = page.tags.get(code)
    return None if t is None else t.value


def _geotiff_affine(page: Any, keys: dict[str, Any]) -> np.ndarray:
    """Level-0 pixel edges -> CRS (2 x 3), from ModelTransformation or ModelPixelScale + ModelTiepoint."""
    transform = _tag(page, 34264)
    scale, tie = _tag(page, 33550), _tag(page, 33922)
    if transform is not None:
        m = np.asarray(transform, float)
        if m.size != 16:
            raise BaseLayerError(f"ModelTransformation has {m.size} values (expected 16)")
        m = m.reshape(4, 4)
        affine = np.array([[m[0, 0], m[0, 1], m[0, 3]], [m[1, 0], m[1, 1], m[1, 3]]])
    elif scale is not None and tie is not None:
        s, t = np.asarray(scale, float), np.asarray(tie, float)
        if s.size < 2 or t.size < 6:
            raise BaseLayerError("ModelPixelScale / ModelTiepoint too short")
        if s[0] <= 0 or s[1] <= 0:
            raise BaseLayerError(f"ModelPixelScale ({s[0]:g}, {s[1]:g}) must be positive")
        i, j, _, x, y, _ = t[:6]  # with a pixel scale, the first tiepoint places the grid (as GDAL)
        affine = np.array([[s[0], 0.0, x - i * s[0]], [0.0, -s[1], y + j * s[1]]])
    elif tie is not None:
        raise BaseLayerError("ground control points (tiepoints without a pixel scale) are not supported: "
                             "georeference it to a grid (e.g. gdalwarp) first")
    else:
        raise BaseLayerError("not georeferenced: neither ModelTransformation nor ModelPixelScale + ModelTiepoint")
    if not np.all(np.isfinite(affine)) or abs(np.linalg.det(affine[:, :2])) < 1e-300:
        raise BaseLayerError("its georeference is degenerate (zero or non-finite pixel size)")
    if int(keys.get("GTRasterTypeGeoKey", 1) or 1) == 2:  # PixelIsPoint: raster coordinates are centres
        affine[:, 2] -= 0.5 * (affine[:, 0] + affine[:, 1])
    return affine


def _as_yxs(arr: np.ndarray, axes: str) -> np.ndarray:
    """An array of tifffile's ``axes`` to (Y, X, S): the first of any other axis."""
    for ax in [a for a in axes if a not in "YXS"]:
        arr = np.take(arr, 0, axis=axes.index(ax))
        axes = axes.replace(ax, "")
    if "S" not in axes:
        arr, axes = arr[..., None], axes + "S"
    return np.transpose(arr, [axes.index(c) for c in "YXS"])


def read_geotiff(path: Path) -> _Source:
    """A GeoTIFF's georeference (decoding waits for ``load``)."""
    try:
        tif = tifffile.TiffFile(path)
    except Exception as exc:  # tifffile raises many kinds on a damaged file: all mean "unreadable"
        raise BaseLayerError(f"not a readable TIFF ({exc})") from exc
    try:
        page = tif.pages.first
        keys = page.geotiff_tags if getattr(page, "is_geotiff", False) else None
    except Exception as exc:
        tif.close()
        raise BaseLayerError(f"not a readable TIFF ({exc})") from exc
    if not keys:
        tif.close()
        raise BaseLayerError("a TIFF but not a GeoTIFF: no GeoKeyDirectory (place it as PNG with its corners)")
    try:
        crs = _geotiff_crs(keys)
        affine = _geotiff_affine(page, keys)
        series = tif.series[0]
        levels = list(series.levels) or [series]
    except BaseLayerError:
        tif.close()
        raise
    except Exception as exc:
        tif.close()
        raise BaseLayerError(f"not a readable TIFF ({exc})") from exc
    axes0 = levels[0].axes
    height, width = int(levels[0].shape[axes0.index("Y")]), int(levels[0].shape[axes0.index("X")])
    nodata_text = _tag(page, _GDAL_NODATA)
    nodata: float | None = None
    if nodata_text is not None:
        try:
            nodata = float(str(nodata_text).strip().strip("\x00"))
        except ValueError:
            nodata = None
    photometric = int(page.photometric)
    colormap = page.colormap if photometric == 3 else None
    alpha = any(int(e) in (1, 2) for e in (page.extrasamples or ()))
    desc = f"GeoTIFF {_crs_name(crs)}, {width}x{height} px, {page.dtype}"
    notes: list[str] = []

    def load(window: tuple[int, int, int, int], factor: float) -> tuple[np.ndarray, float, float, float, float]:
        # the coarsest level still at least as fine as the output (1 / factor of level 0)
        best, best_k = levels[0], 0
        for k, lvl in enumerate(levels[1:], start=1):
            s = int(lvl.shape[lvl.axes.index("X")]) / width
            if s >= 1.0 / factor and s < int(best.shape[best.axes.index("X")]) / width:
                best, best_k = lvl, k
        ax = best.axes
        lh, lw = int(best.shape[ax.index("Y")]), int(best.shape[ax.index("X")])
        nbytes = int(np.prod(best.shape)) * np.dtype(best.dtype).itemsize
        if nbytes > MAX_DECODED_BYTES:
            raise BaseLayerError(f"too large: {lw}x{lh} px decode to {nbytes / 1e6:.0f} MB (at most "
                                 f"{MAX_DECODED_BYTES / 1e6:.0f} MB); export it smaller or with overviews")
        try:
            arr = _as_yxs(best.asarray(), ax)
        except Exception as exc:  # a codec tifffile lacks, a truncated strip...
            raise BaseLayerError(f"its pixels do not decode ({exc})") from exc
        if best_k:
            notes.append(f"overview {best_k} of {len(levels) - 1} ({lw}x{lh} px) decoded")
        su, sv = lw / width, lh / height
        u0, v0, u1, v1 = window
        a0, b0 = int(math.floor(u0 * su)), int(math.floor(v0 * sv))
        a1, b1 = min(lw, int(math.ceil(u1 * su))), min(lh, int(math.ceil(v1 * sv)))
        crop = np.ascontiguousarray(arr[b0:max(b1, b0 + 1), a0:max(a1, a0 + 1)])
        rgba = _to_rgba(crop, alpha_band=alpha, nodata=nodata, colormap=colormap, min_is_white=photometric == 0)
        return rgba, su, sv, a0, b0

    return _Source(crs=crs, affine=affine, width_px=width, height_px=height, description=desc, load=load,
                   close=tif.close, notes=notes)


# ---------------------------------------------------------------------------------------- MBTiles

def _mercator_bounds(frame: LocalFrame, area: Bounds, meta_bounds: str | None) -> Bounds:
    """The area (and the metadata's lon/lat bounds, when given) in web mercator metres."""
    gx, gy = _rect_points(area, 9)
    lon, lat = frame.local_to_lonlat(gx, gy)
    w, s, e, n = float(lon.min()), float(lat.min()), float(lon.max()), float(lat.max())
    if meta_bounds:
        try:
            mw, ms, me, mn = (float(v) for v in meta_bounds.split(","))
            if mw < me and ms < mn:
                w, s, e, n = max(w, mw), max(s, ms), min(e, me), min(n, mn)
        except ValueError:
            logger.info("MBTiles metadata bounds %r unreadable: ignored", meta_bounds)
    lim = 85.05112878
    s, n = max(s, -lim), min(n, lim)
    if not (e > w and n > s):
        raise BaseLayerError("no overlap with the mission area: the metadata bounds lie elsewhere")
    to_m = pyproj.Transformer.from_crs("EPSG:4326", "EPSG:3857", always_xy=True)
    (x0, x1), (y0, y1) = to_m.transform([w, e], [s, n])
    return (float(x0), float(y0), float(x1), float(y1))


def read_mbtiles(path: Path, origin: Origin, area: Bounds) -> _Source:
    """The mosaic of the chosen zoom level over ``area`` (see the module docstring)."""
    try:
        con = sqlite3.connect(f"file:{path}?mode=ro&immutable=1", uri=True)
    except sqlite3.Error as exc:
        raise BaseLayerError(f"not a readable SQLite file ({exc})") from exc
    try:
        return _read_mbtiles(con, origin, area)
    except sqlite3.Error as exc:
        raise BaseLayerError(f"not a readable MBTiles file ({exc})") from exc
    finally:
        con.close()


def _read_mbtiles(con: sqlite3.Connection, origin: Origin, area: Bounds) -> _Source:
    try:
        meta = {str(k): str(v) for k, v in con.execute("SELECT name, value FROM metadata")}
    except sqlite3.OperationalError:
        meta = {}
    fmt = meta.get("format", "").lower()
    if fmt in ("pbf", "mvt"):
        raise BaseLayerError("vector tiles (pbf) are not supported: give raster tiles (PNG, JPEG or WebP)")
    try:
        zooms = con.execute("SELECT zoom_level, MIN(tile_column), MAX(tile_column), MIN(tile_row), MAX(tile_row) "
                            "FROM tiles GROUP BY zoom_level ORDER BY zoom_level DESC").fetchall()
    except sqlite3.OperationalError as exc:
        raise BaseLayerError(f"an SQLite file but not an MBTiles file: no tiles table ({exc})") from exc
    zooms = [z for z in zooms if isinstance(z[0], int) and 0 <= z[0] <= 30]
    if not zooms:
        raise BaseLayerError("an MBTiles file without tiles")
    xyz = meta.get("scheme", "tms").lower() == "xyz"
    mercator = pyproj.CRS.from_epsg(3857)
    frame = LocalFrame(mercator, origin)
    rx0, ry0, rx1, ry1 = _mercator_bounds(frame, area, meta.get("bounds"))

    def decode(blob: Any, where: str) -> np.ndarray:
        img = cv2.imdecode(np.frombuffer(bytes(blob or b""), np.uint8), cv2.IMREAD_UNCHANGED)
        if img is None or img.ndim not in (2, 3):
            raise BaseLayerError(f"tile {where} does not decode (PNG, JPEG or WebP expected)")
        if img.dtype != np.uint8:
            img = (img // 257).astype(np.uint8) if img.dtype == np.uint16 else img.astype(np.uint8)
        if img.ndim == 2:
            return cv2.cvtColor(img, cv2.COLOR_GRAY2RGBA)
        if img.shape[2] == 4:
            return cv2.cvtColor(img, cv2.COLOR_BGRA2RGBA)
        return cv2.cvtColor(img, cv2.COLOR_BGR2RGBA)

    first = con.execute("SELECT zoom_level, tile_column, tile_row, tile_data FROM tiles LIMIT 1").fetchone()
    tile_px = decode(first[3], f"{first[0]}/{first[1]}/{first[2]}").shape[1]

    # per zoom (finest first): the tile range over the region, within the tiles present
    chosen = None
    for z, cmin, cmax, rmin, rmax in zooms:
        n = 2 ** z
        span = 2 * WEB_MERCATOR_HALF_M / n
        ymin, ymax = (rmin, rmax) if xyz else (n - 1 - rmax, n - 1 - rmin)  # XYZ rows, from the north
        x0 = max(int(math.floor((rx0 + WEB_MERCATOR_HALF_M) / span)), cmin)
        x1 = min(int(math.ceil((rx1 + WEB_MERCATOR_HALF_M) / span)) - 1, cmax)
        y0 = max(int(math.floor((WEB_MERCATOR_HALF_M - ry1) / span)), ymin)
        y1 = min(int(math.ceil((WEB_MERCATOR_HALF_M - ry0) / span)) - 1, ymax)
        if x1 < x0 or y1 < y0:
            continue
        # the region's own pixels at this zoom (not whole tiles)
        wx = (min(rx1, -WEB_MERCATOR_HALF_M + (x1 + 1) * span) - max(rx0, -WEB_MERCATOR_HALF_M + x0 * span))
        wy = (min(ry1, WEB_MERCATOR_HALF_M - y0 * span) - max(ry0, WEB_MERCATOR_HALF_M - (y1 + 1) * span))
        chosen = (z, x0, x1, y0, y1, span)
        if max(wx, wy) / span * tile_px <= MAX_OUT_PX:
            break
    if chosen is None:
        raise BaseLayerError(f"no tiles over the mission area ({_fmt_bounds(area)})")
    z, x0, x1, y0, y1, span = chosen
    nx, ny = x1 - x0 + 1, y1 - y0 + 1
    if max(nx, ny) * tile_px > MAX_MOSAIC_PX:
        raise BaseLayerError(f"too large: its coarsest zoom over the mission area ({z}) needs {nx}x{ny} tiles "
                             f"of {tile_px} px (at most {MAX_MOSAIC_PX} px a side); add coarser zoom levels")
    n = 2 ** z
    rows = (y0, y1) if xyz else (n - 1 - y1, n - 1 - y0)
    mosaic = np.zeros((ny * tile_px, nx * tile_px, 4), np.uint8)
    count = 0
    for col, row, blob in con.execute("SELECT tile_column, tile_row, tile_data FROM tiles WHERE zoom_level=? AND "
                                      "tile_column BETWEEN ? AND ? AND tile_row BETWEEN ? AND ?",
                                      (z, x0, x1, rows[0], rows[1])):
        tile = decode(blob, f"{z}/{col}/{row}")
        if tile.shape[:2] != (tile_px, tile_px):
            raise BaseLayerError(f"tile {z}/{col}/{row} is {tile.shape[1]}x{tile.shape[0]} px, the others "
                                 f"{tile_px}x{tile_px}")
        ty = row if xyz else n - 1 - row
        mosaic[(ty - y0) * tile_px:(ty - y0 + 1) * tile_px, (col - x0) * tile_px:(col - x0 + 1) * tile_px] = tile
        count += 1
    if count == 0:
        raise BaseLayerError(f"no tiles over the mission area ({_fmt_bounds(area)})")
    px_m = span / tile_px
    affine = np.array([[px_m, 0.0, -WEB_MERCATOR_HALF_M + x0 * span], [0.0, -px_m, WEB_MERCATOR_HALF_M - y0 * span]])
    name = meta.get("name", "").strip()
    desc = f"MBTiles{' ' + name if name else ''}, zoom {z}, {count} tiles of {tile_px} px ({fmt or 'raster'})"

    def load(window: tuple[int, int, int, int], factor: float) -> tuple[np.ndarray, float, float, float, float]:
        u0, v0, u1, v1 = window
        return np.ascontiguousarray(mosaic[v0:v1, u0:u1]), 1.0, 1.0, u0, v0

    return _Source(crs=mercator, affine=affine, width_px=nx * tile_px, height_px=ny * tile_px,
                   description=desc, load=load)


# ---------------------------------------------------------------------------------------- the whole

def render_base_layer(path: Path, origin: Origin, area: Bounds) -> BaseLayer:
    """A GeoTIFF or MBTiles file at ``path`` as a base layer of the local frame of ``origin``,
    over ``area`` (local metres); raises BaseLayerError with the reason."""
    with path.open("rb") as f:
        head = f.read(16)
    if head.startswith(_TIFF_MAGIC):
        src = read_geotiff(path)
        try:
            img, bounds, pixel_m = warp(src, origin, area)
        finally:
            src.close()
    elif head.startswith(_SQLITE_MAGIC):
        src = read_mbtiles(path, origin, area)
        img, bounds, pixel_m = warp(src, origin, area)
    elif head.startswith(_PNG_JPEG_MAGIC):
        raise BaseLayerError("a PNG or JPEG image: the console places those itself (corners or a world file)")
    else:
        raise BaseLayerError("neither a GeoTIFF nor an MBTiles file")
    ok, png = cv2.imencode(".png", cv2.cvtColor(img, cv2.COLOR_RGBA2BGRA), [cv2.IMWRITE_PNG_COMPRESSION, 1])
    if not ok:  # pragma: no cover - encoding an 8-bit RGBA image does not fail
        raise BaseLayerError("the image could not be encoded")
    h, w = img.shape[:2]
    desc = "; ".join([src.description, *src.notes])
    layer = BaseLayer(png=png.tobytes(), bounds_m=bounds, width_px=w, height_px=h, pixel_m=pixel_m, description=desc)
    logger.info("base layer: %s -> %dx%d px, %.2f m/px, %s", desc, w, h, pixel_m, _fmt_bounds(bounds))
    return layer


__all__ = ["MAX_FILE_BYTES", "BaseLayer", "BaseLayerError", "Bounds", "LocalFrame", "Origin", "default_area",
           "mission_area", "read_geotiff", "read_mbtiles", "render_base_layer", "warp"]

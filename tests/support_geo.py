"""Georeferenced files the base-layer tests write themselves (GeoTIFF with tifffile, MBTiles with
sqlite3), and the independent arithmetic they are checked against: lon/lat <-> web mercator by the
spherical formulas, the slippy-map tile formulas, and pymap3d for the local frame (what
gcs_server.geo does to polygons)."""

from __future__ import annotations

import math
import sqlite3
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pymap3d
import tifffile

#: the mission origin of the tests (near the placeholder of the console's form), with a height
ORIGIN = (24.4672, 54.6031, 3.0)
MERC_R = 6378137.0


def geokeys(model: int, epsg: int, raster_type: int = 1, extra: Sequence[tuple[int, int]] = ()) -> list[int]:
    """A GeoKeyDirectory: GTModelType (1 projected, 2 geographic, 3 geocentric), GTRasterType
    (1 PixelIsArea, 2 PixelIsPoint) and the CRS key of the model (3072 projected, 2048 geographic)."""
    entries: list[tuple[int, int]] = [(1024, model), (1025, raster_type), *extra]
    if model == 1:
        entries.append((3072, epsg))
    elif model == 2:
        entries.append((2048, epsg))
    keys = [1, 1, 0, len(entries)]
    for k, v in sorted(entries):
        keys += [k, 0, 1, v]
    return keys


def write_geotiff(path: Path, img: np.ndarray, *, keys: list[int] | None,
                  scale: Sequence[float] | None = None, tie: Sequence[float] | None = None,
                  transform: Sequence[float] | None = None, nodata: str | None = None,
                  overviews: Sequence[np.ndarray] = (), **kw: Any) -> Path:
    """A GeoTIFF of ``img`` with the given tags (any left None is not written); ``overviews`` are
    written as reduced-resolution pages after it (as GDAL's internal overviews)."""
    tags: list[tuple[int, str, int, Any, bool]] = []
    if scale is not None:
        tags.append((33550, "d", 3, tuple(scale), True))
    if tie is not None:
        tags.append((33922, "d", len(tie), tuple(tie), True))
    if transform is not None:
        tags.append((34264, "d", 16, tuple(transform), True))
    if keys is not None:
        tags.append((34735, "H", len(keys), tuple(keys), True))
    if nodata is not None:
        tags.append((42113, "s", 0, nodata, True))
    with tifffile.TiffWriter(path) as w:
        w.write(img, extratags=tags, **kw)
        for ov in overviews:
            w.write(ov, subfiletype=1, **{k: v for k, v in kw.items() if k in ("photometric", "tile", "compression")})
    return path


def enu(lat: Any, lon: Any) -> tuple[np.ndarray, np.ndarray]:
    """Local metres (east, north) of ground points at the origin's height."""
    e, n, _ = pymap3d.geodetic2enu(lat, lon, ORIGIN[2], *ORIGIN)
    return np.asarray(e, float), np.asarray(n, float)


def enu_bounds(lat_of: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]],
               n: int = 401) -> tuple[float, float, float, float]:
    """(west, south, east, north) in local metres of the image whose pixel-edge fractions
    (s, t) in [0, 1]^2 are at the (lat, lon) ``lat_of(s, t)``: sampled densely over the whole."""
    s, t = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n))
    lat, lon = lat_of(s.ravel(), t.ravel())
    x, y = enu(lat, lon)
    return float(x.min()), float(y.min()), float(x.max()), float(y.max())


def merc_to_lonlat(x: Any, y: Any) -> tuple[np.ndarray, np.ndarray]:
    return np.degrees(np.asarray(x) / MERC_R), np.degrees(np.arctan(np.sinh(np.asarray(y) / MERC_R)))


def lonlat_to_merc(lon: Any, lat: Any) -> tuple[np.ndarray, np.ndarray]:
    lat_r = np.radians(np.asarray(lat, float))
    return np.radians(np.asarray(lon, float)) * MERC_R, MERC_R * np.log(np.tan(np.pi / 4 + lat_r / 2))


def tile_xy(lon: float, lat: float, z: int) -> tuple[float, float]:
    """Slippy-map (XYZ) fractional tile coordinates."""
    n = 2 ** z
    lat_r = math.radians(lat)
    return (lon + 180.0) / 360.0 * n, (1.0 - math.asinh(math.tan(lat_r)) / math.pi) / 2.0 * n


def tile_lonlat(x: Any, y: Any, z: int) -> tuple[np.ndarray, np.ndarray]:
    """(lon, lat) of fractional XYZ tile coordinates."""
    n = 2 ** z
    lon = np.asarray(x, float) / n * 360.0 - 180.0
    lat = np.degrees(np.arctan(np.sinh(np.pi * (1 - 2 * np.asarray(y, float) / n))))
    return lon, lat


def write_mbtiles(path: Path, zooms: Sequence[int], box: tuple[float, float, float, float],
                  marker: tuple[float, float], *, fmt: str = "png", tile_px: int = 256,
                  metadata: dict[str, str] | None = None) -> dict[int, tuple[int, int, int, int]]:
    """An MBTiles file (TMS rows) with the tiles covering ``box`` (west, south, east, north lon/lat)
    at each zoom: dark blue, with a white disc of 4 tile px radius at ``marker`` (lon, lat).
    Returns each zoom's XYZ tile range (x0, x1, y0, y1)."""
    con = sqlite3.connect(path)
    con.execute("CREATE TABLE metadata (name TEXT, value TEXT)")
    con.execute("CREATE TABLE tiles (zoom_level INTEGER, tile_column INTEGER, tile_row INTEGER, tile_data BLOB)")
    meta = {"name": "test tiles", "format": fmt, "bounds": ",".join(str(v) for v in box),
            "minzoom": str(min(zooms)), "maxzoom": str(max(zooms))}
    meta.update(metadata or {})
    con.executemany("INSERT INTO metadata VALUES (?, ?)", list(meta.items()))
    ranges = {}
    for z in zooms:
        (fx0, fy0), (fx1, fy1) = tile_xy(box[0], box[3], z), tile_xy(box[2], box[1], z)
        x0, x1, y0, y1 = int(fx0), int(fx1), int(fy0), int(fy1)
        ranges[z] = (x0, x1, y0, y1)
        mx, my = tile_xy(*marker, z)
        for x in range(x0, x1 + 1):
            for y in range(y0, y1 + 1):
                px = (np.arange(tile_px) + 0.5) / tile_px
                gx, gy = np.meshgrid(x + px, y + px)
                disc = np.hypot(gx - mx, gy - my) * tile_px <= 4.0
                tile = np.zeros((tile_px, tile_px, 3), np.uint8)
                tile[:, :] = (90, 30, 10)  # BGR: dark blue
                tile[disc] = 255
                ok, buf = cv2.imencode(".jpg" if fmt == "jpg" else f".{fmt}", tile)
                assert ok
                con.execute("INSERT INTO tiles VALUES (?, ?, ?, ?)", (z, x, 2 ** z - 1 - y, buf.tobytes()))
    con.commit()
    con.close()
    return ranges


def bright_centroid(png: bytes) -> tuple[float, float, int, int]:
    """(column, row) of the centroid of the white pixels of a PNG (pixel centres at +0.5), and its size."""
    img = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_UNCHANGED)
    assert img is not None and img.ndim == 3 and img.shape[2] == 4
    white = (img[:, :, :3].min(axis=2).astype(float) - 128).clip(0) * (img[:, :, 3] > 0)
    assert white.sum() > 0, "no white marker in the image"
    rows, cols = np.indices(white.shape)
    return (float((white * (cols + 0.5)).sum() / white.sum()), float((white * (rows + 0.5)).sum() / white.sum()),
            img.shape[1], img.shape[0])


def local_of_pixel(col: float, row: float, bounds: Sequence[float], width: int, height: int) -> tuple[float, float]:
    """Local metres of an image point (pixel units from its upper-left corner) placed by its bounds."""
    w, s, e, n = bounds
    return w + col / width * (e - w), n - row / height * (n - s)

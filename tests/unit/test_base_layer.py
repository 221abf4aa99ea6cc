"""GeoTIFF and MBTiles base layers (gcs_server.base_layer) from files written here, checked
against independent arithmetic (tests/support_geo.py: pymap3d for the local frame, the spherical
web-mercator and slippy-tile formulas, pyproj only where a projection has no short formula):
the corners, where a marker pixel lands, the decoded overview, the 16-bit stretch, nodata, and
every refusal with its reason."""

from __future__ import annotations

import math
import sqlite3
import time
from pathlib import Path

import cv2
import numpy as np
import pymap3d
import pyproj
import pytest
from support_geo import (
    ORIGIN,
    bright_centroid,
    enu,
    enu_bounds,
    geokeys,
    local_of_pixel,
    lonlat_to_merc,
    merc_to_lonlat,
    tile_lonlat,
    tile_xy,
    write_geotiff,
    write_mbtiles,
)

from gcs_server import base_layer as bl
from gcs_server.base_layer import BaseLayerError, LocalFrame, Origin, default_area, mission_area, render_base_layer

ORG = Origin(*ORIGIN)
#: a 5 km x 4.4 km lon/lat box around the origin
BOX = (54.58, 24.45, 54.63, 24.49)


def _marked(h: int, w: int, col: int, row: int, bands: int = 3, dtype: type = np.uint8) -> np.ndarray:
    img = np.full((h, w, bands), 40, dtype)
    img[row - 1:row + 2, col - 1:col + 2] = np.iinfo(dtype).max
    return img


def _within(got: tuple[float, ...], want: tuple[float, ...], tol: float) -> bool:
    return all(abs(a - b) <= tol for a, b in zip(got, want, strict=True))


def test_epsg4326_rgb_corners_and_marker(tmp_path: Path) -> None:
    w, s, e, n = BOX
    h_px, w_px, col, row = 440, 500, 301, 101
    path = write_geotiff(tmp_path / "ll.tif", _marked(h_px, w_px, col, row), keys=geokeys(2, 4326),
                         scale=((e - w) / w_px, (n - s) / h_px, 0), tie=(0, 0, 0, w, n, 0), photometric="rgb")
    layer = render_base_layer(path, ORG, default_area())
    want = enu_bounds(lambda a, b: (n - b * (n - s), w + a * (e - w)))
    assert _within(layer.bounds_m, want, 0.05), (layer.bounds_m, want)
    # the marker pixel's centre (edge coordinates col + 0.5, row + 0.5) lands where it should
    mx, my = enu(n - (row + 0.5) / h_px * (n - s), w + (col + 0.5) / w_px * (e - w))
    c, r, ow, oh = bright_centroid(layer.png)
    assert (ow, oh) == (layer.width_px, layer.height_px)
    gx, gy = local_of_pixel(c, r, layer.bounds_m, ow, oh)
    err = math.hypot(gx - float(mx), gy - float(my))
    print(f"EPSG:4326 marker off by {err:.2f} m ({layer.pixel_m:.2f} m pixels)")
    assert err < 0.5 * layer.pixel_m
    # never finer than the file's own pixel (10 m by 10 m here, the geometric mean of its sides)
    native = math.sqrt((want[2] - want[0]) / w_px * (want[3] - want[1]) / h_px)
    assert layer.pixel_m == pytest.approx(native, rel=0.01)
    assert "EPSG:4326" in layer.description


def test_utm_rotated_pixel_is_point_and_lzw(tmp_path: Path) -> None:
    """A UTM 40N grid turned 20 deg (ModelTransformation), PixelIsPoint, LZW (imagecodecs)."""
    utm = pyproj.Transformer.from_crs("EPSG:4326", "EPSG:32640", always_xy=True)
    to_ll = pyproj.Transformer.from_crs("EPSG:32640", "EPSG:4326", always_xy=True)
    x0, y0 = utm.transform(ORIGIN[1], ORIGIN[0])
    px_m, th = 4.0, math.radians(20)
    h_px, w_px, col, row = 600, 800, 550, 420
    # raster (i, j) of a pixel centre -> easting, northing (PixelIsPoint: the tiepoint is a centre)
    a, b, d, e_ = px_m * math.cos(th), px_m * math.sin(th), px_m * math.sin(th), -px_m * math.cos(th)
    c, f = x0 - 1500.0, y0 + 1000.0
    m = (a, b, 0, c, d, e_, 0, f, 0, 0, 0, 0, 0, 0, 0, 1)
    path = write_geotiff(tmp_path / "utm.tif", _marked(h_px, w_px, col, row), keys=geokeys(1, 32640, raster_type=2),
                         transform=m, photometric="rgb", compression="lzw")
    layer = render_base_layer(path, ORG, default_area())

    def lat_lon(s: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        i, j = s * w_px - 0.5, t * h_px - 0.5  # pixel edges, as centre coordinates
        lon, lat = to_ll.transform(a * i + b * j + c, d * i + e_ * j + f)
        return np.asarray(lat), np.asarray(lon)

    want = enu_bounds(lat_lon)
    assert _within(layer.bounds_m, want, 0.05), (layer.bounds_m, want)
    lon, lat = to_ll.transform(a * col + b * row + c, d * col + e_ * row + f)  # the marker's centre
    mx, my = enu(lat, lon)
    cc, rr, ow, oh = bright_centroid(layer.png)
    gx, gy = local_of_pixel(cc, rr, layer.bounds_m, ow, oh)
    err = math.hypot(gx - float(mx), gy - float(my))
    print(f"UTM 40N rotated 20 deg: marker off by {err:.2f} m ({layer.pixel_m:.2f} m pixels)")
    assert err < 0.5 * layer.pixel_m
    # outside the turned grid the image is transparent (its corners), inside opaque
    img = cv2.imdecode(np.frombuffer(layer.png, np.uint8), cv2.IMREAD_UNCHANGED)
    assert img[0, 0, 3] == 0 and img[oh // 2, ow // 2, 3] == 255


def test_web_mercator_16_bit_stretch_and_nodata(tmp_path: Path) -> None:
    (x0, x1), (y0, y1) = lonlat_to_merc([BOX[0], BOX[2]], [BOX[1], BOX[3]])
    h_px, w_px = 200, 300
    ramp = np.tile(np.linspace(1000, 5000, w_px), (h_px, 1)).astype(np.uint16)
    ramp[:20, :20] = 0  # nodata
    path = write_geotiff(tmp_path / "merc16.tif", ramp, keys=geokeys(1, 3857), nodata="0",
                         scale=((x1 - x0) / w_px, (y1 - y0) / h_px, 0), tie=(0, 0, 0, x0, y1, 0))
    layer = render_base_layer(path, ORG, default_area())
    want = enu_bounds(lambda a, b: tuple(reversed(merc_to_lonlat(x0 + a * (x1 - x0), y1 - b * (y1 - y0)))))
    assert _within(layer.bounds_m, want, 0.05), (layer.bounds_m, want)
    img = cv2.imdecode(np.frombuffer(layer.png, np.uint8), cv2.IMREAD_UNCHANGED)
    mid = img[img.shape[0] // 2, :, 0].astype(int)
    opaque = img[img.shape[0] // 2, :, 3] == 255
    grey = mid[opaque]
    assert grey[:3].max() <= 3 and grey[-3:].min() >= 252, (grey[:3], grey[-3:])  # stretched to the full 8 bits
    assert np.all(np.diff(grey) >= -1)  # and still a ramp west to east
    assert img[2, 2, 3] == 0 and img[img.shape[0] - 3, 2, 3] == 255  # nodata transparent (north-west corner)


def test_the_coarsest_overview_still_as_fine_as_the_output_is_decoded(tmp_path: Path,
                                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    w, s, e, n = BOX
    levels = [np.zeros((1024, 1024, 3), np.uint8) for _ in range(3)]
    levels[1] = np.zeros((512, 512, 3), np.uint8)
    levels[2] = np.zeros((256, 256, 3), np.uint8)
    for lvl, ch in zip(levels, (2, 0, 1), strict=True):  # level 0 blue, 1 red, 2 green
        lvl[:, :, ch] = 200
    path = write_geotiff(tmp_path / "cog.tif", levels[0], keys=geokeys(2, 4326), photometric="rgb",
                         scale=((e - w) / 1024, (n - s) / 1024, 0), tie=(0, 0, 0, w, n, 0), overviews=levels[1:],
                         tile=(128, 128))

    def colour(layer: bl.BaseLayer) -> int:
        img = cv2.imdecode(np.frombuffer(layer.png, np.uint8), cv2.IMREAD_UNCHANGED)
        rgb = img[img.shape[0] // 2, img.shape[1] // 2, [2, 1, 0]]
        return int(np.argmax(rgb))

    full = render_base_layer(path, ORG, default_area())
    assert colour(full) == 2 and "overview" not in full.description  # level 0 (blue) at its own pixel
    # a third of the file's pixels: level 1 (half) is fine enough, level 2 (a quarter) is not
    monkeypatch.setattr(bl, "MAX_OUT_PX", 340)
    small = render_base_layer(path, ORG, default_area())
    assert max(small.width_px, small.height_px) == 340
    assert colour(small) == 0 and "overview 1 of 2" in small.description, small.description


def test_a_large_raster_is_averaged_down_to_4096_px(tmp_path: Path) -> None:
    """6000 x 4000 px of 1.7 m (10 km x 4.4 km): shown at 4096 px on its long side, the marker in place."""
    w, s, e, n = 54.555, 24.45, 54.655, 24.49
    h_px, w_px, col, row = 4000, 6000, 4321, 1234
    img = np.full((h_px, w_px), 40, np.uint8)
    img[row - 4:row + 5, col - 4:col + 5] = 255
    path = write_geotiff(tmp_path / "big.tif", img, keys=geokeys(2, 4326), photometric="minisblack",
                         scale=((e - w) / w_px, (n - s) / h_px, 0), tie=(0, 0, 0, w, n, 0))
    t0 = time.perf_counter()
    layer = render_base_layer(path, ORG, default_area())
    took = time.perf_counter() - t0
    want = enu_bounds(lambda a, b: (n - b * (n - s), w + a * (e - w)))
    assert _within(layer.bounds_m, want, 0.05), (layer.bounds_m, want)
    assert layer.width_px == bl.MAX_OUT_PX and layer.height_px < bl.MAX_OUT_PX
    assert layer.pixel_m == pytest.approx((want[2] - want[0]) / bl.MAX_OUT_PX, rel=1e-6)
    mx, my = enu(n - (row + 0.5) / h_px * (n - s), w + (col + 0.5) / w_px * (e - w))
    c, r, ow, oh = bright_centroid(layer.png)
    err = math.hypot(*(np.subtract(local_of_pixel(c, r, layer.bounds_m, ow, oh), (float(mx), float(my)))))
    print(f"6000x4000 px GeoTIFF -> {ow}x{oh} px at {layer.pixel_m:.2f} m in {took:.2f} s "
          f"({len(layer.png) / 1e6:.1f} MB PNG); marker off by {err:.2f} m")
    assert err < 0.5 * layer.pixel_m


def test_the_mission_area_bounds_what_is_shown(tmp_path: Path) -> None:
    w, s, e, n = BOX
    path = write_geotiff(tmp_path / "ll.tif", _marked(440, 500, 250, 220), keys=geokeys(2, 4326), photometric="rgb",
                         scale=((e - w) / 500, (n - s) / 440, 0), tie=(0, 0, 0, w, n, 0))
    mission = {"polygon": [[-200, -100], [300, -100], [300, 200]], "uav": {"x": 0, "y": 0, "z": 8}}
    area = mission_area(mission)
    assert area == (-200 - bl.AREA_PAD_M, -100 - bl.AREA_PAD_M, 300 + bl.AREA_PAD_M, 200 + bl.AREA_PAD_M)
    layer = render_base_layer(path, ORG, area)
    full = enu_bounds(lambda a, b: (n - b * (n - s), w + a * (e - w)))
    want = (max(full[0], area[0]), max(full[1], area[1]), min(full[2], area[2]), min(full[3], area[3]))
    assert _within(layer.bounds_m, want, 0.05), (layer.bounds_m, want)
    assert layer.bounds_m[0] > full[0] + 100 and layer.bounds_m[3] < full[3] - 100  # really clipped


def test_palette_grey_alpha_and_float(tmp_path: Path) -> None:
    w, s, e, n = BOX
    georef = {"keys": geokeys(2, 4326), "scale": ((e - w) / 40, (n - s) / 30, 0), "tie": (0, 0, 0, w, n, 0)}
    idx = np.zeros((30, 40), np.uint8)
    idx[:, 20:] = 1
    cmap = np.zeros((3, 256), np.uint16)
    cmap[:, 1] = (65535, 32896, 0)  # index 1: orange
    pal = render_base_layer(write_geotiff(tmp_path / "pal.tif", idx, photometric="palette", colormap=cmap, **georef),
                            ORG, default_area())
    img = cv2.imdecode(np.frombuffer(pal.png, np.uint8), cv2.IMREAD_UNCHANGED)
    assert tuple(img[img.shape[0] // 2, -3, :]) == (0, 128, 255, 255)  # BGRA orange in the east
    assert tuple(img[img.shape[0] // 2, 2, :3]) == (0, 0, 0)
    ga = np.zeros((30, 40, 2), np.uint8)
    ga[:, :, 0] = 180
    ga[:, :, 1] = 255
    ga[:, :20, 1] = 0  # the western half transparent
    grey = render_base_layer(write_geotiff(tmp_path / "ga.tif", ga, photometric="minisblack", extrasamples=[2],
                                           **georef), ORG, default_area())
    img = cv2.imdecode(np.frombuffer(grey.png, np.uint8), cv2.IMREAD_UNCHANGED)
    assert img[img.shape[0] // 2, 2, 3] == 0 and tuple(img[img.shape[0] // 2, -3]) == (180, 180, 180, 255)
    dem = np.tile(np.linspace(-5.0, 40.0, 40, dtype=np.float32), (30, 1))
    dem[:5, :5] = np.nan
    flt = render_base_layer(write_geotiff(tmp_path / "dem.tif", dem, **georef), ORG, default_area())
    img = cv2.imdecode(np.frombuffer(flt.png, np.uint8), cv2.IMREAD_UNCHANGED)
    mid = img.shape[0] // 2
    row = img[mid, :, 0][img[mid, :, 3] == 255].astype(int)
    assert row.min() < 10 and row.max() > 245 and np.all(np.diff(row) >= 0)  # -5..40 stretched to 0..255
    assert img[1, 1, 3] == 0  # NaN transparent


# ---------------------------------------------------------------------------------------- MBTiles

def _mbtiles_bounds(z: int, rng: tuple[int, int, int, int]) -> tuple[float, float, float, float]:
    x0, x1, y0, y1 = rng
    return enu_bounds(lambda a, b: tuple(reversed(tile_lonlat(x0 + a * (x1 + 1 - x0), y0 + b * (y1 + 1 - y0), z))))


@pytest.mark.parametrize("fmt", ["png", "jpg", "webp"])
def test_mbtiles_zoom_choice_corners_and_marker(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, fmt: str) -> None:
    marker = (54.6102, 24.4741)
    zooms = (12, 13, 14, 15, 16)
    ranges = write_mbtiles(tmp_path / "t.mbtiles", zooms, BOX, marker, fmt=fmt)

    def finest_within(budget: int) -> int:
        return max(z for z in zooms if max(ranges[z][1] - ranges[z][0] + 1, ranges[z][3] - ranges[z][2] + 1) * 256
                   <= budget)

    for budget in (4096, 1024):
        monkeypatch.setattr(bl, "MAX_OUT_PX", budget)
        layer = render_base_layer(tmp_path / "t.mbtiles", ORG, default_area())
        z = finest_within(budget)
        assert f"zoom {z}," in layer.description, (budget, z, layer.description)
        want = _mbtiles_bounds(z, ranges[z])
        assert _within(layer.bounds_m, want, 0.05), (z, layer.bounds_m, want)
        mx, my = enu(marker[1], marker[0])
        c, r, ow, oh = bright_centroid(layer.png)
        gx, gy = local_of_pixel(c, r, layer.bounds_m, ow, oh)
        err = math.hypot(gx - float(mx), gy - float(my))
        tile_m = 2 * math.pi * 6378137 / 2 ** z / 256 * math.cos(math.radians(ORIGIN[0]))
        print(f"MBTiles {fmt} zoom {z}: marker off by {err:.2f} m ({layer.pixel_m:.2f} m pixels, "
              f"tiles {tile_m:.2f} m/px)")
        assert err < max(layer.pixel_m, tile_m)


def test_mbtiles_xyz_scheme_and_the_mission_area(tmp_path: Path) -> None:
    marker = (54.6102, 24.4741)
    path = tmp_path / "xyz.mbtiles"
    ranges = write_mbtiles(path, (15,), BOX, marker, metadata={"scheme": "xyz"})
    con = sqlite3.connect(path)  # the rows written as TMS: flip them to XYZ as the metadata says
    con.execute("UPDATE tiles SET tile_row = (1 << zoom_level) - 1 - tile_row")
    con.commit()
    con.close()
    area = mission_area({"polygon": [[300, 300], [900, 300], [900, 800]], "uav": {"x": 600, "y": 200, "z": 8}})
    layer = render_base_layer(path, ORG, area)
    full = _mbtiles_bounds(15, ranges[15])
    want = (max(full[0], area[0]), max(full[1], area[1]), min(full[2], area[2]), min(full[3], area[3]))
    assert _within(layer.bounds_m, want, 0.05), (layer.bounds_m, want)
    mx, my = enu(marker[1], marker[0])
    c, r, ow, oh = bright_centroid(layer.png)
    gx, gy = local_of_pixel(c, r, layer.bounds_m, ow, oh)
    assert math.hypot(gx - float(mx), gy - float(my)) < 5.0


# ---------------------------------------------------------------------------------------- refusals

def _refused(path: Path, *words: str, area: tuple[float, float, float, float] | None = None) -> str:
    with pytest.raises(BaseLayerError) as info:
        render_base_layer(path, ORG, area or default_area())
    reason = info.value.reason
    assert all(w in reason for w in words), reason
    return reason


def test_geotiff_refusals_name_the_reason(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    w, s, e, n = BOX
    img = _marked(30, 40, 10, 10)
    georef = {"scale": ((e - w) / 40, (n - s) / 30, 0), "tie": (0, 0, 0, w, n, 0), "photometric": "rgb"}
    _refused(write_geotiff(tmp_path / "plain.tif", img, keys=None, photometric="rgb"), "not a GeoTIFF")
    _refused(write_geotiff(tmp_path / "user.tif", img, keys=geokeys(1, 32767), **georef), "user-defined")
    _refused(write_geotiff(tmp_path / "unknown.tif", img, keys=geokeys(1, 31), **georef), "EPSG:31", "unsupported CRS")
    _refused(write_geotiff(tmp_path / "ecef.tif", img, keys=geokeys(3, 4978), **georef), "geocentric")
    _refused(write_geotiff(tmp_path / "nocrs.tif", img, keys=[1, 1, 0, 1, 1025, 0, 1, 1], **georef), "no CRS")
    _refused(write_geotiff(tmp_path / "gcp.tif", img, keys=geokeys(2, 4326), photometric="rgb",
                           tie=(0, 0, 0, w, n, 0, 40, 30, 0, e, s, 0)), "ground control points")
    _refused(write_geotiff(tmp_path / "nogeo.tif", img, keys=geokeys(2, 4326), photometric="rgb"), "not georeferenced")
    _refused(write_geotiff(tmp_path / "zero.tif", img, keys=geokeys(2, 4326), photometric="rgb",
                           scale=(0, 0.001, 0), tie=(0, 0, 0, w, n, 0)), "must be positive")
    far = write_geotiff(tmp_path / "far.tif", img, keys=geokeys(2, 4326), photometric="rgb",
                        scale=(0.001, 0.001, 0), tie=(0, 0, 0, 10.0, 50.0, 0))
    _refused(far, "no overlap with the mission area")
    ok = write_geotiff(tmp_path / "ok.tif", img, keys=geokeys(2, 4326), **georef)
    _refused(ok, "no overlap", area=(20_000.0, 20_000.0, 21_000.0, 21_000.0))
    nod = write_geotiff(tmp_path / "allnodata.tif", np.zeros((30, 40), np.uint16), keys=geokeys(2, 4326),
                        nodata="0", scale=georef["scale"], tie=georef["tie"])
    _refused(nod, "nodata")
    monkeypatch.setattr(bl, "MAX_DECODED_BYTES", 1000)
    _refused(write_geotiff(tmp_path / "big.tif", img, keys=geokeys(2, 4326), **georef), "too large", "MB")
    monkeypatch.undo()
    raw = ok.read_bytes()
    cut = tmp_path / "cut.tif"
    cut.write_bytes(raw[: len(raw) // 3])
    _refused(cut, "do not decode")
    junk = tmp_path / "junk.tif"
    junk.write_bytes(b"II*\x00" + bytes(range(256)) * 4)
    _refused(junk, "TIFF")
    other = tmp_path / "x.bin"
    other.write_bytes(b"just some text")
    _refused(other, "neither a GeoTIFF nor an MBTiles")
    png = tmp_path / "x.png"
    png.write_bytes(cv2.imencode(".png", img)[1].tobytes())
    _refused(png, "PNG or JPEG", "console")


def test_mbtiles_refusals_name_the_reason(tmp_path: Path) -> None:
    def db(name: str, sql: str, rows: tuple[tuple[object, ...], ...] = ()) -> Path:
        p = tmp_path / name
        con = sqlite3.connect(p)
        con.executescript(sql)
        for r in rows:
            con.execute(f"INSERT INTO tiles VALUES ({', '.join('?' * len(r))})", r)
        con.commit()
        con.close()
        return p

    _refused(db("notiles.mbtiles", "CREATE TABLE other (a INT);"), "not an MBTiles file", "no tiles table")
    schema = "CREATE TABLE tiles (zoom_level INT, tile_column INT, tile_row INT, tile_data BLOB);"
    _refused(db("empty.mbtiles", schema), "without tiles")
    _refused(db("vector.mbtiles", schema + "CREATE TABLE metadata (name TEXT, value TEXT);"
                "INSERT INTO metadata VALUES ('format', 'pbf');", ((14, 0, 0, b"\x1a\x00"),)), "vector tiles")
    x, y = (int(v) for v in tile_xy(54.6031, 24.4672, 14))
    _refused(db("bad.mbtiles", schema, ((14, x, 2 ** 14 - 1 - y, b"not an image"),)), f"tile 14/{x}/", "decode")
    far = tmp_path / "far.mbtiles"
    write_mbtiles(far, (14,), (10.0, 50.0, 10.02, 50.02), (10.01, 50.01))
    _refused(far, "no overlap")
    garbage = tmp_path / "garbage.mbtiles"
    garbage.write_bytes(b"SQLite format 3\x00" + b"\x00" * 200)
    _refused(garbage, "MBTiles")


# ---------------------------------------------------------------------------------------- accuracy

def test_the_interpolated_map_is_within_a_hundredth_of_a_pixel_of_the_exact_chain() -> None:
    """dense_map (the exact chain at ~MAP_NODES^2 nodes, bilinear between) against the exact
    chain at 20000 random output pixels of a 4096 px, 40 km wide UTM image."""
    crs = pyproj.CRS.from_epsg(32640)
    frame = LocalFrame(crs, ORG)
    e0, n0 = pyproj.Transformer.from_crs("EPSG:4326", crs, always_xy=True).transform(ORIGIN[1], ORIGIN[0])
    px_m = 10.0
    to_array = np.array([[1 / px_m, 0.0, -(e0 - 20_000) / px_m], [0.0, -1 / px_m, (n0 + 20_000) / px_m]])
    ext = (-20_000.0, -20_000.0, 20_000.0, 20_000.0)
    out = 4096
    map_x, map_y, valid = bl.dense_map(frame, to_array, ext, out, out)
    assert valid is None and map_x.shape == (out, out)
    rng = np.random.default_rng(1)
    cols, rows = rng.integers(0, out, 20_000), rng.integers(0, out, 20_000)
    res = 40_000.0 / out
    cx, cy = frame.from_local(ext[0] + (cols + 0.5) * res, ext[3] - (rows + 0.5) * res)
    ex = to_array[0, 0] * cx + to_array[0, 2] - 0.5
    ey = to_array[1, 1] * cy + to_array[1, 2] - 0.5
    err = float(np.max(np.hypot(map_x[rows, cols] - ex, map_y[rows, cols] - ey)))
    print(f"interpolated remap map vs the exact chain: {err:.5f} px at most")
    assert err < 0.01


def test_the_local_frame_round_trips_and_matches_the_polygon_import() -> None:
    from gcs_server.geo import polygon_to_local

    frame = LocalFrame(pyproj.CRS.from_epsg(4326), ORG)
    x = np.array([0.0, 1000.0, -7000.0, 24_000.0])
    y = np.array([0.0, -3000.0, 5000.0, 24_000.0])
    lon, lat = frame.from_local(x, y)
    bx, by = frame.to_local(lon, lat)
    assert np.max(np.hypot(bx - x, by - y)) < 0.005
    ring = polygon_to_local([[float(a), float(b)] for a, b in zip(lon, lat, strict=True)], *ORIGIN)
    assert np.max(np.abs(np.array(ring) - np.column_stack([bx, by]))) < 1e-6


def _box_error(epsg: int, cx_m: float, size_m: float = 10_000.0) -> float:
    """The largest offset (m) of a north-up size_m square of the CRS centred at local (cx_m, 0),
    placed linearly by its corners' bounding box, from where each of its points really is
    (pyproj and pymap3d directly, at 24.5 N, 54.6 E)."""
    lat0, lon0, h0 = 24.5, 54.6, 0.0
    to_crs = pyproj.Transformer.from_crs("EPSG:4326", f"EPSG:{epsg}", always_xy=True)
    to_ll = pyproj.Transformer.from_crs(f"EPSG:{epsg}", "EPSG:4326", always_xy=True)
    lat_c, lon_c, _ = pymap3d.enu2geodetic(cx_m, 0.0, 0.0, lat0, lon0, h0)
    X0, Y0 = to_crs.transform(lon_c, lat_c)
    lat_1, lon_1, _ = pymap3d.enu2geodetic(cx_m + 1.0, 1.0, 0.0, lat0, lon0, h0)
    X1, Y1 = to_crs.transform(lon_1, lat_1)
    hx, hy = size_m / 2 * (X1 - X0), size_m / 2 * (Y1 - Y0)
    s, t = np.meshgrid(np.linspace(0, 1, 101), np.linspace(0, 1, 101))
    lon, lat = to_ll.transform(X0 - hx + s * 2 * hx, Y0 + hy - t * 2 * hy)
    x, y, _ = pymap3d.geodetic2enu(lat, lon, h0, lat0, lon0, h0)
    corners = [(0, 0), (0, -1), (-1, 0), (-1, -1)]
    cxs, cys = [x[i, j] for i, j in corners], [y[i, j] for i, j in corners]
    w, e, so, n = min(cxs), max(cxs), min(cys), max(cys)
    return float(np.max(np.hypot(x - (w + s * (e - w)), y - (n - t * (n - so)))))


def test_the_placement_error_a_corner_box_would_have_is_what_the_docstring_says() -> None:
    measured = (_box_error(4326, 0.0), _box_error(4326, 10_000.0), _box_error(32640, 0.0))
    print("bounding-box placement of a 10 km square instead of the warp: "
          + ", ".join(f"{m:.2f} m" for m in measured) + " (EPSG:4326 at the origin, 10 km east; UTM 40N)")
    assert measured == pytest.approx(bl.BOX_PLACEMENT_ERROR_M, rel=0.03)
    assert _box_error(3857, 0.0) == pytest.approx(bl.BOX_PLACEMENT_ERROR_M[0], rel=0.03)

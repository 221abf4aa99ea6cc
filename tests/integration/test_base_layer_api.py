"""``POST /api/base-layer`` through FastAPI's test client: the token, the PNG and its corners in
the headers (checked against tests/support_geo.py's independent arithmetic), the saved mission's
area, and the refusals: 422 naming ``file`` (or the query field) with the reason, nothing kept."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import cv2
import numpy as np
import pytest
import tifffile
from fastapi.testclient import TestClient
from support_geo import ORIGIN, enu_bounds, geokeys, tile_lonlat, write_geotiff, write_mbtiles

from gcs_server.api import base_layer as route
from gcs_server.app import create_app
from gcs_server.settings import Settings

CASES = Path(__file__).resolve().parents[2] / "auslun_core" / "cases"
BOX = (54.58, 24.45, 54.63, 24.49)
QUERY = {"origin_lat": ORIGIN[0], "origin_lon": ORIGIN[1], "origin_alt": ORIGIN[2]}


@pytest.fixture
def client(tmp_path: Path):
    app = create_app(Settings(data_dir=tmp_path / "var", speed=50.0, port=8000, viser_port=0))
    with TestClient(app) as c:
        yield c


def _auth(c: TestClient) -> dict[str, str]:
    return {"Authorization": f"Bearer {c.app.state.token}"}


def _geotiff(tmp_path: Path) -> bytes:
    w, s, e, n = BOX
    img = np.zeros((440, 500, 3), np.uint8)
    img[:, :, 1] = 160
    return write_geotiff(tmp_path / "ll.tif", img, keys=geokeys(2, 4326), photometric="rgb",
                         scale=((e - w) / 500, (n - s) / 440, 0), tie=(0, 0, 0, w, n, 0)).read_bytes()


def _bounds(r) -> tuple[float, ...]:
    return tuple(float(v) for v in r.headers["X-Bounds-M"].split(","))


def _leftovers() -> list[str]:
    return sorted(p.name for p in Path(tempfile.gettempdir()).glob("auslun-base-layer-*"))


def test_a_geotiff_comes_back_as_a_png_with_its_corners(client: TestClient, tmp_path: Path) -> None:
    raw = _geotiff(tmp_path)
    files = {"file": ("ll.tif", raw, "image/tiff")}
    assert client.post("/api/base-layer", params=QUERY, files=files).status_code == 401
    before = _leftovers()
    r = client.post("/api/base-layer", params=QUERY, files=files, headers=_auth(client))
    assert r.status_code == 200, r.text
    assert r.headers["content-type"] == "image/png" and "EPSG:4326" in r.headers["X-Base-Layer"]
    w, s, e, n = BOX
    want = enu_bounds(lambda a, b: (n - b * (n - s), w + a * (e - w)))
    got = _bounds(r)
    assert all(abs(a - b) < 0.05 for a, b in zip(got, want, strict=True)), (got, want)
    img = cv2.imdecode(np.frombuffer(r.content, np.uint8), cv2.IMREAD_UNCHANGED)
    assert img.shape[2] == 4 and tuple(img[img.shape[0] // 2, img.shape[1] // 2]) == (0, 160, 0, 255)
    assert float(r.headers["X-Pixel-M"]) == pytest.approx((got[2] - got[0]) / img.shape[1], rel=1e-3)
    assert _leftovers() == before  # the upload was not kept

    # a saved mission's area bounds what is shown
    mission = json.loads((CASES / "corridor.json").read_text())
    mid = client.post("/api/missions", json={"mission": mission}, headers=_auth(client)).json()["id"]
    r = client.post("/api/base-layer", params={**QUERY, "mission_id": mid}, files=files, headers=_auth(client))
    assert r.status_code == 200, r.text
    xs = [p[0] for p in mission["polygon"]] + [mission["uav"]["x"]]
    ys = [p[1] for p in mission["polygon"]] + [mission["uav"]["y"]]
    area = (min(xs) - 2000, min(ys) - 2000, max(xs) + 2000, max(ys) + 2000)
    clipped = (max(want[0], area[0]), max(want[1], area[1]), min(want[2], area[2]), min(want[3], area[3]))
    assert all(abs(a - b) < 0.05 for a, b in zip(_bounds(r), clipped, strict=True)), (_bounds(r), clipped)
    r = client.post("/api/base-layer", params={**QUERY, "mission_id": "nope"}, files=files, headers=_auth(client))
    assert r.status_code == 404


def test_an_mbtiles_file_comes_back_with_its_corners(client: TestClient, tmp_path: Path) -> None:
    path = tmp_path / "t.mbtiles"
    ranges = write_mbtiles(path, (13, 14), BOX, (54.61, 24.47))
    r = client.post("/api/base-layer", params=QUERY, files={"file": ("t.mbtiles", path.read_bytes())},
                    headers=_auth(client))
    assert r.status_code == 200, r.text
    assert "zoom 14" in r.headers["X-Base-Layer"] and "test tiles" in r.headers["X-Base-Layer"]
    x0, x1, y0, y1 = ranges[14]
    want = enu_bounds(lambda a, b: tuple(reversed(tile_lonlat(x0 + a * (x1 + 1 - x0), y0 + b * (y1 + 1 - y0), 14))))
    assert all(abs(a - b) < 0.05 for a, b in zip(_bounds(r), want, strict=True)), (_bounds(r), want)


def test_refusals_name_file_or_the_query_field_and_keep_nothing(client: TestClient, tmp_path: Path,
                                                                monkeypatch: pytest.MonkeyPatch) -> None:
    raw = _geotiff(tmp_path)
    before_missions = client.get("/api/missions").json()
    before = _leftovers()

    def post(payload: bytes, params: dict[str, object] | None = None) -> tuple[int, str, str]:
        r = client.post("/api/base-layer", params=QUERY if params is None else params,
                        files={"file": ("f.tif", payload, "application/octet-stream")}, headers=_auth(client))
        d = r.json()["detail"][0] if r.status_code == 422 else {"field": "", "reason": r.text}
        return r.status_code, d["field"], d["reason"]

    plain = tmp_path / "plain.tif"
    tifffile.imwrite(plain, np.zeros((8, 8), np.uint8))
    far = {**QUERY, "origin_lat": -33.9, "origin_lon": 18.4}
    for payload, params, reason in ((b"", None, "empty"), (b"hello", None, "neither a GeoTIFF nor an MBTiles"),
                                    (plain.read_bytes(), None, "not a GeoTIFF"),
                                    (raw, far, "no overlap with the mission area"),
                                    (b"SQLite format 3\x00" + bytes(100), None, "MBTiles")):
        status, field, why = post(payload, params)
        assert (status, field) == (422, "file") and reason in why, (status, field, why)
    status, field, why = post(raw, {"origin_lon": 54.6})
    assert (status, field) == (422, "origin_lat"), (status, field, why)
    status, field, why = post(raw, {**QUERY, "origin_lat": 91})
    assert (status, field) == (422, "origin_lat"), (status, field, why)
    monkeypatch.setattr(route, "MAX_FILE_BYTES", 1000)
    status, field, why = post(raw)
    assert (status, field) == (422, "file") and "larger than" in why, why
    assert client.get("/api/missions").json() == before_missions
    assert _leftovers() == before

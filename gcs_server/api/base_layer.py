"""``POST /api/base-layer``: a GeoTIFF or MBTiles file (multipart field ``file``) as one PNG in
the mission's local frame, for the console's base image.

Query: ``origin_lat``, ``origin_lon`` (degrees, WGS84) and ``origin_alt`` (m) of the local frame
(the mission form's geographic origin, as for a GeoJSON / KML import: a mission file holds local
metres only), and optionally ``mission_id``: the saved mission whose polygon and UAV, padded by
2 km, bound what is shown (without it, +-25 km around the origin; see
:mod:`gcs_server.base_layer`).  The answer is the PNG; its place is in the headers:
``X-Bounds-M`` = ``west,south,east,north`` in local metres, ``X-Pixel-M`` the pixel size (m),
``X-Base-Layer`` what was read (format, CRS or zoom, size).

Token-protected like the other writes (it costs the server a decode and a warp).  The upload is
copied to a temporary directory for the request and deleted after it; nothing is stored.  A file
that cannot be a base layer is a 422 naming ``file`` with the reason (larger than 256 MB, not a
GeoTIFF or MBTiles, no or unsupported CRS, ground control points only, too large to decode, no
overlap with the mission area...).
"""

from __future__ import annotations

import logging
import tempfile
from pathlib import Path
from typing import Annotated

from fastapi import APIRouter, File, HTTPException, Query, Response, UploadFile, status

from gcs_server.api.deps import Auth, StoreDep, unprocessable
from gcs_server.api.errors import errors
from gcs_server.base_layer import (
    MAX_FILE_BYTES,
    BaseLayerError,
    Origin,
    default_area,
    mission_area,
    render_base_layer,
)

logger = logging.getLogger(__name__)

router = APIRouter(prefix="/api", tags=["base layer"])

_CHUNK = 1 << 20


def _header_text(text: str) -> str:
    """HTTP header values are Latin-1: anything else (a tileset's name) becomes '?'."""
    return text.encode("ascii", "replace").decode("ascii").replace("\r", " ").replace("\n", " ")


@router.post("/base-layer", dependencies=[Auth], response_class=Response,
             responses={200: {"content": {"image/png": {}},
                              "description": "the image; X-Bounds-M: west,south,east,north (local metres)"},
                        **errors(404, 422, e404="no such mission")})
def base_layer(store: StoreDep, file: Annotated[UploadFile, File(description="a GeoTIFF or an MBTiles file")],
               origin_lat: Annotated[float, Query(ge=-90, le=90, description="origin latitude (deg, WGS84)")],
               origin_lon: Annotated[float, Query(ge=-180, le=180, description="origin longitude (deg, WGS84)")],
               origin_alt: Annotated[float, Query(ge=-1000, le=10000, description="origin height (m)")] = 0.0,
               mission_id: Annotated[str | None, Query(description="the saved mission whose area is shown")] = None,
               ) -> Response:
    """The file as a PNG placed in the local frame of the origin (see the module docstring)."""
    if mission_id is not None:
        rec = store.get_mission(mission_id)
        if rec is None:
            raise HTTPException(status.HTTP_404_NOT_FOUND, f"no mission {mission_id!r}")
        area = mission_area(rec["mission"])
    else:
        area = default_area()
    origin = Origin(origin_lat, origin_lon, origin_alt)
    with tempfile.TemporaryDirectory(prefix="auslun-base-layer-") as tmp:
        path = Path(tmp) / "upload"
        size = 0
        with path.open("wb") as out:
            while chunk := file.file.read(_CHUNK):
                size += len(chunk)
                if size > MAX_FILE_BYTES:
                    raise unprocessable("file", f"larger than {MAX_FILE_BYTES / 1e6:g} MB")
                out.write(chunk)
        if size == 0:
            raise unprocessable("file", "empty")
        try:
            layer = render_base_layer(path, origin, area)
        except BaseLayerError as exc:
            logger.info("base layer %r refused: %s", file.filename, exc.reason)
            raise unprocessable("file", exc.reason) from exc
    w, s, e, n = layer.bounds_m
    return Response(layer.png, media_type="image/png", headers={
        "X-Bounds-M": f"{w:.3f},{s:.3f},{e:.3f},{n:.3f}",
        "X-Pixel-M": f"{layer.pixel_m:.4f}",
        "X-Base-Layer": _header_text(f"{layer.description}; shown {layer.width_px}x{layer.height_px} px"),
        "Cache-Control": "no-store",
    })


__all__ = ["router"]

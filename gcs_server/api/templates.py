"""Detector templates of a mission: the operator's image of the target (and of the USV, and
optionally of another vessel) that the template detector matches on the video.

``PUT /api/missions/{id}/templates/{identity}`` takes one image file (multipart field ``file``:
PNG, JPEG, BMP or anything OpenCV decodes) and stores it re-encoded as PNG; ``GET`` of the same
path returns that PNG, ``GET .../templates`` lists what is stored, ``DELETE`` removes one.
An image is refused (422, field ``file``) when it is larger than 5 MB, does not decode, is
smaller than 16 px or larger than 2048 px on a side, or is flat (grey-level standard deviation
below 2: normalized cross-correlation is undefined on it).  Nothing is stored from a refused
upload.
"""

from __future__ import annotations

from enum import StrEnum
from typing import Annotated

import cv2
import numpy as np
from fastapi import APIRouter, File, HTTPException, Response, UploadFile, status
from pydantic import BaseModel

from gcs_server.api.deps import Auth, StoreDep, unprocessable
from gcs_server.api.errors import errors

router = APIRouter(prefix="/api/missions", tags=["templates"])

MAX_TEMPLATE_BYTES = 5_000_000
TEMPLATE_MIN_PX = 16
TEMPLATE_MAX_PX = 2048
TEMPLATE_MIN_STD_DN = 2.0


class TemplateIdentity(StrEnum):
    """Whose image it is (the detector's identities)."""

    target = "target"
    usv = "usv"
    other = "other"


class TemplatePublic(BaseModel):
    mission_id: str
    identity: str
    width_px: int
    height_px: int
    sha256: str
    filename: str | None = None
    updated_at: float


def decode_template(raw: bytes) -> tuple[bytes, int, int]:
    """(PNG bytes, width, height) of an uploaded image; raises a 422 naming ``file`` and the reason."""
    if len(raw) > MAX_TEMPLATE_BYTES:
        raise unprocessable("file", f"larger than {MAX_TEMPLATE_BYTES // 1_000_000} MB")
    if not raw:
        raise unprocessable("file", "empty")
    img = cv2.imdecode(np.frombuffer(raw, np.uint8), cv2.IMREAD_COLOR)
    if img is None:
        raise unprocessable("file", "not an image OpenCV can decode (PNG, JPEG, BMP, ...)")
    h, w = img.shape[:2]
    if min(w, h) < TEMPLATE_MIN_PX or max(w, h) > TEMPLATE_MAX_PX:
        raise unprocessable("file", f"{w}x{h} px: each side must be {TEMPLATE_MIN_PX}-{TEMPLATE_MAX_PX} px")
    std = float(cv2.cvtColor(img, cv2.COLOR_BGR2GRAY).std())
    if std < TEMPLATE_MIN_STD_DN:
        raise unprocessable("file", f"flat image (grey-level standard deviation {std:.2f} < {TEMPLATE_MIN_STD_DN:g}): "
                                    "nothing to match")
    ok, png = cv2.imencode(".png", img)
    if not ok:  # pragma: no cover - encoding a decoded 8-bit image does not fail
        raise unprocessable("file", "could not be re-encoded")
    return png.tobytes(), int(w), int(h)


def crop_template(img: np.ndarray, u: float, v: float, width: float, height: float) -> np.ndarray:
    """The pixels of a box drawn on an image, as a detector template (a designation on the video).

    The box is normalised as in :class:`~auslun_core.observation.Detection` (centre ``u`` right
    and ``v`` down in [-1, 1], ``width``/``height`` fractions of the image's) and cropped as
    drawn, clipped to the image.  The same rules as an uploaded template apply: each side
    :data:`TEMPLATE_MIN_PX` px or more, not flat.

    Raises:
        ValueError: ``box: <reason>`` for a box that gives no usable template.
    """
    h_img, w_img = img.shape[:2]
    cx, cy = (u + 1.0) / 2.0 * w_img, (v + 1.0) / 2.0 * h_img
    x0, x1 = max(0, round(cx - width * w_img / 2)), min(w_img, round(cx + width * w_img / 2))
    y0, y1 = max(0, round(cy - height * h_img / 2)), min(h_img, round(cy + height * h_img / 2))
    if x1 - x0 < TEMPLATE_MIN_PX or y1 - y0 < TEMPLATE_MIN_PX:
        raise ValueError(f"box: {max(0, x1 - x0)}x{max(0, y1 - y0)} px on the {w_img}x{h_img} px frame: each side "
                         f"must be {TEMPLATE_MIN_PX} px or more to serve as the detector's template")
    crop = np.ascontiguousarray(img[y0:y1, x0:x1])
    grey = crop if crop.ndim == 2 else cv2.cvtColor(crop, cv2.COLOR_BGR2GRAY)
    std = float(grey.std())
    if std < TEMPLATE_MIN_STD_DN:
        raise ValueError(f"box: flat image inside the box (grey-level standard deviation {std:.2f} < "
                         f"{TEMPLATE_MIN_STD_DN:g}): nothing there to match")
    return crop


def _mission_or_404(store: StoreDep, mission_id: str) -> None:
    if store.get_mission(mission_id) is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no mission {mission_id!r}")


@router.put("/{mission_id}/templates/{identity}", dependencies=[Auth], responses=errors(404, 422))
async def put_template(mission_id: str, identity: TemplateIdentity, store: StoreDep,
                       file: Annotated[UploadFile, File(description="the template image")]) -> TemplatePublic:
    """Store (or replace) the mission's template for ``identity``."""
    _mission_or_404(store, mission_id)
    png, w, h = decode_template(await file.read(MAX_TEMPLATE_BYTES + 1))
    info = store.put_template(mission_id, identity.value, png, w, h, file.filename)
    if info is None:  # deleted in between
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no mission {mission_id!r}")
    return TemplatePublic(**info)


@router.get("/{mission_id}/templates", responses=errors(404))
def list_templates(mission_id: str, store: StoreDep) -> list[TemplatePublic]:
    _mission_or_404(store, mission_id)
    return [TemplatePublic(**t) for t in store.list_templates(mission_id)]


@router.get("/{mission_id}/templates/{identity}", response_class=Response,
            responses={200: {"content": {"image/png": {"schema": {"type": "string", "format": "binary"}}}},
                       **errors(404, e404="no such mission, or no template of that identity")})
def get_template(mission_id: str, identity: TemplateIdentity, store: StoreDep) -> Response:
    _mission_or_404(store, mission_id)
    png = store.template_png(mission_id, identity.value)
    if png is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"mission {mission_id!r} has no {identity.value} template")
    return Response(png, media_type="image/png", headers={"Cache-Control": "no-cache"})


@router.delete("/{mission_id}/templates/{identity}", status_code=status.HTTP_204_NO_CONTENT, dependencies=[Auth],
               responses=errors(404, e404="no such mission, or no template of that identity"))
def delete_template(mission_id: str, identity: TemplateIdentity, store: StoreDep) -> None:
    _mission_or_404(store, mission_id)
    if not store.delete_template(mission_id, identity.value):
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"mission {mission_id!r} has no {identity.value} template")


__all__ = ["TemplateIdentity", "TemplatePublic", "crop_template", "decode_template", "router"]

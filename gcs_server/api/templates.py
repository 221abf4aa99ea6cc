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


def _mission_or_404(store: StoreDep, mission_id: str) -> None:
    if store.get_mission(mission_id) is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no mission {mission_id!r}")


@router.put("/{mission_id}/templates/{identity}", dependencies=[Auth])
async def put_template(mission_id: str, identity: TemplateIdentity, store: StoreDep,
                       file: Annotated[UploadFile, File(description="the template image")]) -> TemplatePublic:
    """Store (or replace) the mission's template for ``identity``."""
    _mission_or_404(store, mission_id)
    png, w, h = decode_template(await file.read(MAX_TEMPLATE_BYTES + 1))
    info = store.put_template(mission_id, identity.value, png, w, h, file.filename)
    if info is None:  # deleted in between
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no mission {mission_id!r}")
    return TemplatePublic(**info)


@router.get("/{mission_id}/templates")
def list_templates(mission_id: str, store: StoreDep) -> list[TemplatePublic]:
    _mission_or_404(store, mission_id)
    return [TemplatePublic(**t) for t in store.list_templates(mission_id)]


@router.get("/{mission_id}/templates/{identity}", response_class=Response,
            responses={200: {"content": {"image/png": {}}}})
def get_template(mission_id: str, identity: TemplateIdentity, store: StoreDep) -> Response:
    _mission_or_404(store, mission_id)
    png = store.template_png(mission_id, identity.value)
    if png is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"mission {mission_id!r} has no {identity.value} template")
    return Response(png, media_type="image/png", headers={"Cache-Control": "no-cache"})


@router.delete("/{mission_id}/templates/{identity}", status_code=status.HTTP_204_NO_CONTENT, dependencies=[Auth])
def delete_template(mission_id: str, identity: TemplateIdentity, store: StoreDep) -> None:
    _mission_or_404(store, mission_id)
    if not store.delete_template(mission_id, identity.value):
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"mission {mission_id!r} has no {identity.value} template")


__all__ = ["TemplateIdentity", "TemplatePublic", "decode_template", "router"]

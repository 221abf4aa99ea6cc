"""The template a designation crops from a camera-view frame (``gcs_server.api.templates.crop_template``)."""

from __future__ import annotations

import numpy as np
import pytest

from gcs_server.api.templates import TEMPLATE_MIN_PX, crop_template


def _frame() -> np.ndarray:
    rng = np.random.default_rng(7)
    img = np.full((720, 1280, 3), 90, np.uint8)  # a flat sea
    img[300:340, 600:700] = rng.integers(0, 255, (40, 100, 3), dtype=np.uint8)  # a textured vessel
    return img


def test_the_box_is_cropped_as_drawn() -> None:
    img = _frame()
    # the box centred on the vessel: u, v in [-1, 1], width/height fractions of the image
    u, v = (650 / 1280) * 2 - 1, (320 / 720) * 2 - 1
    crop = crop_template(img, u, v, 100 / 1280, 40 / 720)
    assert crop.shape == (40, 100, 3)
    assert np.array_equal(crop, img[300:340, 600:700])


def test_a_box_over_the_edge_is_clipped() -> None:
    img = _frame()
    img[684:, 1216:] = np.arange(36 * 64 * 3, dtype=np.uint32).reshape(36, 64, 3).astype(np.uint8)
    crop = crop_template(img, 1.0, 1.0, 0.1, 0.1)  # centred on the bottom-right corner, 3/4 outside
    assert crop.shape == (36, 64, 3)
    assert np.array_equal(crop, img[684:, 1216:])


@pytest.mark.parametrize(("box", "why"), [
    ((0.0, 0.0, 0.005, 0.1), f"{TEMPLATE_MIN_PX} px"),  # 6 px wide
    ((-0.9, -0.9, 0.1, 0.1), "flat"),  # only sea
])
def test_unusable_boxes_name_the_box(box: tuple[float, float, float, float], why: str) -> None:
    with pytest.raises(ValueError, match=rf"^box: .*{why}"):
        crop_template(_frame(), *box)

"""The image type of the video package: 8-bit BGR frames as OpenCV and PyAV give them."""

from __future__ import annotations

from typing import Any

from numpy.typing import NDArray

Image = NDArray[Any]  # uint8 HxWx3 BGR (OpenCV's stubs type them loosely)

__all__ = ["Image"]

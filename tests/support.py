"""Helpers shared by the tests (on ``sys.path`` through ``pythonpath`` in pyproject.toml)."""

from __future__ import annotations

import time
from collections.abc import Callable


def until(pred: Callable[[], bool], timeout_s: float, step_s: float = 0.01) -> bool:
    """Poll ``pred`` until it holds or ``timeout_s`` has passed; its last value."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(step_s)
    return pred()

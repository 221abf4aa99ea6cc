"""Helpers shared by the tests (on ``sys.path`` through ``pythonpath`` in pyproject.toml)."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any


def until(pred: Callable[[], bool], timeout_s: float, step_s: float = 0.01) -> bool:
    """Poll ``pred`` until it holds or ``timeout_s`` has passed; its last value."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(step_s)
    return pred()


def wait_for(pred: Callable[[], Any], timeout_s: float, step_s: float = 0.1, what: str = "condition") -> Any:
    """Poll ``pred`` until it returns something truthy, and return that; AssertionError after
    ``timeout_s`` (naming ``what``)."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        v = pred()
        if v:
            return v
        time.sleep(step_s)
    raise AssertionError(f"{what} not reached in {timeout_s} s")

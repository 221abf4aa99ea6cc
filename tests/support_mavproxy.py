"""MAVProxy as a router in the tests (on ``sys.path`` through ``pythonpath`` in pyproject.toml).

MAVProxy lives in a venv of its own, made by ``make mavproxy-deps`` (a prerequisite of
``make test``) at ``<repo>/.venv-mavproxy``; ``$AUSLUN_MAVPROXY`` names another mavproxy.py.
Without it the tests that need it are skipped with :data:`SKIP_REASON`.

    from support_mavproxy import mavproxy_router, sim_vehicle, read_tlog

    with mavproxy_router(tmp_path, n_outputs=2) as r:           # skips the test without MAVProxy
        with sim_vehicle(r.vehicle_port, speed=5) as vehicle:   # auslun sim-vehicle --udp 127.0.0.1:PORT
            ...  # GCS i listens on r.gcs_device(i) == f"udpin:127.0.0.1:{r.gcs_ports[i]}"
    msgs = read_tlog(r.tlog)                                    # what MAVProxy logged, decoded

The router is :func:`auslun_core.drivers.vehicle_sim.mavproxy.mavproxy_router`: it waits until
MAVProxy routes (bounded), always stops it (SIGTERM, then SIGKILL), and puts the tail of
MAVProxy's output on any exception raised in the block (or in its :class:`RouterError`).
"""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest

from auslun_core.drivers.mavlink import DIALECT, mavutil
from auslun_core.drivers.vehicle_sim.mavproxy import (
    MAVPROXY_ENV,
    MavproxyRouter,
    RouterError,
    default_mavproxy_path,
    find_mavproxy,
)
from auslun_core.drivers.vehicle_sim.mavproxy import mavproxy_router as _core_router

MAVPROXY: Path | None = find_mavproxy()
SKIP_REASON = (f"MAVPROXY INTEROP NOT TESTED: no mavproxy.py at ${MAVPROXY_ENV} or {default_mavproxy_path()}; "
               "run make test (it runs make mavproxy-deps)")
#: mark a whole test or module: ``pytestmark = requires_mavproxy``
requires_mavproxy = pytest.mark.skipif(MAVPROXY is None, reason=SKIP_REASON)

__all__ = ["MAVPROXY", "SKIP_REASON", "MavproxyRouter", "RouterError", "mavproxy_router", "read_tlog",
           "requires_mavproxy", "sim_vehicle"]


@contextmanager
def mavproxy_router(tmp_path: Path, n_outputs: int = 1, **kwargs: Any) -> Iterator[MavproxyRouter]:
    """MAVProxy routing 127.0.0.1: vehicle port -> ``n_outputs`` GCS ports, in
    ``tmp_path/mavproxy`` (its tlog and output there), for the ``with`` block; skips the test
    without MAVProxy.  ``kwargs`` go to the core router (``ready_timeout_s``, ``extra_args``, ...)."""
    if MAVPROXY is None:
        pytest.skip(SKIP_REASON)
    with _core_router(tmp_path / "mavproxy", n_outputs, executable=MAVPROXY, **kwargs) as r:
        yield r


@contextmanager
def sim_vehicle(port: int, *, scenario: str = "corridor", seed: int = 3, speed: float = 5.0,
                duration_s: float = 300.0, extra: tuple[str, ...] = ()) -> Iterator[subprocess.Popen[str]]:
    """``auslun sim-vehicle`` sending to 127.0.0.1:``port`` for the ``with`` block (its stderr
    piped: read it after the block from ``proc.stderr_text``); terminated at the end, killed
    after 10 s.  ``duration_s`` bounds it even if the test dies without cleaning up."""
    proc = subprocess.Popen([sys.executable, "-m", "auslun_core.cli", "sim-vehicle", "--scenario", scenario,
                             "--seed", str(seed), "--udp", f"127.0.0.1:{port}", "--speed", f"{speed:g}",
                             "--duration", f"{duration_s:g}", *extra],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        yield proc
    finally:
        proc.terminate()
        try:
            _, err = proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            _, err = proc.communicate(timeout=10)
        proc.stderr_text = err  # type: ignore[attr-defined]


def read_tlog(path: Path) -> list[Any]:
    """Every message of a MAVProxy telemetry log (8-byte time stamp + MAVLink frame), decoded
    with pymavlink in our dialect; BAD_DATA is kept (a test can count it)."""
    log = mavutil.mavlink_connection(str(path), dialect=DIALECT, robust_parsing=True)
    out = []
    try:
        while True:
            m = log.recv_msg()
            if m is None:
                break
            out.append(m)
    finally:
        log.close()
    return out

"""``auslun serve`` in a child process on 127.0.0.1, for the reliability benchmarks (``bench
crash``, ``bench soak``, ``bench fuzz``): started, waited for, SIGKILLed, started again on the same
data directory, its resident memory read from ``/proc`` (Linux).

``prefix`` runs the server under another command (e.g. ``unshare`` with a small tmpfs over the
data directory, :mod:`auslun_core.cli.bench.fuzz`); ``fsize_limit_bytes`` gives it a file-size
limit (``RLIMIT_FSIZE``, with SIGXFSZ ignored so that a write past it fails instead of killing the
process): two ways of a full disk for a process without mount privileges.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import IO, Any


def free_port(kind: int = socket.SOCK_STREAM) -> int:
    """A free port on 127.0.0.1 (TCP by default)."""
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class ServerProcess:
    """One ``auslun serve`` on a fixed loopback port and data directory.

    Args:
        data_dir: its data directory (kept across restarts).
        log_path: where its output goes (appended to, so every restart's output is kept).
        speed: ``--speed``.
        extra: more ``auslun serve`` options.
        prefix: a command the server runs under (its last word is followed by the server's
            command line).
        fsize_limit_bytes: RLIMIT_FSIZE of the server process (None: none).
    """

    def __init__(self, data_dir: Path, log_path: Path, *, speed: float = 1.0, extra: Sequence[str] = (),
                 prefix: Sequence[str] = (), fsize_limit_bytes: int | None = None) -> None:
        self.data_dir, self.log_path = data_dir, log_path
        self.port = free_port()
        self.base = f"http://127.0.0.1:{self.port}"
        self.cmd = [*prefix, sys.executable, "-m", "auslun_core.cli", "serve", "--port", str(self.port),
                    "--data-dir", str(data_dir), "--speed", f"{speed:g}", "--viser-port", "0", *extra]
        self.fsize_limit_bytes = fsize_limit_bytes
        self.proc: subprocess.Popen[bytes] | None = None
        self._log: IO[bytes] | None = None

    def _limits(self) -> None:  # pragma: no cover - runs in the child
        import resource

        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        assert self.fsize_limit_bytes is not None
        resource.setrlimit(resource.RLIMIT_FSIZE, (self.fsize_limit_bytes, self.fsize_limit_bytes))

    def start(self, timeout_s: float = 90.0) -> float:
        """Start it and wait until ``/api/health`` answers; the seconds that took.

        Raises:
            RuntimeError: it exited or did not answer in time (the end of its log in the message).
        """
        import httpx

        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        self._log = open(self.log_path, "ab")  # noqa: SIM115 - kept open for the child's lifetime
        t0 = time.monotonic()
        self.proc = subprocess.Popen(self.cmd, stdout=self._log, stderr=subprocess.STDOUT, env={**os.environ},
                                     preexec_fn=self._limits if self.fsize_limit_bytes is not None else None)
        while time.monotonic() - t0 < timeout_s:
            if self.proc.poll() is not None:
                raise RuntimeError(f"the server exited with {self.proc.returncode}: {self.log_tail()}")
            try:
                if httpx.get(f"{self.base}/api/health", timeout=1.0).status_code == 200:
                    return time.monotonic() - t0
            except httpx.HTTPError:
                pass
            time.sleep(0.05)
        self.kill()
        raise RuntimeError(f"the server did not answer in {timeout_s:g} s: {self.log_tail()}")

    @property
    def pid(self) -> int:
        assert self.proc is not None
        return self.proc.pid

    @property
    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def token(self) -> str:
        return (self.data_dir / "token").read_text().strip()

    def auth(self) -> dict[str, str]:
        return {"Authorization": f"Bearer {self.token()}"}

    def rss_bytes(self) -> int | None:
        """The server's resident set size (``VmRSS``), None once it has gone."""
        try:
            with open(f"/proc/{self.pid}/status") as fh:
                for line in fh:
                    if line.startswith("VmRSS:"):
                        return int(line.split()[1]) * 1024
        except OSError:
            return None
        return None

    def kill(self) -> None:
        """SIGKILL, and wait for it."""
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGKILL)
            self.proc.wait(timeout=30)
        self._close_log()

    def stop(self) -> int | None:
        """SIGTERM (SIGKILL after 15 s); its exit code."""
        if self.proc is None:
            return None
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=15)
        self._close_log()
        return self.proc.returncode

    def _close_log(self) -> None:
        if self._log is not None:
            self._log.close()
            self._log = None

    def log_tail(self, n: int = 3000) -> str:
        try:
            return self.log_path.read_bytes()[-n:].decode("utf-8", "replace")
        except OSError:
            return ""

    def __enter__(self) -> ServerProcess:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.stop()

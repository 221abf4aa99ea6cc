"""MAVProxy as a MAVLink router between a vehicle and ground stations on 127.0.0.1 (issue 14).

MAVProxy (a third-party GCS and router, run as a subprocess: ``--non-interactive --daemon``, no
console or map module) listens for the vehicle on ``udpin:127.0.0.1:vehicle_port`` and sends
what it hears to one ``udpout:127.0.0.1:PORT`` per ground station; what a ground station sends
goes to the vehicle only (MAVProxy does not forward between its outputs).  So::

    with mavproxy_router(workdir, n_outputs=2) as r:
        # the vehicle sends to f"udpout:127.0.0.1:{r.vehicle_port}" (sim-vehicle --udp 127.0.0.1:PORT)
        # each GCS listens on f"udpin:127.0.0.1:{r.gcs_ports[i]}"
        ...

The context manager starts it in ``workdir`` (its telemetry log ``mav.tlog`` and its output
``mavproxy.out`` are written there), waits (bounded) until it routes, and always stops it
(SIGTERM, then SIGKILL to its process group after a timeout).  "It routes" is checked with a
probe: a HEARTBEAT of type GCS from :data:`PROBE_SYSID`/:data:`PROBE_COMPID` sent to the
vehicle port must come out of every output, whose ports the probe holds until then (so they
are free for the ground stations right after).  A GCS-type heartbeat does not make MAVProxy
take the probe for a vehicle; it stays in the telemetry log, as MAVProxy logs everything.  If
MAVProxy fails to start or route, :class:`RouterError` carries its output; an exception
raised inside the block gets the tail of its output as a note.

MAVProxy is found with :func:`find_mavproxy`: an explicit path, ``$AUSLUN_MAVPROXY``, or
``.venv-mavproxy/bin/mavproxy.py`` of the checkout (``make mavproxy-deps``).
"""

from __future__ import annotations

import logging
import os
import signal
import socket
import subprocess
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from auslun_core.drivers.mavlink import mavlink

log = logging.getLogger(__name__)

#: the environment variable naming the mavproxy.py to run
MAVPROXY_ENV = "AUSLUN_MAVPROXY"
#: the readiness probe's MAVLink address (not the vehicle's, not a GCS's of ours)
PROBE_SYSID, PROBE_COMPID = 253, 1
_TAIL_CHARS = 4000


class RouterError(RuntimeError):
    """MAVProxy did not start, or did not route within the timeout (the message has its output)."""


def default_mavproxy_path() -> Path:
    """``.venv-mavproxy/bin/mavproxy.py`` of the checkout this package runs from (``make mavproxy-deps``)."""
    return Path(__file__).resolve().parents[3] / ".venv-mavproxy" / "bin" / "mavproxy.py"


def find_mavproxy(explicit: str | os.PathLike[str] | None = None) -> Path | None:
    """The mavproxy.py to run: ``explicit``, else ``$AUSLUN_MAVPROXY``, else
    :func:`default_mavproxy_path`; None when that file does not exist."""
    if explicit is not None:
        path = Path(explicit)
    elif os.environ.get(MAVPROXY_ENV):
        path = Path(os.environ[MAVPROXY_ENV])
    else:
        path = default_mavproxy_path()
    return path if path.is_file() else None


@dataclass(frozen=True)
class MavproxyRouter:
    """A running MAVProxy router (see the module docstring).

    Attributes:
        vehicle_port: MAVProxy's master port: the vehicle sends to ``udpout:127.0.0.1:vehicle_port``.
        gcs_ports: one per output: a GCS listens on ``udpin:127.0.0.1:port``.
        workdir: MAVProxy's working and state directory.
        pid: its process id.
        startup_s: wall time from the start of the process until it routed.
    """

    vehicle_port: int
    gcs_ports: tuple[int, ...]
    workdir: Path
    pid: int
    startup_s: float

    @property
    def vehicle_device(self) -> str:
        """The vehicle's pymavlink connection string toward the router."""
        return f"udpout:127.0.0.1:{self.vehicle_port}"

    def gcs_device(self, i: int = 0) -> str:
        """The pymavlink connection string of the ``i``-th ground station."""
        return f"udpin:127.0.0.1:{self.gcs_ports[i]}"

    @property
    def tlog(self) -> Path:
        """MAVProxy's telemetry log (every message from the vehicle and from the ground stations)."""
        return self.workdir / "mav.tlog"

    @property
    def output_path(self) -> Path:
        return self.workdir / "mavproxy.out"

    def cpu_s(self) -> float | None:
        """CPU time (user + system, s) MAVProxy has used so far, from ``/proc`` (None where that
        cannot be read, e.g. after it stopped or off Linux)."""
        try:
            fields = Path(f"/proc/{self.pid}/stat").read_text().rsplit(")", 1)[1].split()
            return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
        except (OSError, IndexError, ValueError):
            return None

    def output(self) -> str:
        """What MAVProxy printed so far (stdout and stderr)."""
        try:
            return self.output_path.read_text(errors="replace")
        except OSError:
            return ""


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _probe_heartbeat() -> bytes:
    enc = mavlink.MAVLink(None, srcSystem=PROBE_SYSID, srcComponent=PROBE_COMPID)
    msg = enc.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE)
    return bytes(msg.pack(enc))


def _tail(text: str) -> str:
    return text[-_TAIL_CHARS:] if len(text) > _TAIL_CHARS else text


def _stop(proc: subprocess.Popen[bytes], timeout_s: float) -> None:
    """SIGTERM (MAVProxy's clean shutdown), then SIGKILL to its process group after ``timeout_s``."""
    if proc.poll() is not None:
        return
    proc.send_signal(signal.SIGTERM)
    try:
        proc.wait(timeout=timeout_s)
        return
    except subprocess.TimeoutExpired:
        log.warning("MAVProxy (pid %d) did not stop in %.0f s on SIGTERM: killed", proc.pid, timeout_s)
    try:  # not reaped yet, so the group is still its own (start_new_session): the router and its children
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait(timeout=timeout_s)


def _wait_routing(proc: subprocess.Popen[bytes], vehicle_port: int, outs: Sequence[socket.socket],
                  timeout_s: float) -> bool:
    """Send the probe to the vehicle port every 0.2 s until it has come out of every output
    (True), MAVProxy exits or ``timeout_s`` passes (False)."""
    probe = _probe_heartbeat()
    pending = set(range(len(outs)))
    deadline = time.monotonic() + timeout_s
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
        tx.bind(("127.0.0.1", 0))
        next_send = 0.0
        while pending and time.monotonic() < deadline and proc.poll() is None:
            now = time.monotonic()
            if now >= next_send:
                tx.sendto(probe, ("127.0.0.1", vehicle_port))
                next_send = now + 0.2
            for i in list(pending):
                try:
                    data = outs[i].recv(65535)
                except BlockingIOError:
                    continue
                if probe in data:
                    pending.discard(i)
            time.sleep(0.01)
    return not pending


@contextmanager
def mavproxy_router(workdir: str | os.PathLike[str], n_outputs: int = 1, *,
                    executable: str | os.PathLike[str] | None = None, ready_timeout_s: float = 30.0,
                    stop_timeout_s: float = 10.0, extra_args: Sequence[str] = ()) -> Iterator[MavproxyRouter]:
    """MAVProxy routing between a vehicle port and ``n_outputs`` GCS ports on 127.0.0.1, for
    the ``with`` block (module docstring).  ``executable``: a mavproxy.py (None:
    :func:`find_mavproxy`); ``extra_args`` are added to its command line.

    Raises:
        FileNotFoundError: no mavproxy.py.
        ValueError: ``n_outputs`` < 1.
        RouterError: it exited or did not route within ``ready_timeout_s``.
    """
    if n_outputs < 1:
        raise ValueError(f"n_outputs: must be >= 1, got {n_outputs}")
    exe = find_mavproxy(executable)
    if exe is None:
        where = executable or os.environ.get(MAVPROXY_ENV) or default_mavproxy_path()
        raise FileNotFoundError(f"no mavproxy.py at {where} (make mavproxy-deps)")
    wd = Path(workdir).resolve()
    wd.mkdir(parents=True, exist_ok=True)
    outs: list[socket.socket] = []
    try:
        for _ in range(n_outputs):  # held by the probe until MAVProxy routes: nobody else takes them
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            outs.append(s)
            s.bind(("127.0.0.1", 0))
            s.setblocking(False)
        gcs_ports = tuple(int(s.getsockname()[1]) for s in outs)
        vehicle_port = _free_udp_port()
        cmd = [str(exe), "--master", f"udpin:127.0.0.1:{vehicle_port}",
               *(a for p in gcs_ports for a in ("--out", f"udpout:127.0.0.1:{p}")),
               "--non-interactive", "--daemon", "--state-basedir", str(wd),
               "--cmd", "set flushlogs True",  # the telemetry log complete when it is stopped
               *extra_args]
        log.info("starting MAVProxy: %s", " ".join(cmd))
        t0 = time.monotonic()
        with open(wd / "mavproxy.out", "wb") as out:
            proc = subprocess.Popen(cmd, cwd=wd, stdin=subprocess.DEVNULL, stdout=out, stderr=subprocess.STDOUT,
                                    start_new_session=True)
        try:
            routed = _wait_routing(proc, vehicle_port, outs, ready_timeout_s)
            router = MavproxyRouter(vehicle_port, gcs_ports, wd, proc.pid, time.monotonic() - t0)
            if not routed:
                why = (f"exited with code {proc.returncode}" if proc.poll() is not None
                       else f"did not route within {ready_timeout_s:g} s")
                raise RouterError(f"MAVProxy {why}; its output:\n{_tail(router.output())}")
            for s in outs:
                s.close()
            log.info("MAVProxy (pid %d) routes 127.0.0.1:%d -> %s after %.1f s", proc.pid, vehicle_port,
                     ", ".join(map(str, gcs_ports)), router.startup_s)
            try:
                yield router
            except BaseException as exc:
                exc.add_note(f"MAVProxy's output (tail):\n{_tail(router.output())}")
                raise
        finally:
            _stop(proc, stop_timeout_s)
    finally:
        for s in outs:
            s.close()


__all__ = ["MAVPROXY_ENV", "PROBE_COMPID", "PROBE_SYSID", "MavproxyRouter", "RouterError", "default_mavproxy_path",
           "find_mavproxy", "mavproxy_router"]

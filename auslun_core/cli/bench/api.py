"""``auslun bench api``: the API's contract against its OpenAPI document, by schemathesis.

A real ``auslun serve`` in a subprocess on 127.0.0.1 (a fresh data directory, the simulator),
and ``st run <its /openapi.json> --checks all`` against it (schemathesis's command, run as
``python -m schemathesis.cli``) with the hooks of :mod:`auslun_core.cli.bench.api_hooks` (the
rules no schema states) and a fixed seed; the figures come from schemathesis's JSON report:
cases generated, failures by code and operation, errors, server errors (5xx), and the time
and CPU it took.  Everything stays on loopback: the server binds to 127.0.0.1 and schemathesis
is given only its URL.

:func:`run_contract` is also what the CI test (``tests/integration/test_api_contract.py``)
runs, with a bounded number of examples.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from auslun_core.cli.common import CliError, emit, machine_description

HOOKS_MODULE = "auslun_core.cli.bench.api_hooks"
#: schemathesis's per-request timeout (s): the slowest plans take a few seconds on a loaded core
REQUEST_TIMEOUT_S = 60.0
#: the phases of ``st run`` (all of them by default)
PHASES = ("examples", "coverage", "fuzzing", "stateful")


def free_port() -> int:
    """A free TCP port on loopback."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass
class LiveServer:
    """``auslun serve`` in a subprocess on 127.0.0.1 (the simulator, a fresh data directory)."""

    data_dir: Path
    speed: float = 50.0
    port: int = field(default_factory=free_port)
    proc: subprocess.Popen[bytes] | None = None

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    @property
    def token(self) -> str:
        return (self.data_dir / "token").read_text().strip()

    def start(self, timeout_s: float = 60.0) -> LiveServer:
        import httpx

        self.data_dir.parent.mkdir(parents=True, exist_ok=True)
        log = open(self.data_dir.parent / "serve.log", "wb")  # noqa: SIM115 - closed by stop()
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "auslun_core.cli", "serve", "--host", "127.0.0.1", "--port", str(self.port),
             "--data-dir", str(self.data_dir), "--speed", str(self.speed), "--viser-port", "0"],
            stdout=log, stderr=subprocess.STDOUT, env={**os.environ})
        self._log = log
        t0 = time.time()
        while True:
            if self.proc.poll() is not None:
                raise CliError(f"the server exited with code {self.proc.returncode} (see {log.name})")
            try:
                if httpx.get(f"{self.url}/api/health", timeout=1).status_code == 200:
                    return self
            except httpx.HTTPError:
                pass
            if time.time() - t0 > timeout_s:
                raise CliError(f"the server did not answer within {timeout_s:g} s (see {log.name})")
            time.sleep(0.1)

    def cpu_s(self) -> float | None:
        """CPU seconds the server process has used (Linux), None elsewhere."""
        if self.proc is None:
            return None
        try:
            fields = Path(f"/proc/{self.proc.pid}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            return None
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")

    def stop(self) -> None:
        if self.proc is not None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
            self._log.close()

    def __enter__(self) -> LiveServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


def contract_config(per_operation: dict[str, dict[str, Any]] | None = None,
                    settings: dict[str, Any] | None = None) -> str:
    """A ``schemathesis.toml`` with the hooks, global ``settings`` and per-operation ones (path ->
    dotted keys, e.g. ``{"/api/plan": {"phases.coverage.enabled": False}}``)."""
    lines = [f'hooks = "{HOOKS_MODULE}"'] + [f"{k} = {json.dumps(v)}" for k, v in (settings or {}).items()]
    for path, settings in (per_operation or {}).items():
        lines += ["", "[[operations]]", f"include-path = {json.dumps(path)}"]
        lines += [f"{k} = {json.dumps(v)}" for k, v in settings.items()]
    return "\n".join(lines) + "\n"


def run_contract(base_url: str, token: str, *, seed: int, max_examples: int, workdir: Path,
                 phases: tuple[str, ...] = PHASES, workers: int = 1,
                 per_operation: dict[str, dict[str, Any]] | None = None,
                 settings: dict[str, Any] | None = None) -> dict[str, Any]:
    """Run ``st run --checks all`` against ``base_url`` (loopback) and return the figures of its
    JSON report (``failures``: code, title, count, operations; ``errors``; ``server_errors``)."""
    if not base_url.startswith(("http://127.0.0.1:", "http://localhost:", "http://[::1]:")):
        raise CliError(f"--server: schemathesis only targets loopback here, got {base_url!r}")
    workdir.mkdir(parents=True, exist_ok=True)
    config = workdir / "schemathesis.toml"
    config.write_text(contract_config(per_operation, settings))
    report_dir = workdir / "report"
    cmd = [sys.executable, "-m", "schemathesis.cli", "--config-file", str(config), "run",
           f"{base_url}/openapi.json", "--checks", "all", "--seed", str(seed), "--max-examples", str(max_examples),
           "--workers", str(workers), "--phases", ",".join(phases), "--request-timeout", str(REQUEST_TIMEOUT_S),
           "--generation-database", "none", "--no-color", "--report", "json", "--report-dir", str(report_dir),
           "-H", f"Authorization: Bearer {token}"]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=workdir, env={**os.environ})
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    (workdir / "st-output.txt").write_text(proc.stdout + proc.stderr)
    reports = sorted(report_dir.glob("*.json"))
    if not reports:
        raise CliError(f"schemathesis wrote no report (exit code {proc.returncode}): {proc.stderr[-2000:]}")
    rep = json.loads(reports[-1].read_text())
    failures = [{k: f.get(k) for k in ("code", "title", "count", "operations")} for f in rep.get("failures", [])]
    server = sum(f["count"] or 0 for f in failures if f["code"] == "ST101")
    return {
        "seed": seed, "max_examples": max_examples, "phases": list(phases), "workers": workers,
        "exit_code": proc.returncode, "complete": rep.get("complete"), "stop_reason": rep.get("stop_reason"),
        "operations_tested": rep.get("operations", {}).get("tested"),
        "cases_generated": rep.get("test_cases", {}).get("generated"),
        "failures": failures, "failure_count": sum(f["count"] or 0 for f in failures),
        "errors": rep.get("errors", []), "server_errors": server,
        "filtered_planning_refusals": rep.get("filtered"),
        "warnings": {k: v for k, v in (rep.get("warnings") or {}).items() if v},
        "wall_s": wall, "schemathesis_cpu_s": (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime),
        "output": str(workdir / "st-output.txt"),
    }


def bench_api(seed: int, max_examples: int, phases: tuple[str, ...], workers: int, speed: float,
              keep: Path | None = None) -> dict[str, Any]:
    """A fresh server, the contract run against it, the server's CPU."""
    root = keep or Path(tempfile.mkdtemp(prefix="auslun-bench-api-"))
    root.mkdir(parents=True, exist_ok=True)
    server = LiveServer(root / "var", speed=speed)
    with server:
        res = run_contract(server.url, server.token, seed=seed, max_examples=max_examples, workdir=root,
                           phases=phases, workers=workers)
        res["server_cpu_s"] = server.cpu_s()
    res["workdir"] = str(root)
    return res


def cmd_bench_api(args: argparse.Namespace) -> int:
    if args.max_examples < 1:
        raise CliError(f"--max-examples: must be >= 1, got {args.max_examples}")
    phases = tuple(p.strip() for p in args.phases.split(",") if p.strip())
    bad = [p for p in phases if p not in PHASES]
    if bad or not phases:
        raise CliError(f"--phases: each one of {', '.join(PHASES)}, got {args.phases!r}")
    res = bench_api(args.seed, args.max_examples, phases, args.workers, args.speed,
                    Path(args.keep) if args.keep else None)
    res["machine"] = machine_description()
    if args.json:
        emit(json.dumps(res, indent=2))
    else:
        emit(f"schemathesis --checks all, seed {res['seed']}, at most {res['max_examples']} examples per operation "
             f"and phase ({', '.join(res['phases'])}), {res['workers']} worker(s)")
        emit(f"operations tested: {res['operations_tested']}, cases generated: {res['cases_generated']}")
        emit(f"failures: {res['failure_count']}, server errors (5xx): {res['server_errors']}, "
             f"errors: {len(res['errors'])}")
        for f in res["failures"]:
            emit(f"  {f['code']} {f['title']} x{f['count']}: {', '.join(f['operations'] or [])}")
        for e in res["errors"]:
            emit(f"  error: {json.dumps(e)[:300]}")
        emit(f"planner refusals of valid missions (POST /api/plan, not failures): "
             f"{res['filtered_planning_refusals']}")
        if res["warnings"]:
            emit(f"warnings: {json.dumps(res['warnings'])}")
        server_cpu = res["server_cpu_s"]
        emit(f"wall {res['wall_s']:.1f} s; CPU: schemathesis {res['schemathesis_cpu_s']:.1f} s, server "
             f"{'?' if server_cpu is None else f'{server_cpu:.1f}'} s; machine: {res['machine']}")
        emit(f"schemathesis's output: {res['output']}")
    return 0 if res["failure_count"] == 0 and not res["errors"] else 1


def add_parsers(bench_sub: Any) -> None:
    """Register ``auslun bench api`` on the ``bench`` sub-command parsers."""
    b = bench_sub.add_parser(
        "api", help="the API against its OpenAPI document (schemathesis --checks all on a live server)",
        description="Start a server on 127.0.0.1 and run schemathesis (st run --checks all) against its "
                    "/openapi.json with the project's hooks; print cases, failures, server errors, time and CPU. "
                    "Exit code 1 when anything failed.")
    b.add_argument("--seed", type=int, default=20261218, help="schemathesis's seed (default 20261218)")
    b.add_argument("--max-examples", type=int, default=100,
                   help="most cases per operation in the fuzzing phase (default 100; the coverage phase makes "
                        "its own)")
    b.add_argument("--phases", default=",".join(PHASES), help=f"comma-separated, of {', '.join(PHASES)}")
    b.add_argument("--workers", type=int, default=1, help="schemathesis's concurrent workers (default 1)")
    b.add_argument("--speed", type=float, default=50.0, help="the simulator's speed-up for runs started (50)")
    b.add_argument("--keep", metavar="DIR", help="keep the data directory, config and report in DIR")
    b.add_argument("--json", action="store_true")
    b.set_defaults(func=cmd_bench_api)

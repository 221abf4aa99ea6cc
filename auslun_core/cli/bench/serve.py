"""``auslun bench serve``: websocket fan-out and REST latency of a real server process during
a live simulated run, all on loopback (the server runs as ``auslun serve`` in a subprocess).

Latency of a state message = its arrival time at the client minus the state's own
``wall_time`` stamp (same machine clock); the catch-up state a client receives when it
connects is not counted.  Messages lost = the messages the stream would have
sent at its rate during the window minus those the client received (coalesced ones count).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from auslun_core.cli.common import emit, machine_description
from auslun_core.mission import load_mission


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


async def _client(url: str, stop_at: float, lat: list[float], counts: list[int], idx: int) -> None:
    import websockets

    async with websockets.connect(url, max_queue=None) as ws:
        await ws.recv()  # the catch-up state sent at connection: as old as it is, not a delivery
        while True:
            timeout = stop_at - time.time()
            if timeout <= 0:
                return
            try:
                msg = await asyncio.wait_for(ws.recv(), timeout)
            except TimeoutError:
                return
            now = time.time()
            st = json.loads(msg)
            if st.get("status") == "running" and st.get("wall_time"):
                lat.append((now - float(st["wall_time"])) * 1e3)
                counts[idx] += 1


async def _fanout(url: str, clients: int, duration_s: float, rate_hz: float) -> dict[str, Any]:
    lat: list[float] = []
    counts = [0] * clients
    stop_at = time.time() + duration_s
    tasks = [asyncio.create_task(_client(url, stop_at, lat, counts, i)) for i in range(clients)]
    await asyncio.gather(*tasks)
    a = np.asarray(lat)
    expected = rate_hz * duration_s
    lost = [max(0.0, expected - c) for c in counts]
    return {"clients": clients, "latency_p50_ms": float(np.percentile(a, 50)) if len(a) else None,
            "latency_p99_ms": float(np.percentile(a, 99)) if len(a) else None,
            "messages_per_client": float(np.mean(counts)), "expected_per_client": expected,
            "lost_per_client_mean": float(np.mean(lost)), "lost_per_client_max": float(np.max(lost))}


def bench_serve(clients: list[int], duration_s: float = 10.0, rest_requests: int = 500) -> dict[str, Any]:
    """Start a server, a run, and measure; returns the figures."""
    import httpx

    port = _free_port()
    data = Path(tempfile.mkdtemp(prefix="auslun-bench-")) / "var"
    log = open(data.parent / "serve.log", "w")  # noqa: SIM115
    proc = subprocess.Popen([sys.executable, "-m", "auslun_core.cli", "serve", "--port", str(port), "--data-dir",
                             str(data), "--speed", "1", "--viser-port", "0"], stdout=log, stderr=subprocess.STDOUT,
                            env={**os.environ})
    base = f"http://127.0.0.1:{port}"
    try:
        t0 = time.time()
        while True:
            try:
                if httpx.get(f"{base}/api/health", timeout=1).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            if time.time() - t0 > 60:
                raise RuntimeError("server did not start")
            time.sleep(0.1)
        tok = {"Authorization": f"Bearer {(data / 'token').read_text().strip()}"}
        mission = load_mission("bay").to_dict()
        mid = httpx.post(f"{base}/api/missions", json={"mission": mission}, headers=tok).json()["id"]
        rid = httpx.post(f"{base}/api/runs", json={"mission_id": mid}, headers=tok).json()["id"]
        out: dict[str, Any] = {"fanout": []}
        for n in clients:
            out["fanout"].append(asyncio.run(_fanout(f"ws://127.0.0.1:{port}/ws/state", n, duration_s, 10.0)))
        with httpx.Client(base_url=base) as c:
            lat = []
            for _ in range(rest_requests):
                t = time.perf_counter()
                c.get(f"/api/runs/{rid}").raise_for_status()
                lat.append((time.perf_counter() - t) * 1e3)
        out["rest"] = {"route": "GET /api/runs/{id}", "requests": rest_requests,
                       "p50_ms": float(np.percentile(lat, 50)), "p99_ms": float(np.percentile(lat, 99))}
        return out
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
        log.close()


def cmd_bench_serve(args: argparse.Namespace) -> int:
    res = bench_serve(args.clients, args.duration, args.rest_requests)
    res["machine"] = machine_description()
    if args.json:
        emit(json.dumps(res, indent=2))
        return 0
    emit(f"{'clients':>8} {'p50_ms':>8} {'p99_ms':>8} {'msgs/client':>12} {'lost/client':>12}")
    for r in res["fanout"]:
        emit(f"{r['clients']:>8} {r['latency_p50_ms']:>8.2f} {r['latency_p99_ms']:>8.2f} "
             f"{r['messages_per_client']:>12.1f} {r['lost_per_client_mean']:>12.1f}")
    rest = res["rest"]
    emit(f"{rest['route']}: p50 {rest['p50_ms']:.2f} ms, p99 {rest['p99_ms']:.2f} ms over {rest['requests']} requests")
    emit(f"live simulated run at x1, state stream at 10 Hz, {args.duration:g} s per fan-out; loopback; "
         f"machine: {res['machine']}")
    return 0


def add_parsers(bench_sub: Any) -> None:
    """Register ``auslun bench serve`` on the ``bench`` sub-command parsers."""
    b = bench_sub.add_parser("serve", help="websocket fan-out and REST latency of a live server",
                             description="Start a server with a live run; measure state-stream latency to N "
                                         "clients and REST latency, on loopback.")
    b.add_argument("--clients", type=int, nargs="+", default=[50, 200])
    b.add_argument("--duration", type=float, default=10.0, help="seconds per fan-out measurement")
    b.add_argument("--rest-requests", type=int, default=500)
    b.add_argument("--json", action="store_true")
    b.set_defaults(func=cmd_bench_serve)

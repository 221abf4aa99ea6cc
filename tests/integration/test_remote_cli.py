"""`auslun remote` against a live `auslun serve` on 127.0.0.1: store missions (JSON, GeoJSON,
KML), list them, start, watch and abort runs; readable lines and --json; exit codes 0 / 1 /
2 (bad input, HTTP 4xx naming the field) / 3 (no server); and `curl -d @file` as the issue
tried it."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from auslun_core.cli.bench.api import LiveServer, free_port

ROOT = Path(__file__).resolve().parents[2]
CASES = ROOT / "auslun_core" / "cases"
LAT0, LON0 = 24.45, 54.60
RING = [[LON0 + 0.005, LAT0 - 0.003], [LON0 + 0.012, LAT0 - 0.003], [LON0 + 0.012, LAT0 + 0.003],
        [LON0 + 0.005, LAT0 + 0.003], [LON0 + 0.005, LAT0 - 0.003]]


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Any:
    with LiveServer(tmp_path_factory.mktemp("remote") / "var", speed=100.0) as s:
        yield s


def remote(server: LiveServer | None, *args: str, token: bool = True, timeout: float = 120.0
           ) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if k not in ("AUSLUN_TOKEN", "AUSLUN_SERVER", "AUSLUN_DATA_DIR")}
    extra = ["--server", server.url] if server is not None else []
    if server is not None and token:
        env["AUSLUN_DATA_DIR"] = str(server.data_dir)  # the token file, as `auslun serve` keeps it
    return subprocess.run([sys.executable, "-m", "auslun_core.cli", "remote", *args, *extra], env=env,
                          capture_output=True, text=True, timeout=timeout)


def test_help_of_every_command() -> None:
    for cmd in (["missions", "add"], ["missions", "list"], ["runs", "start"], ["runs", "abort"], ["runs", "watch"]):
        r = remote(None, *cmd, "--help")
        assert r.returncode == 0 and "--server" in r.stdout and "--json" in r.stdout, r.stderr


def test_missions_add_and_list(server: LiveServer, tmp_path: Path) -> None:
    r = remote(server, "missions", "add", str(CASES / "yas.json"))
    assert r.returncode == 0, r.stderr
    assert "stored: 'Yas Island field polygon', 4 vertices" in r.stdout
    r = remote(server, "missions", "add", str(CASES / "bay.json"), "--name", "the bay", "--json")
    assert r.returncode == 0, r.stderr
    bay = json.loads(r.stdout)
    assert bay["name"] == "the bay" and bay["mission"]["paper_result"]["rings"] == 3
    gj = tmp_path / "area.geojson"
    gj.write_text(json.dumps({"type": "Polygon", "coordinates": [RING]}))
    r = remote(server, "missions", "add", str(gj), "--origin", f"{LAT0},{LON0}", "--json")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["name"] == "imported polygon" and len(json.loads(r.stdout)["mission"]["polygon"]) == 4
    kml = tmp_path / "area.kml"
    coords = " ".join(f"{lo},{la}" for lo, la in RING)
    kml.write_text(f"<kml><Placemark><name>kml area</name><Polygon><outerBoundaryIs><LinearRing><coordinates>"
                   f"{coords}</coordinates></LinearRing></outerBoundaryIs></Polygon></Placemark></kml>")
    r = remote(server, "missions", "add", str(kml), "--origin", f"{LAT0},{LON0},2")
    assert r.returncode == 0 and "'kml area'" in r.stdout, r.stderr
    r = remote(server, "missions", "list", token=False)
    assert r.returncode == 0 and bay["id"] in r.stdout and "the bay" in r.stdout and "kml area" in r.stdout
    listed = json.loads(remote(server, "missions", "list", "--json", token=False).stdout)
    assert bay["id"] in [m["id"] for m in listed]


def test_bad_input_and_refusals_exit_2_naming_the_field(server: LiveServer, tmp_path: Path) -> None:
    before = len(json.loads(remote(server, "missions", "list", "--json").stdout))
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"polygon": [[0, 0], [100, 0], [0, 100]], "search": {"ring_overlap": 1.5}}))
    r = remote(server, "missions", "add", str(bad))
    assert r.returncode == 2 and "HTTP 422: search.ring_overlap: must be in [0, 1), got 1.5" in r.stderr, r.stderr
    r = remote(server, "missions", "add", str(tmp_path / "missing.json"))
    assert r.returncode == 2 and "FILE: cannot read" in r.stderr
    gj = tmp_path / "a.geojson"
    gj.write_text(json.dumps({"type": "Polygon", "coordinates": [RING]}))
    r = remote(server, "missions", "add", str(gj))
    assert r.returncode == 2 and "--origin" in r.stderr
    r = remote(server, "missions", "add", str(gj), "--origin", "north")
    assert r.returncode == 2 and "--origin" in r.stderr
    r = remote(server, "missions", "add", str(CASES / "yas.json"), "--token", "wrong")
    assert r.returncode == 2 and "HTTP 401" in r.stderr
    r = remote(server, "runs", "start", "nope")
    assert r.returncode == 2 and "HTTP 404: no mission 'nope'" in r.stderr
    r = remote(server, "runs", "watch", "nope", token=False)
    assert r.returncode == 2 and "HTTP 404" in r.stderr
    assert len(json.loads(remote(server, "missions", "list", "--json").stdout)) == before


def test_no_server_exits_3() -> None:
    env = {k: v for k, v in os.environ.items() if k != "AUSLUN_SERVER"}
    r = subprocess.run([sys.executable, "-m", "auslun_core.cli", "remote", "missions", "list", "--server",
                        f"http://127.0.0.1:{free_port()}"], env=env, capture_output=True, text=True, timeout=60)
    assert r.returncode == 3 and "cannot reach the server" in r.stderr


def test_runs_start_watch_to_the_handoff_and_abort(server: LiveServer) -> None:
    mid = json.loads(remote(server, "missions", "add", str(CASES / "corridor.json"), "--json").stdout)["id"]
    r = remote(server, "runs", "start", mid, "--seed", "3", "--json")
    assert r.returncode == 0, r.stderr
    rid = json.loads(r.stdout)["id"]
    r = remote(server, "runs", "start", mid)
    assert r.returncode == 2 and f"HTTP 409: a run is already active: {rid}" in r.stderr
    r = remote(server, "runs", "watch", rid, "--interval", "0.2", token=False, timeout=300)
    lines = r.stdout.splitlines()
    print("\n".join(lines))
    modes = [ln.split()[2] for ln in lines[:-1]]
    assert modes[0] == "SEARCH" and modes[-1] == "DONE" and "GUIDE" in modes, r.stdout
    assert r.returncode == 0 and lines[-1].startswith(f"run {rid}: completed, outcome handoff"), r.stdout + r.stderr
    # a second run, aborted while watched: exit code 1
    rid2 = json.loads(remote(server, "runs", "start", mid, "--seed", "4", "--json").stdout)["id"]
    r = remote(server, "runs", "abort", rid2)
    assert r.returncode == 0 and f"run {rid2}: abort requested" in r.stdout, r.stderr
    r = remote(server, "runs", "watch", rid2, "--json", token=False, timeout=120)
    assert r.returncode == 1, r.stdout + r.stderr
    final = json.loads(r.stdout[r.stdout.index("{\n"):])
    assert final["status"] == "aborted" and final["outcome"] == "aborted"
    r = remote(server, "runs", "abort", rid2)
    assert r.returncode == 2 and "HTTP 409" in r.stderr


@pytest.mark.skipif(shutil.which("curl") is None, reason="curl is not installed")
def test_curl_d_at_a_shipped_case_as_the_issue_sent_it(server: LiveServer) -> None:
    for path in sorted(CASES.glob("*.json")):
        r = subprocess.run(["curl", "-s", "-H", f"Authorization: Bearer {server.token}", "-d", f"@{path}",
                            f"{server.url}/api/missions"], capture_output=True, text=True, timeout=60)
        got = json.loads(r.stdout)
        assert got["name"] == json.loads(path.read_text())["name"], r.stdout

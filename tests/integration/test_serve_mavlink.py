"""The server on a MAVLink link (``--link mavlink``) against a real ``auslun sim-vehicle`` process
over UDP on 127.0.0.1: refused while no vehicle is heard, then a whole run to HANDOFF, with the
detections, pose, pod and datalink all coming over the wire (the vehicle at x10)."""

from __future__ import annotations

import json
import logging
import socket
import subprocess
import sys
from collections import Counter
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient
from support import wait_for as _wait

from gcs_server.app import create_app
from gcs_server.settings import Settings, SettingsError

CASES = Path(__file__).resolve().parents[2] / "auslun_core" / "cases"


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_settings_reject_a_bad_connection_string() -> None:
    with pytest.raises(SettingsError, match="mavlink"):
        Settings(link="mavlink", mavlink="nonsense")
    with pytest.raises(SettingsError, match="video"):
        Settings(link="mavlink", video="udp:1.2.3.4")
    with pytest.raises(SettingsError, match="lens: must be 'pod' or one of siyi_a8_mini"):
        Settings(link="mavlink", lens="zr99")
    for bad in ("255", "0/190", "250/256", "a/b"):
        with pytest.raises(SettingsError, match="mavlink_id"):
            Settings(link="mavlink", mavlink_id=bad)
    assert Settings().mavlink_ids() == (250, 190)
    assert Settings.from_env({"AUSLUN_MAVLINK_ID": "42/191"}).mavlink_ids() == (42, 191)




@pytest.mark.parametrize("autopilot", ["auslun", "ardupilot"])
def test_serve_over_mavlink_reaches_handoff(tmp_path: Path, caplog: pytest.LogCaptureFixture, autopilot: str) -> None:
    # ardupilot: the vehicle refuses HFOV zoom, the server's pod zooms by RANGE through its lens
    port = _free_udp_port()
    settings = Settings(data_dir=tmp_path / "var", link="mavlink", mavlink=f"udpin:127.0.0.1:{port}", viser_port=0)
    with TestClient(create_app(settings)) as c:
        hdr = {"Authorization": f"Bearer {c.app.state.token}"}
        mission = json.loads((CASES / "corridor.json").read_text())
        mid = c.post("/api/missions", json={"mission": mission}, headers=hdr).json()["id"]
        h = c.get("/api/health").json()
        assert h["link"] == "mavlink" and h["vehicle"]["ready"] is False
        assert "no UAV autopilot heartbeat" in h["vehicle"]["missing"]
        r = c.post("/api/runs", json={"mission_id": mid}, headers=hdr)
        assert r.status_code == 409 and "not ready" in r.json()["detail"]
        assert c.get("/api/runs").json() == []  # nothing stored from the refused start

        proc = subprocess.Popen([sys.executable, "-m", "auslun_core.cli", "sim-vehicle", "--scenario", "corridor",
                                 "--seed", "3", "--udp", f"127.0.0.1:{port}", "--speed", "10", "--duration", "150",
                                 "--autopilot", autopilot],
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        try:
            h = _wait(lambda: (lambda v: v if v["vehicle"]["ready"] else None)(c.get("/api/health").json()), 30.0)
            types = {comp["type"] for comp in h["vehicle"]["components"]}
            assert {"quadrotor", "gimbal", "camera", "surface boat"} <= types
            r = c.post("/api/runs", json={"mission_id": mid}, headers=hdr)
            assert r.status_code == 201, r.text
            rid = r.json()["id"]
            with c.websocket_connect("/ws/state") as ws:
                st = ws.receive_json()
                assert st["run_id"] == rid and st["truth"] is None and st["link"]["frames"] >= 1
            run = _wait(lambda: (lambda j: j if j["status"] != "running" else None)(c.get(f"/api/runs/{rid}").json()),
                        120.0, 0.5)
        finally:
            proc.terminate()
            _, err = proc.communicate(timeout=10)
        assert run["status"] == "completed" and run["outcome"] == "handoff", (run["modes"], err[-2000:])
        zoom = c.app.state.vehicle.drivers.pod.zoom
        assert zoom.method == ("range" if autopilot == "ardupilot" else "hfov") and zoom.method_confirmed
        seen = [m["mode"] for m in run["modes"]]
        for mode in ("SEARCH", "TRACK_TARGET", "CONFIRM", "ACQUIRE_USV", "GUIDE", "HANDOFF", "DONE"):
            assert mode in seen
        summary = run["summary"]
        assert summary["estimator"]["target"]["bearing_range"] >= 10  # laser-gated, over the link
        assert summary["frames"] > 100
        tel = c.get(f"/api/runs/{rid}/telemetry.csv").text.splitlines()
        assert len(tel) > 20 and tel[0].startswith("t_s,mode")
        times = [float(line.split(",")[0]) for line in tel[1:]]
        assert all(b >= a for a, b in zip(times, times[1:], strict=False)), times  # vehicle clock, no step back
        assert 0.8 * (times[-1] - times[0]) <= len(times) <= 1.2 * (times[-1] - times[0]) + 2  # about once a second
        events = [json.loads(line) for line in c.get(f"/api/runs/{rid}/events.jsonl").text.splitlines()]
        assert any(e["kind"] == "mode" and e.get("to") == "HANDOFF" for e in events)
        tlog = tmp_path / "var" / "runs" / f"{rid}.tlog"
        got = c.get(f"/api/runs/{rid}/link.tlog")
        assert got.status_code == 200 and got.headers["content-type"] == "application/octet-stream"
        assert got.content == tlog.read_bytes()
        assert c.get(f"/api/runs/{rid}/run.json").json()["recorded"]["outcome"] == "handoff"
        assert c.get(f"/api/runs/{rid}/video.ts").status_code == 404  # no video on this link
        assert c.get("/api/runs/0123456789ab/link.tlog").status_code == 404
    errors = [r.getMessage() for r in caplog.records if r.levelno >= logging.ERROR]
    assert not errors, errors  # the run loop, the 3D scene and the drivers logged no error
    _check_tlog(tlog, summary["frames"], with_mavlogdump=autopilot == "auslun")
    _check_replay(tlog, run["modes"], autopilot)


def _check_tlog(tlog: Path, frames: int, with_mavlogdump: bool) -> None:
    """The run's tlog as pymavlink reads it (as mavlogdump.py and MAVExplorer do): both directions,
    MAVProxy's link bits, one step record per frame the run stepped on."""
    from auslun_core.drivers.mavlink import mavutil

    counts: Counter[str] = Counter()
    links: Counter[int] = Counter()
    conn = mavutil.mavlink_connection(str(tlog))
    while (m := conn.recv_match()) is not None:
        counts[m.get_type()] += 1
        links[m._link] += 1
    conn.close()
    print(f"tlog {tlog.stat().st_size / 1e3:.0f} kB: {sum(counts.values())} messages, by link {dict(links)}, "
          f"{dict(counts.most_common(8))}")
    assert counts["BAD_DATA"] == 0
    assert counts["HEARTBEAT"] >= 10 and counts["ODOMETRY"] >= 100 and counts["GIMBAL_DEVICE_ATTITUDE_STATUS"] >= 100
    assert counts["GIMBAL_MANAGER_SET_PITCHYAW"] >= 10  # ours, sent
    assert links[2] == frames  # the step records
    assert links[3] >= counts["GIMBAL_MANAGER_SET_PITCHYAW"] + counts["SET_POSITION_TARGET_LOCAL_NED"]
    if not with_mavlogdump:
        return
    dump = subprocess.run([str(Path(sys.executable).with_name("mavlogdump.py")), "--types", "HEARTBEAT", str(tlog)],
                          capture_output=True, text=True, timeout=60, check=False)
    assert dump.returncode == 0 and dump.stdout.count("HEARTBEAT") == counts["HEARTBEAT"], dump.stderr[-500:]


def _check_replay(tlog: Path, modes: list[dict[str, Any]], autopilot: str) -> None:
    """The goal: `auslun replay` on the tlog gives the stored mode timeline, the same modes in the
    same order, each within 0.5 s."""
    out = subprocess.run([sys.executable, "-m", "auslun_core.cli", "replay", str(tlog), "--json", "--no-progress"],
                         capture_output=True, text=True, timeout=120, check=False)
    assert out.returncode == 0, out.stderr[-2000:]
    rep = json.loads(out.stdout)
    replayed = [m for m in rep["modes"] if m["reason"] != "initial"]
    assert [m["mode"] for m in replayed] == [m["mode"] for m in modes], (replayed, modes)
    dts = [r["t"] - m["t"] for r, m in zip(replayed, modes, strict=True)]
    print(f"replay ({autopilot}): {len(dts)} mode changes, time differences {[round(d, 3) for d in dts]} s; "
          f"{rep['replay']}")
    assert all(abs(d) <= 0.5 for d in dts), dts
    assert rep["outcome"] == "handoff" and rep["replay"]["step_mismatches"] == 0
    assert rep["recorded"]["same_modes"] and rep["recorded"]["max_abs_dt_s"] == max(abs(d) for d in dts)
    if autopilot == "auslun":  # an operator's command in the manifest is taken again at its step
        _check_replayed_abort(tlog, next(m["t"] for m in modes if m["mode"] == "CONFIRM"))


def _check_replayed_abort(tlog: Path, t_s: float) -> None:
    from dataclasses import replace

    from auslun_core.drivers.mavlink.replay import RunManifest, replay_run
    from auslun_core.supervision.modes import OperatorCommand, OperatorKind

    manifest = RunManifest.from_dict(json.loads(tlog.with_suffix(".json").read_text()))
    aborted = replay_run(tlog, replace(manifest, commands=((t_s + 1.0, OperatorCommand(OperatorKind.ABORT)),)))
    last = aborted.result.modes[-1]
    assert aborted.result.outcome == "aborted" and last["mode"] == "ABORTED" and aborted.ended
    assert t_s + 1.0 <= last["t"] <= t_s + 1.2, last  # the first frame at or after the command's step


def _free_tcp_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_serve_command_on_a_mavlink_link(tmp_path: Path) -> None:
    import httpx

    bad = subprocess.run([sys.executable, "-m", "auslun_core.cli", "serve", "--link", "mavlink", "--mavlink", "x",
                          "--data-dir", str(tmp_path / "v")], capture_output=True, text=True, check=False, timeout=60)
    assert bad.returncode == 2 and "mavlink" in bad.stderr
    http_port, udp_port = _free_tcp_port(), _free_udp_port()
    proc = subprocess.Popen([sys.executable, "-m", "auslun_core.cli", "serve", "--link", "mavlink", "--mavlink",
                             f"udpin:127.0.0.1:{udp_port}", "--port", str(http_port), "--viser-port", "0",
                             "--mavlink-id", "42/191", "--data-dir", str(tmp_path / "var")], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT,
                            text=True)
    try:
        def health() -> Any:
            try:
                return httpx.get(f"http://127.0.0.1:{http_port}/api/health", timeout=2.0).json()
            except httpx.HTTPError:
                return None
        h = _wait(health, 30.0, 0.2)
        assert h["link"] == "mavlink" and h["vehicle"]["device"] == f"udpin:127.0.0.1:{udp_port}"
        assert h["vehicle"]["ready"] is False and h["vehicle"]["mavlink_id"] == [42, 191]
    finally:
        proc.terminate()
        out, _ = proc.communicate(timeout=15)
    assert f"link mavlink udpin:127.0.0.1:{udp_port}" in out


VIDEO_SCENARIO = Path(__file__).resolve().parent / "data" / "video_corridor.json"


def _free_port(kind: int) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_serve_with_video_finds_the_target_with_the_uploaded_template(tmp_path: Path) -> None:
    """The whole chain on real pixels: the vehicle renders its camera at 1280x720 and streams
    it; the server runs the template detector with the templates the operator uploaded; the
    mission reaches HANDOFF (the vehicle at x2, five frames per simulated second)."""
    udp, video_port = _free_port(socket.SOCK_DGRAM), _free_port(socket.SOCK_DGRAM)
    tpl = tmp_path / "templates"
    proc = subprocess.Popen([sys.executable, "-m", "auslun_core.cli", "sim-vehicle", "--scenario", str(VIDEO_SCENARIO),
                             "--seed", "3", "--udp", f"127.0.0.1:{udp}", "--speed", "2", "--video",
                             f"udp://127.0.0.1:{video_port}", "--write-templates", str(tpl), "--duration", "400"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    settings = Settings(data_dir=tmp_path / "var", link="mavlink", mavlink=f"udpin:127.0.0.1:{udp}",
                        video="auto", viser_port=0, scene=False)  # the URI from VIDEO_STREAM_INFORMATION
    try:
        with TestClient(create_app(settings)) as c:
            hdr = {"Authorization": f"Bearer {c.app.state.token}"}
            mission = json.loads((CASES / "corridor.json").read_text())
            mid = c.post("/api/missions", json={"mission": mission}, headers=hdr).json()["id"]
            _wait(lambda: c.get("/api/health").json()["vehicle"]["ready"], 60.0, 0.2)
            r = c.post("/api/runs", json={"mission_id": mid}, headers=hdr)
            assert r.status_code == 409 and "no target and no usv template" in r.json()["detail"]
            for ident in ("target", "usv"):  # what `sim-vehicle --write-templates` wrote: the operator's images
                files = {"file": (f"{ident}.png", (tpl / f"{ident}.png").read_bytes(), "image/png")}
                assert c.put(f"/api/missions/{mid}/templates/{ident}", files=files, headers=hdr).status_code == 200
            r = c.post("/api/runs", json={"mission_id": mid, "scenario": {"duration_s": 900}}, headers=hdr)
            assert r.status_code == 201, r.text
            rid = r.json()["id"]
            run = _wait(lambda: (lambda j: j if j["status"] != "running" else None)(c.get(f"/api/runs/{rid}").json()),
                        300.0, 1.0)
            video = c.get("/api/health").json()["vehicle"]["video"]
            got = c.get(f"/api/runs/{rid}/video.ts")
            assert got.status_code == 200 and got.headers["content-type"] == "video/mp2t"
    finally:
        proc.terminate()
        _, err = proc.communicate(timeout=15)
    assert run["outcome"] == "handoff", (run["modes"], err[-2000:])
    # MPEG-TS over UDP: a loaded machine may lose a datagram now and then (2 of 355 frames in one
    # CI run); the mission must not care, and the loss must stay rare.
    assert video["frames"] > 100 and video["decode_errors"] <= max(3, video["frames"] // 50), video
    assert video["wanted"] == "auto"
    assert video["uri"] == f"udp://127.0.0.1:{video_port}" and video["timing"] == "sei" and video["latency_measured"]
    assert video["detector"]["frames_processed"] > 100
    est = run["summary"]["estimator"]["target"]
    assert est["bearing_range"] >= 10  # confirmed on laser ranges of what the template detector found
    # the run's video as received, beside its tlog: ffprobe reads it, about as long as the run
    ts = tmp_path / "var" / "runs" / f"{rid}.ts"
    assert got.content == ts.read_bytes() and len(got.content) <= settings.record_video_mb * 1e6
    probe = subprocess.run(["ffprobe", "-v", "error", "-show_streams", "-show_format", "-of", "json", str(ts)],
                           capture_output=True, text=True, timeout=60, check=True)
    doc = json.loads(probe.stdout)
    (stream,) = doc["streams"]
    assert stream["codec_name"] == "h264" and doc["format"]["format_name"] == "mpegts"
    wall_s = run["ended_at"] - run["started_at"]
    print(f"video recording: {ts.stat().st_size / 1e6:.1f} MB, {float(doc['format']['duration']):.1f} s of video "
          f"for a run of {wall_s:.1f} s wall")
    assert 0.5 * wall_s <= float(doc["format"]["duration"]) <= wall_s + 5
    # the replay of a video run: the template detector's output from the tlog's step records
    _check_replay(tmp_path / "var" / "runs" / f"{rid}.tlog", run["modes"], "video")

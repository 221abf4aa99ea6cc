"""The reliability evidence on real server processes, on loopback, bounded for CI (the full
figures are the benches': ``auslun bench crash --kills 20``, ``bench soak`` for an hour of
mission time, ``bench fuzz`` with 100,000 packets; README "Reliability").

* crash loop: 5 SIGKILLs at random moments of runs (seed 1); every restart passes
  ``PRAGMA integrity_check`` and keeps every acknowledged mission and finished run;
* soak: 2 min of mission time at x20 with 10 viewers of the state stream; every lost message is
  one the server counted, no event is lost, and the figures are printed;
* fuzz: 5,000 random and mutated MAVLink packets mid-run, 100 corrupted H.264 access units into
  the video input, a data directory that fills up mid-run (a tmpfs in a private mount namespace
  where this machine allows one, and a file-size limit, which works everywhere).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from auslun_core.cli.bench.crash import bench_crash
from auslun_core.cli.bench.fuzz import disk_methods, fuzz_disk, fuzz_mavlink, fuzz_video
from auslun_core.cli.bench.soak import bench_soak

pytestmark = pytest.mark.slow


def _show(name: str, res: dict) -> None:
    print(f"\n{name}: " + json.dumps({k: v for k, v in res.items() if k not in ("cycles",)}, default=str))


def test_crash_loop_restarts_clean_and_loses_nothing(tmp_path: Path) -> None:
    res = bench_crash(kills=5, seed=1, speed=50.0, work_dir=tmp_path, kill_window_s=(0.3, 4.0))
    _show("crash loop", res)
    assert res["integrity_ok"] == 5, [c["integrity"] for c in res["cycles"]]
    assert res["lost_or_changed"] == 0 and res["clean_restarts"] == 5, res["cycles"]
    assert res["missions_acknowledged"] > 0 and res["runs_started"] >= 5
    # some kills came mid-run: those runs are marked, not left running; one run at most per kill
    # (a kill may cut a start after the run was stored and before its answer came: not counted started)
    assert 1 <= res["runs_interrupted"] <= 5


def test_soak_loses_nothing_it_does_not_count(tmp_path: Path) -> None:
    res = bench_soak(mission_time_s=120.0, speed=20.0, viewers=10, work_dir=tmp_path)
    _show("soak", res)
    assert res["mission_time_s"] >= 120.0 and res["viewer_errors"] == []
    assert res["messages_received"] >= 10 * 30  # 10 viewers, ~6 s at 10 Hz
    assert res["unexplained_lost"] == 0 and res["out_of_order"] == 0  # every lost state is a counted replacement
    assert res["messages_lost"] <= 0.01 * res["messages_received"]  # the goal is 0, a loaded machine may cost a few
    assert res["events_stored"] > 0 and res["events_lost"] == 0 and res["events_unstored"] == 0
    assert res["storage"]["failed_writes"] == 0 and res["storage"]["pending_writes"] == 0


def test_mavlink_fuzz_mid_run_the_link_works_again(tmp_path: Path) -> None:
    res = fuzz_mavlink(tmp_path, packets=5000, rate_hz=5000.0, seed=1)
    _show("mavlink fuzz", res)
    assert res["server_alive"] and res["server_exit_code"] in (0, -15) and res["log_tracebacks"] == 0
    assert res["link_errors"]["bad_data"] > 1000 and res["link_errors"]["handler_errors"] == 0
    assert res["run_running_after_fuzz"] and res["link_works_after_s"] is not None, res["link_check"]
    assert res["link_works_after_s"] < 3.0  # goal 1 s, printed above
    assert res["run_status"] == "completed" and res["run_outcome"] == "handoff", res["run_modes"]


def test_corrupted_h264_is_counted_and_the_video_comes_back(tmp_path: Path) -> None:
    res = fuzz_video(tmp_path, packets=100, seed=1)
    _show("video fuzz", res)
    c = res["counters"]
    assert res["server_alive"] and res["server_exit_code"] in (0, -15) and res["log_tracebacks"] == 0
    assert c["decode_errors"] + c["corrupt_frames"] + c["frames_lost"] > 0 and res["log_video_warnings"] >= 1
    assert res["frames_clean_before"] > 0 and res["frames_clean_after"] >= 10
    assert res["video_works_after_s"] is not None and res["video_works_after_s"] < 3.0


@pytest.mark.parametrize("method", ["tmpfs", "rlimit"])
def test_a_full_disk_stops_the_run_and_the_server_says_why(tmp_path: Path, method: str) -> None:
    if method not in disk_methods():
        pytest.skip(f"{method}: no private mount namespace with a tmpfs here (unshare refused); rlimit runs")
    res = fuzz_disk(tmp_path, method)
    _show(f"disk full ({method})", res)
    assert res["server_alive"] and res["log_tracebacks"] == 0
    assert res["run_status_live"] == "aborted" and res["run_mode_live"] == "ABORTED"
    assert res["storage_event"] is not None and res["storage_event"].startswith("storage failed")
    assert res["health_http"] == 200 and res["health_status"] == "degraded" and res["storage"]["failed_writes"] >= 1
    assert res["save_when_full_http"] == 503 and res["save_when_full_detail"].startswith("storage: ")
    assert res["read_when_full_http"] == 200 and res["log_storage_errors"] >= 1
    if method == "tmpfs":
        assert "disk is full" in res["storage_event"]
        assert res["save_after_free_http"] == 201 and res["writes_ok_after_free"] is True
        assert res["run_stored_status_after_free"] == "aborted"


@pytest.mark.parametrize(("argv", "flag"), [
    (["crash", "--kills", "0"], "--kills"), (["crash", "--speed", "0"], "--speed"),
    (["soak", "--mission-time", "-1"], "--mission-time"), (["soak", "--viewers", "0"], "--viewers"),
    (["fuzz", "--parts", "mavlink,disco"], "--parts"), (["fuzz", "--rate", "0"], "--rate"),
    (["fuzz", "--packets", "0"], "--packets"),
])
def test_the_benches_refuse_bad_flags_naming_them(capsys: pytest.CaptureFixture[str], argv: list[str],
                                                  flag: str) -> None:
    from auslun_core.cli import main

    assert main(["bench", *argv]) == 2
    assert flag in capsys.readouterr().err

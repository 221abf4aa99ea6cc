"""``auslun replay`` as a user meets it on bad input: exit code 2 and a message naming the file or
what is missing (the replay of real runs is in test_serve_mavlink.py)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from auslun_core.cli import main
from auslun_core.drivers.mavlink import mavlink
from auslun_core.drivers.mavlink.replay import RunManifest
from auslun_core.drivers.mavlink.tlog import tlog_record

T0 = 1_700_000_000.0


def _run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def _manifest(path: Path, **kw: Any) -> Path:
    doc = RunManifest(run_id="0123456789ab", scenario={"mission": "corridor", "target": "random"}, seed=3,
                      started_unix_s=T0 + 1.0, gcs_id=(250, 190)).to_dict()
    doc.update(kw)
    path.write_text(json.dumps(doc))
    return path


def _heartbeats(path: Path, n: int) -> Path:
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    recs = []
    for k in range(n):
        msg = mav.heartbeat_encode(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_GENERIC, 0, 0, 4)
        recs.append(tlog_record(T0 + k, msg.pack(mav)))
    path.write_bytes(b"".join(recs))
    return path


def test_a_missing_file_or_manifest_exits_2_naming_it(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = _run(capsys, "replay", str(tmp_path / "nope.tlog"))
    assert code == 2 and "nope.tlog: no such file" in err
    tlog = _heartbeats(tmp_path / "run.tlog", 3)
    code, _, err = _run(capsys, "replay", str(tlog), "--no-progress")
    assert code == 2 and "no run manifest beside it (run.json)" in err and "--run" in err
    code, _, err = _run(capsys, "replay", str(tlog), "--run", str(tmp_path / "other.json"), "--no-progress")
    assert code == 2 and "--run: no such file" in err


def test_a_bad_manifest_or_a_file_that_is_no_tlog_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    tlog = _heartbeats(tmp_path / "run.tlog", 3)
    (tmp_path / "run.json").write_text("{not json")
    code, _, err = _run(capsys, "replay", str(tlog), "--no-progress")
    assert code == 2 and "run.json: not a run manifest" in err
    _manifest(tmp_path / "run.json", detections="radar")
    code, _, err = _run(capsys, "replay", str(tlog), "--no-progress")
    assert code == 2 and "detections: must be one of onboard, video" in err
    _manifest(tmp_path / "run.json", scenario={"mission": "corridor", "duration_s": -1})
    code, _, err = _run(capsys, "replay", str(tlog), "--no-progress")
    assert code == 2 and "scenario.duration_s" in err
    junk = tmp_path / "junk.tlog"
    junk.write_bytes(b"this is a text file, not a telemetry log\n" * 20)
    _manifest(tmp_path / "junk.json")
    code, _, err = _run(capsys, "replay", str(junk), "--no-progress")
    assert code == 2 and "no MAVLink record in it" in err


def test_a_tlog_without_frames_replays_to_nothing_and_says_so(tmp_path: Path,
                                                             capsys: pytest.CaptureFixture[str]) -> None:
    tlog = _heartbeats(tmp_path / "run.tlog", 4)
    _manifest(tmp_path / "run.json")
    code, out, _ = _run(capsys, "replay", str(tlog), "--json", "--no-progress")
    doc = json.loads(out)
    assert code == 0 and doc["frames"] == 0 and [m["mode"] for m in doc["modes"]] == ["IDLE"]
    assert doc["replay"]["records"] == {"received": 4, "sent": 0, "local": 0} and not doc["replay"]["ended"]
    assert doc["replay"]["tlog_span_s"] == pytest.approx(3.0)
    code, out, _ = _run(capsys, "replay", str(tlog), "--no-progress")
    assert code == 0 and "4 packets received" in out and "nothing was stepped" in out

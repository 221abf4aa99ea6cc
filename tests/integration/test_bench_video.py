"""``auslun bench video`` on a short run: its figures exist, are in range, and bad flags exit 2."""

from __future__ import annotations

import json
import subprocess
import sys


def _bench(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "auslun_core.cli", "bench", "video", *args], capture_output=True,
                          text=True, timeout=240, check=False)


def test_bench_video_prints_decode_rate_stage_latencies_and_pairing_error() -> None:
    res = _bench("--frames", "16", "--width", "640", "--duration", "3", "--json")
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    assert doc["size"] == [640, 360] and "Python" in doc["machine"]
    assert doc["decode"]["decode_fps"] > 30.0  # 640x360 on one thread: hundreds on either CPU
    assert doc["frames"] >= 10 and doc["source"]["timing"] == "sei" and doc["source"]["decode_errors"] == 0
    lat = doc["capture_to_detection_ms"]
    assert 0.0 < lat["p50"] <= lat["p99"] < 2000.0
    st = doc["stages_ms"]
    assert st["encode_mean"] > 0 and st["decode_p50"] > 0 and st["detect_p50"] > 0
    assert doc["pairing"]["sei_max_us"] <= 1.0  # the stamp's own rounding
    for flag, value in [("--bitrate", "5"), ("--rate", "0"), ("--width", "641"), ("--frames", "3")]:
        bad = _bench(flag, value)
        assert bad.returncode == 2 and flag in bad.stderr, bad.stderr

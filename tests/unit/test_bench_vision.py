"""``auslun bench vision``: the H.264 round trip of the scenes, the figures' keys, the table, the
command line (``--codec``, ``--bitrate``, ``--json``)."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import pytest

from auslun_core.cli import main
from auslun_core.cli.bench import vision
from auslun_core.cli.bench.vision import bench_frames, cpu_name, format_table, vision_benchmark
from auslun_core.drivers.vehicle_sim import FrameRenderer


def _psnr_db(a: np.ndarray, b: np.ndarray) -> float:
    mse = float(np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2))
    return 10.0 * np.log10(255.0**2 / max(mse, 1e-12))


def test_codec_round_trip_keeps_the_scenes_and_their_truth() -> None:
    plain = bench_frames(FrameRenderer(rng=np.random.default_rng(3)), np.random.default_rng(4), 0.1, 2)
    coded = bench_frames(FrameRenderer(rng=np.random.default_rng(3)), np.random.default_rng(4), 0.1, 2,
                         codec="h264", bitrate_bps=2_000_000)
    assert len(plain) == len(coded) == 4
    assert [f.target_index is None for f in coded] == [False, True, False, True]
    for p, c in zip(plain, coded, strict=True):
        assert p.truth == c.truth and p.target_index == c.target_index  # the same draws
        assert c.image.shape == p.image.shape and c.image.dtype == np.uint8
        assert not np.array_equal(c.image, p.image)
        assert 25.0 < _psnr_db(p.image, c.image) < 45.0  # lossy at 2 Mbit/s, not garbage


def test_benchmark_reports_codec_cpu_and_rates() -> None:
    result = vision_benchmark(np.random.default_rng(5), frames_per_width=1, widths=(0.2,), codec="h264")
    assert result["codec"] == "h264" and result["bitrate_bps"] == 2_000_000
    assert result["cpu"] == cpu_name() and "cores" in result["cpu"]
    row = result["rows"][0]
    assert row["frames_with_target"] + row["frames_without_target"] == 2
    s = result["summary"]
    assert {"detection_rate_min", "false_alarm_rate", "identity_confusion_rate", "fps_full", "fps_roi"} <= s.keys()
    assert s["fps_full"] > 0 and s["fps_roi"] > 0
    table = format_table(result)
    assert "H264 at 2 Mbit/s" in table and "cpu:" in table and "one OpenCV thread" in table
    with pytest.raises(ValueError, match="codec"):
        vision_benchmark(np.random.default_rng(5), frames_per_width=1, widths=(0.2,), codec="vp9")


def test_cli_codec_none_and_json(capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[dict[str, Any]] = []

    def one_width(rng: np.random.Generator, **kwargs: Any) -> dict[str, Any]:
        calls.append(kwargs)
        return vision_benchmark(rng, widths=(0.2,), **kwargs)

    monkeypatch.setattr(vision, "vision_benchmark", one_width)
    assert main(["bench", "vision", "--frames", "1", "--codec", "none", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["codec"] is None and doc["bitrate_bps"] is None and len(doc["rows"]) == 1
    assert main(["bench", "vision", "--frames", "1", "--bitrate", "1e6"]) == 0
    assert "H264 at 1 Mbit/s" in capsys.readouterr().out  # h264 by default
    assert calls == [{"frames_per_width": 1, "codec": None, "bitrate_bps": 2_000_000},
                     {"frames_per_width": 1, "codec": "h264", "bitrate_bps": 1_000_000}]


def test_cli_help_and_bad_bitrate(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["bench", "vision", "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert "--codec" in out and "--bitrate" in out and "h264" in out
    with pytest.raises(SystemExit) as exc:
        main(["bench", "vision", "--bitrate", "fast"])
    assert exc.value.code == 2
    assert "--bitrate" in capsys.readouterr().err

"""The ``auslun`` command as a user meets it: tables, JSON, figures, exit codes."""

import json
import os
import subprocess
import sys

import pytest

from auslun_core.cli import main


def run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_plan_table_names_rings_and_totals(capsys):
    code, out, _ = run(capsys, "plan", "corridor", "--baseline")
    assert code == 0
    assert "ring" in out and "total" in out and "fixed-sector baseline" in out
    assert "AUSLUN vs baseline" in out


def test_plan_json_has_the_documented_keys(capsys):
    code, out, _ = run(capsys, "plan", "yas", "--json", "--baseline")
    assert code == 0
    doc = json.loads(out)
    for key in ("rings", "scan_time_s", "reposition_time_s", "total_time_s", "coverage_fraction",
                "undetectable_fraction", "redundant_area_m2", "warnings"):
        assert key in doc and key in doc["baseline"]
    ring = doc["rings"][0]
    assert {"pitch_deg", "hfov_deg", "range_m", "sweeps", "sweep_rate_deg_s", "time_s"} <= ring.keys()
    assert doc["total_time_s"] < doc["baseline"]["total_time_s"]
    assert doc["coverage_fraction"] >= 0.999
    total = sum(r["time_s"] for r in doc["rings"])
    assert abs(total - doc["scan_time_s"]) < 1e-9


def test_plot_writes_a_png(tmp_path, capsys):
    png = tmp_path / "plan.png"
    code, out, _ = run(capsys, "plan", "corridor", "--plot", str(png))
    assert code == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert png.stat().st_size > 10_000


@pytest.mark.parametrize(("body", "field"), [
    ({"polygon": [[0, 0], [1, 1]]}, "polygon"),
    ({"polygon": [[100, 0], [200, 100], [200, 0], [100, 100]]}, "polygon"),
    ({"polygon": [[100, 0], [200, 0], [200, 100]], "uav": {"x": 0, "y": 0, "z": -1}}, "uav.z"),
    ({"polygon": [[-100, -10], [-200, -10], [-200, 10], [-100, 10]]}, "polygon"),
    ({"polygon": [[100, 0], [200, 0], [200, 100]], "search": {"ring_overlap": 2}}, "search.ring_overlap"),
])
def test_bad_mission_exits_2_naming_the_field(tmp_path, capsys, body, field):
    f = tmp_path / "m.json"
    f.write_text(json.dumps(body))
    code, out, err = run(capsys, "plan", str(f))
    assert code == 2
    assert err.startswith(f"error: {field}:")
    assert "Traceback" not in err and out == ""


def test_nan_in_a_file_is_rejected(tmp_path, capsys):
    f = tmp_path / "m.json"
    f.write_text('{"polygon": [[100, 0], [NaN, 0], [200, 100]]}')
    code, _, err = run(capsys, "plan", str(f))
    assert code == 2 and "polygon[1]" in err


def test_missing_and_malformed_files(tmp_path, capsys):
    code, _, err = run(capsys, "plan", str(tmp_path / "nope.json"))
    assert code == 2 and err.startswith("error: file:")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    code, _, err = run(capsys, "plan", str(bad))
    assert code == 2 and "not valid JSON" in err


def test_bench_plan_json(capsys):
    code, out, _ = run(capsys, "bench", "plan", "corridor", "--repeat", "2", "--metrics-repeat", "1",
                       "--json", "--no-progress")
    assert code == 0
    doc = json.loads(out)
    row = doc["rows"][0]
    assert row["case"] == "corridor" and row["plan_ms"] > 0 and row["metrics_ms"] > 0
    assert row["total_time_s"] < row["baseline_total_time_s"]
    assert "cores" in doc["machine"]


def test_bench_markdown_table(capsys):
    code, out, _ = run(capsys, "bench", "plan", "corridor", "--repeat", "1", "--metrics-repeat", "1",
                       "--markdown", "--no-progress")
    assert code == 0
    assert out.startswith("| Case |") and "Coastal corridor" in out and "Machine:" in out


def test_console_script_help_and_usage_errors():
    exe = [sys.executable, "-m", "auslun_core.cli"]
    r = subprocess.run([*exe, "--help"], capture_output=True, text=True, check=False)
    assert r.returncode == 0 and "plan" in r.stdout and "bench" in r.stdout
    r = subprocess.run([*exe, "plan", "--help"], capture_output=True, text=True, check=False)
    assert r.returncode == 0 and "--baseline" in r.stdout and "--json" in r.stdout
    r = subprocess.run([*exe, "plan"], capture_output=True, text=True, check=False)
    assert r.returncode == 2 and "mission" in r.stderr
    r = subprocess.run([*exe, "bench", "plan", "--repeat", "0"], capture_output=True, text=True, check=False)
    assert r.returncode == 2 and "--repeat" in r.stderr


def test_bench_link_refuses_a_bad_speed_and_has_help(capsys):
    code, out, err = run(capsys, "bench", "link", "--speed", "0")
    assert code == 2 and "--speed" in err
    code, out, err = run(capsys, "bench", "link", "--video-speed", "-1")
    assert code == 2 and "--video-speed" in err
    with pytest.raises(SystemExit) as exc:
        main(["bench", "link", "--help"])
    assert exc.value.code == 0 and "rendered" in capsys.readouterr().out


def test_simulate_does_not_import_the_benchmarks_video_stack():
    """``auslun simulate``, run hundreds of times by campaigns, builds no benchmark parser and so
    imports neither PyAV nor the vision benchmark; ``auslun bench ...`` still has them all."""
    code = ("import sys\nfrom auslun_core.cli import main\ntry:\n    main(['simulate', '--help'])\n"
            "except SystemExit:\n    pass\nprint('av' in sys.modules, 'auslun_core.cli.bench.vision' in sys.modules)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert r.returncode == 0 and "--scenario" in r.stdout
    assert r.stdout.strip().splitlines()[-1] == "False False"
    r = subprocess.run([sys.executable, "-m", "auslun_core.cli", "bench", "vision", "--help"],
                       capture_output=True, text=True, check=False)
    assert r.returncode == 0 and "--codec" in r.stdout


def test_bench_mission_splits_start_up_from_the_mission_loop(capsys):
    code, out, _ = run(capsys, "bench", "mission", "corridor", "--repeat", "1", "--json")
    assert code == 0
    doc = json.loads(out)
    row = doc["rows"][0]
    assert row["scenario"] == "corridor" and row["mission_time_s"] > 60.0
    # both are measured (one repeat on a loaded machine may even order them the other way: figures, not a test)
    assert row["startup_s"] > 0.0 and row["wall_s"] > 0.0
    assert row["loop_s"] == pytest.approx(row["wall_s"] - row["startup_s"])
    assert doc["bytecode_cached"] is (not os.environ.get("PYTHONDONTWRITEBYTECODE"))
    assert doc["machine"]

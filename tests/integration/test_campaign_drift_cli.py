"""``--target-drift`` of ``auslun campaign`` and ``auslun simulate``: the setting in the summary,
each run's drawn target velocity, the flag's checks and help."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from auslun_core.cli import main
from auslun_core.sim.campaign import RunSpec, campaign_specs, run_one
from auslun_core.sim.scenario import load_scenario


def run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_campaign_with_target_drift_reports_the_setting_and_each_draw(capsys, tmp_path):
    results = tmp_path / "runs.jsonl"
    code, out, _ = run(capsys, "campaign", "--scenario", "corridor", "--runs", "2", "--workers", "1",
                       "--target-drift", "0.8", "--json", "--no-progress", "--results", str(results))
    assert code == 0
    doc = json.loads(out)
    assert doc["runs"] == 2 and doc["target_drift_m_s"] == 0.8
    runs = [json.loads(line) for line in results.read_text().splitlines()]
    assert [r["seed"] for r in runs] == [1, 2]
    velocities = [tuple(r["target_velocity_m_s"]) for r in runs]
    for seed, r, v in zip((1, 2), runs, velocities, strict=True):
        assert r["target_drift_m_s"] == 0.8
        assert 0.0 < math.hypot(*v) <= 0.8
        drawn = load_scenario("corridor", np.random.default_rng([seed, 1]), target_drift_m_s=0.8)
        assert v == drawn.target_velocity_m_s  # what that seed drew
    assert velocities[0] != velocities[1]


def test_campaign_text_output_names_the_drift(capsys):
    code, out, _ = run(capsys, "campaign", "--scenario", "corridor", "--runs", "1", "--workers", "1",
                       "--target-drift", "0.5", "--no-progress")
    assert code == 0 and "target drift" in out and "[0, 0.5] m/s" in out


def test_stationary_campaign_records_no_drift():
    spec = campaign_specs("corridor", 1, base_seed=3)[0]
    assert spec.target_drift_m_s is None
    r = run_one(spec)
    assert r["target_drift_m_s"] is None and r["target_velocity_m_s"] == [0.0, 0.0]
    assert campaign_specs("corridor", 2, target_drift_m_s=1.0) == [
        RunSpec("corridor", 1, 20.0, target_drift_m_s=1.0), RunSpec("corridor", 2, 20.0, target_drift_m_s=1.0)]


def test_simulate_with_target_drift(capsys):
    code, out, _ = run(capsys, "simulate", "--scenario", "corridor", "--seed", "2", "--target-drift", "0.6", "--json")
    assert code == 0
    doc = json.loads(out)
    drawn = load_scenario("corridor", np.random.default_rng([2, 1]), target_drift_m_s=0.6)
    assert doc["target_drift_m_s"] == 0.6
    assert tuple(doc["target_velocity_m_s"]) == drawn.target_velocity_m_s
    assert 0.0 < math.hypot(*doc["target_velocity_m_s"]) <= 0.6


@pytest.mark.parametrize("command", ["campaign", "simulate"])
@pytest.mark.parametrize("value", ["-0.5", "nan", "inf", "7"])
def test_a_bad_target_drift_exits_2_naming_the_flag(capsys, command, value):
    extra = ["--runs", "1", "--no-progress"] if command == "campaign" else []
    code, out, err = run(capsys, command, "--scenario", "corridor", "--target-drift", value, *extra)
    assert code == 2
    assert "--target-drift" in err and out == ""


@pytest.mark.parametrize("command", ["campaign", "simulate"])
def test_help_gives_the_unit(capsys, command):
    with pytest.raises(SystemExit) as exc:
        main([command, "--help"])
    assert exc.value.code == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "--target-drift MAX" in out
    help_text = out[out.index("--target-drift MAX the target drifts"):]
    assert "[0, MAX] m/s" in help_text[:200]

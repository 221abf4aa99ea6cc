"""The closed mission loop in the simulated world: nominal missions, determinism, faults,
campaign statistics and the commands."""

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from auslun_core.cli import main
from auslun_core.cli.campaign_exec import run_campaign
from auslun_core.sim.campaign import summarise, wilson_interval
from auslun_core.sim.runner import Simulator, run_mission
from auslun_core.sim.scenario import load_scenario
from auslun_core.supervision.modes import Mode, OperatorCommand, OperatorKind


def scenario(name, seed):
    return load_scenario(name, rng=np.random.default_rng([seed, 1]))


@pytest.mark.parametrize("name", ["yas", "corridor", "bay"])
def test_nominal_mission_reaches_handoff(name):
    res = run_mission(scenario(name, 3), 3)
    assert res.outcome == "handoff", res.modes
    modes = [m["mode"] for m in res.modes]
    for mode in ("SEARCH", "TRACK_TARGET", "CONFIRM", "ACQUIRE_USV", "GUIDE", "HANDOFF", "DONE"):
        assert mode in modes
    assert modes.index("SEARCH") < modes.index("CONFIRM") < modes.index("GUIDE") < modes.index("HANDOFF")
    assert res.target_error_m is not None and res.target_error_m < 10.0
    assert res.min_usv_target_distance_m <= 50.0 + 3 * 5  # the LiDAR range, plus the last second's travel
    assert res.time_to_handoff_s is not None and res.time_to_handoff_s < res.sim_time_s + 1e-9
    assert res.estimator["target"]["bearing_range"] >= 10


def test_same_seed_same_event_stream():
    a = run_mission(scenario("corridor", 5), 5)
    b = run_mission(scenario("corridor", 5), 5)
    assert a.events == b.events and a.to_dict() == b.to_dict()
    c = run_mission(scenario("corridor", 6), 6)
    assert c.events != a.events


def test_forced_visual_loss_recovers_and_returns_to_guide():
    res = run_mission(scenario("yas", 2), 2, recovery_test_after_guide_s=15.0, recovery_test_duration_s=8.0)
    assert res.outcome == "handoff"
    assert len(res.recoveries) >= 1
    rec = res.recoveries[0]
    assert rec["success"] is True and rec["t_end"] > rec["t_start"]
    kinds = [e["kind"] for e in res.events]
    assert "recovery_test" in kinds
    i = [m["mode"] for m in res.modes].index("RECOVER_USV")
    assert res.modes[i + 1]["mode"] == "GUIDE"


def test_faults_do_not_crash_the_loop_and_show_in_the_record(tmp_path):
    spec = {
        "mission": "corridor",
        "target": "random",
        "faults": [
            {"kind": "detector_dropout", "t_start_s": 5.0, "duration_s": 6.0},
            {"kind": "laser_no_return", "t_start_s": 0.0, "duration_s": 60.0},
            {"kind": "datalink_gap", "t_start_s": 90.0, "duration_s": 20.0},
            {"kind": "outlier_bearing", "t_start_s": 100.0, "duration_s": 3.0},
            {"kind": "visual_loss", "t_start_s": 120.0, "duration_s": 10.0},
        ],
        "duration_s": 900.0,
    }
    f = tmp_path / "faulty.json"
    f.write_text(json.dumps(spec))
    sc = load_scenario(str(f), rng=np.random.default_rng(4))
    res = run_mission(sc, 4)
    assert res.outcome in ("handoff", "timeout")
    # the laser was blind for a minute: the target cannot be confirmed before 60 s
    confirm = [m for m in res.modes if m["mode"] == "ACQUIRE_USV"]
    assert confirm and confirm[0]["t"] >= 60.0
    assert res.estimator["target"]["rejected"], "gated-out frames are counted"


def test_wilson_interval_hand_values():
    lo, hi = wilson_interval(95, 100)
    assert math.isclose(lo, 0.8882, abs_tol=5e-4) and math.isclose(hi, 0.9785, abs_tol=5e-4)
    assert wilson_interval(0, 10)[0] == 0.0 and math.isclose(wilson_interval(10, 10)[1], 1.0)
    assert math.isclose(wilson_interval(10, 10)[0], 0.7225, abs_tol=5e-4)


def test_campaign_is_the_same_whatever_the_worker_count():
    s1, r1 = run_campaign("corridor", 4, base_seed=11, workers=1)
    s2, r2 = run_campaign("corridor", 4, base_seed=11, workers=2)
    assert s1 == s2
    assert [r["seed"] for r in r2] == [11, 12, 13, 14]
    assert [r["events"] for r in r1] == [r["events"] for r in r2]
    assert s1["runs"] == 4 and 0.0 <= s1["completion_rate"] <= 1.0
    assert s1 == summarise(r1)


def test_simulate_and_campaign_commands(capsys, tmp_path):
    log = tmp_path / "events.jsonl"
    png = tmp_path / "mission.png"
    assert main(["simulate", "--scenario", "corridor", "--seed", "2", "--json", "--log", str(log),
                 "--plot", str(png)]) == 0
    doc = json.loads(capsys.readouterr().out)
    for key in ("outcome", "time_to_handoff_s", "target_error_m", "min_usv_target_distance_m", "modes",
                "recoveries", "estimator"):
        assert key in doc
    assert doc["estimator"]["target"]["accepted"] > 0 and "rejected" in doc["estimator"]["usv"]
    assert log.read_text().count("\n") >= len(doc["modes"]) - 1
    assert png.read_bytes()[:4] == b"\x89PNG"
    assert main(["campaign", "--scenario", "corridor", "--runs", "2", "--workers", "1", "--json",
                 "--no-progress"]) == 0
    doc = json.loads(capsys.readouterr().out)
    for key in ("runs", "completion_rate", "completion_ci95", "recovery_success_rate", "time_to_handoff_s",
                "target_error_m"):
        assert key in doc
    assert set(doc["time_to_handoff_s"]) == {"median", "p95"} and set(doc["target_error_m"]) == {"mean", "p95"}


def test_bad_scenario_exits_2(capsys, tmp_path):
    f = tmp_path / "bad.json"
    f.write_text(json.dumps({"mission": "yas", "faults": [{"kind": "meteor", "t_start_s": 1, "duration_s": 1}]}))
    assert main(["simulate", "--scenario", str(f)]) == 2
    err = capsys.readouterr().err
    assert "faults[0].kind" in err
    assert main(["campaign", "--scenario", "nowhere", "--runs", "1"]) == 2


def test_dask_engine_matches_the_local_pool():
    pytest.importorskip("distributed", reason="DASK EXTRA NOT INSTALLED: pip install 'auslun[dask]'")
    local, _ = run_campaign("corridor", 3, base_seed=21, workers=1)
    dask, _ = run_campaign("corridor", 3, base_seed=21, engine="dask")  # a LocalCluster on loopback
    assert dask == local


@pytest.mark.parametrize("follow_command", [True, False])
def test_a_usv_lost_just_after_its_track_restarted_is_found_along_its_last_command(follow_command):
    """Corridor seed 30 (found by the campaign): the USV's track is re-initialised on bearings
    0.6 s before the forced visual loss, so its velocity is still the prior (zero).  The
    recovery's spiral follows the last navigation command instead of that track, and finds the
    USV within seconds; following the standing track, it searched the wrong place for 60 s."""
    sc = load_scenario("corridor", rng=np.random.default_rng([30, 1]))
    sim = Simulator(sc, 30)
    if not follow_command:
        sim.supervisor.params = replace(sim.supervisor.params, recovery_track_speed_sigma_m_s=math.inf)
    test_at = None  # the campaign's forced visual loss: 8 s, 20 s after GUIDE starts
    while not sim.done:
        if test_at is None and sim.supervisor.mode is Mode.GUIDE:
            test_at = sim.t_s + sim.dt_s + 20.0
        if test_at is not None and test_at <= sim.t_s + sim.dt_s < test_at + sim.dt_s:
            sim.command(OperatorCommand(OperatorKind.RECOVERY_TEST, 8.0))
        sim.tick()
    res = sim.result()
    first = res.recoveries[0]
    said = [e for e in res.events if e["kind"] == "recovery" and "last navigation command" in str(e.get("reason"))]
    if follow_command:
        assert first["success"] and first["t_end"] - first["t_start"] < 10.0 and said
    else:
        assert not first["success"] and not said

"""Moving targets in the closed mission loop: a drifting target is handed off through revisits
and intercept guidance; without revisits the same mission is not; sightings of the target in
GUIDE add bearings between revisits; revisits keep out of the
operator's recovery test; the record reports what they cost."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from auslun_core.sim.runner import Simulator, run_mission
from auslun_core.sim.scenario import load_scenario, scenario_from_dict
from auslun_core.supervision.modes import Mode, OperatorCommand, OperatorKind
from auslun_core.supervision.revisit import RevisitParams
from auslun_core.supervision.run import MissionResult
from auslun_core.supervision.supervisor import Supervisor

#: the case that timed out on every seed before: Yas, a target adrift at 0.5 m/s, five other vessels
DRIFT = {"name": "yas, drifting target", "mission": "yas", "target": {"x": 600, "y": 300, "vx": 0.4, "vy": 0.3},
         "traffic": {"count": 5}, "duration_s": 1200}


def drifting(seed: int):
    return scenario_from_dict(DRIFT, rng=np.random.default_rng([seed, 1]))


@pytest.mark.parametrize("seed", [1, 2])
def test_a_drifting_target_is_handed_off_through_revisits(seed):
    res = run_mission(drifting(seed), seed)
    assert res.outcome == "handoff", res.modes
    modes = [m["mode"] for m in res.modes]
    assert "REVISIT_TARGET" in modes and modes.index("GUIDE") < modes.index("REVISIT_TARGET")
    updated = [r for r in res.revisits if r["outcome"] == "updated"]
    assert updated and all(r["updates"] >= 1 and r["usv_out_of_view_s"] > 0 for r in updated)
    assert res.target_error_m is not None and res.target_error_m < 15.0
    assert res.min_usv_target_distance_m <= 50.0 + 15.0
    # every revisit is an event with its reason, and one with its outcome
    starts = [e for e in res.events if e["kind"] == "revisit" and e["reason"].startswith("revisit: ")]
    ends = [e for e in res.events if e["kind"] == "revisit" and "outcome" in e]
    assert len(starts) == len(res.revisits) and len(ends) >= len(updated)


def _without(seed: int = 1, **params: object) -> tuple[MissionResult, Supervisor]:
    sim = Simulator(drifting(seed), seed)
    sup = sim.supervisor
    sup.params = replace(sup.params, **params)  # type: ignore[arg-type]
    while not sim.done:
        sim.tick()
    return sim.result(), sup


def test_without_revisits_the_drifting_target_is_missed():
    # the check can fail: the same mission with the scheduler off guides the USV to where the
    # target was when it was confirmed (sightings in passing need a tight prediction, which only
    # revisits keep)
    res, sup = _without(revisit=RevisitParams(enabled=False))
    assert res.outcome == "timeout" and not res.revisits
    assert res.min_usv_target_distance_m > 50.0 and sup.target_seen_in_passing == 0


def test_sightings_in_passing_add_bearings_between_revisits():
    # the USV approaches along the line of sight: the target is in its view for minutes; its
    # bearings, fused as their mean at each guidance refresh, make the handoff more accurate
    # on average (one seed may go either way: the error at handoff is one draw)
    with_errors, without_errors = [], []
    for seed in range(1, 7):
        sim = Simulator(drifting(seed), seed)
        while not sim.done:
            sim.tick()
        full, sup = sim.result(), sim.supervisor
        off, _ = _without(target_in_passing=False, hold_both_in_view=False, seed=seed)
        assert full.outcome == off.outcome == "handoff"
        assert sup.target_seen_in_passing > 100
        assert full.estimator["target"]["seen_in_passing"] == sup.target_seen_in_passing
        assert full.target_error_m is not None and off.target_error_m is not None
        with_errors.append(full.target_error_m)
        without_errors.append(off.target_error_m)
    assert np.mean(with_errors) < 0.9 * np.mean(without_errors)


def test_no_revisit_starts_while_the_recovery_test_masks_the_usv():
    sc = load_scenario("corridor", rng=np.random.default_rng([7, 1]), target_drift_m_s=1.0)
    sim = Simulator(sc, 7)
    t_test = None
    while not sim.done:
        if t_test is None and sim.supervisor.mode is Mode.GUIDE and sim.t_s > 30.0:
            t_test = sim.t_s
            sim.command(OperatorCommand(OperatorKind.RECOVERY_TEST, 8.0))
        sim.tick()
    res = sim.result()
    assert t_test is not None and res.outcome == "handoff"
    assert not [r for r in res.revisits if t_test + 0.05 < r["t_start"] < t_test + 8.0]
    assert res.recoveries and all(r["success"] for r in res.recoveries)


def test_a_stationary_mission_records_its_revisits():
    res = run_mission(load_scenario("yas", rng=np.random.default_rng([3, 1])), 3, recovery_test_after_guide_s=20.0)
    assert res.outcome == "handoff"
    d = res.to_dict()
    assert d["revisits"] == res.revisits
    for r in res.revisits:
        assert r["t_back"] is not None and r["t_back"] >= r["t_start"]
        assert r["outcome"] in ("updated", "no update", "not found", "interrupted")


@pytest.mark.parametrize("refresh_s", [0.5, 0.0])
def test_the_intercept_command_is_refreshed_at_the_guidance_rate(refresh_s):
    """In GUIDE the USV's command is recomputed every ``guide_refresh_s`` (2 Hz by default; 0:
    every frame), while both tracks fuse every frame."""
    sim = Simulator(drifting(1), 1)
    sup = sim.supervisor
    sup.params = replace(sup.params, guide_refresh_s=refresh_s)
    stamps: list[float] = []
    while not sim.done and len(stamps) < 60:
        sim.tick()
        cmd = sup.usv_command
        if sup.mode is Mode.GUIDE and cmd is not None and (not stamps or cmd.t_s != stamps[-1]):
            stamps.append(cmd.t_s)
    gaps = np.diff(stamps[1:])  # the first one may date from before GUIDE
    assert len(gaps) > 20
    if refresh_s:
        assert gaps.min() >= refresh_s - 1e-6 and np.median(gaps) == pytest.approx(refresh_s, abs=1e-6)
    else:
        assert np.median(gaps) == pytest.approx(0.1, abs=1e-6)


def test_a_turning_target_is_revisited_sooner_after_a_large_correction():
    # a target drifting 0.3-1 m/s in a 0.2 deg/s turn: the revisit that finds it far off its
    # prediction shortens the interval rule (RevisitParams.adaptive_interval), and the next
    # revisit comes before T_revisit; with T_revisit fixed none is shortened.  (Before the
    # target's turning modes the fixed mission was also handed off further from the target;
    # with them both are within 2 m, so the comparison of errors is left to the campaigns.)
    turning = {"mission": "yas", "target": {"drift_m_s": [0.3, 1.0], "turn_deg_s": 0.2}, "traffic": {"count": 5}}
    sc = scenario_from_dict(turning, rng=np.random.default_rng([2, 1]))
    res = run_mission(sc, 2)
    assert res.outcome == "handoff"
    large = [k for k, r in enumerate(res.revisits) if (r["correction_m"] or 0.0) > 20.0]
    assert large, "no revisit found the turning target far off its prediction"
    after = res.revisits[large[0] + 1]
    assert "shortened" in after["reason"]
    assert after["t_start"] - res.revisits[large[0]]["t_back"] < RevisitParams().max_interval_s - 1.0
    sim = Simulator(scenario_from_dict(turning, rng=np.random.default_rng([2, 1])), 2)
    sim.supervisor.params = replace(sim.supervisor.params,
                                    revisit=replace(sim.supervisor.params.revisit, adaptive_interval=False))
    while not sim.done:
        sim.tick()
    fixed = sim.result()
    assert not any("shortened" in r["reason"] for r in fixed.revisits)
    assert fixed.outcome == "handoff"


def test_a_recovery_centres_on_a_tight_prediction_whatever_its_last_bearing():
    # drifting bay: back from a revisit the pod took one USV detection made while it slewed
    # and then saw nothing for 5 s; no bearing had been fused for seconds, but the USV's
    # prediction was well inside the view: the spiral is centred on it and finds the USV
    # (centred on the slewing detection's direction, it missed for 60 s).  Found on seed 16;
    # since the target's turning modes that mission no longer loses the USV there; seed 81 did
    # until the bearings seen in passing were fused each second, and seed 257 does (at 677 s, 5 s
    # after a revisit: found in 0.9 s; 60 s and a failure with the tight-prediction rule off)
    sc = load_scenario("bay", rng=np.random.default_rng([257, 1]), target_drift_m_s=1.0)
    res = run_mission(sc, 257, recovery_test_after_guide_s=20.0)
    assert res.outcome == "handoff"
    late = [r for r in res.recoveries if r["t_start"] > 600.0]
    assert late, "the natural USV loss after the revisit did not happen"
    assert all(r["success"] for r in res.recoveries)
    assert all(r["t_end"] - r["t_start"] < 30.0 for r in late)


def test_revisits_range_the_target_behind_a_usv_on_its_line_of_sight():
    # turning bay, seed 602: the USV guided along the line of sight sits in front of the target
    # for the last minutes, its detection near the centre of every revisit's frame.  The laser
    # returns come from 200 m beyond its tracked range, the target's; all were dropped as
    # maybe the USV's, the last revisit found the target and took no range, and the handoff
    # was 16 m off (the along-line error of the turn growing unseen)
    turning = {"mission": "bay", "target": {"drift_m_s": [0.3, 1.0], "turn_deg_s": 0.3}, "traffic": {"count": 6}}
    sc = scenario_from_dict(turning, rng=np.random.default_rng([602, 1]))
    res = run_mission(sc, 602, recovery_test_after_guide_s=20.0)
    assert res.outcome == "handoff"
    late = [r for r in res.revisits if r["t_start"] > 650.0]
    assert late and all(r["outcome"] == "updated" for r in late)
    assert res.target_error_m is not None and res.target_error_m < 8.0


def test_a_turning_target_is_predicted_along_its_turn_between_revisits():
    # turning Yas, seed 75: a target drifting in a 0.2 deg/s turn.  With constant-velocity
    # modes only, the last revisit found it 8.4 m off its prediction and the handoff was 8.3 m
    # off (the turn's error growing with the square of the time since that revisit); the
    # turning modes predict along the turn (the last revisits 2.9 and 3.2 m off, 1.8 m)
    turning = {"mission": "yas", "target": {"drift_m_s": [0.3, 1.0], "turn_deg_s": 0.2}, "traffic": {"count": 5}}
    sc = scenario_from_dict(turning, rng=np.random.default_rng([75, 1]))
    res = run_mission(sc, 75, recovery_test_after_guide_s=20.0)
    assert res.outcome == "handoff"
    updated = [r for r in res.revisits if r["outcome"] == "updated"]
    assert len(updated) >= 3
    assert all(r["correction_m"] < 5.0 for r in updated[-2:])
    assert res.target_error_m is not None and res.target_error_m < 4.0


def test_a_recovery_does_not_follow_a_track_that_refused_the_usv_detections():
    # bay, target turning -0.12 deg/s, seed 1294: an outlier-bearing burst dragged the USV
    # track's velocity off a USV 90 m from the UAV; the track then refused every true bearing
    # while the pod stayed on the USV, and at the forced visual loss the spiral followed the
    # track's tight but wrong prediction away from the USV for 60 s
    turning = {"mission": "bay", "target": {"drift_m_s": [0.2, 0.9], "turn_deg_s": -0.12}, "traffic": {"count": 6}}
    sc = scenario_from_dict(turning, rng=np.random.default_rng([1294, 1]))
    res = run_mission(sc, 1294, recovery_test_after_guide_s=20.0)
    first = res.recoveries[0]
    assert 150.0 < first["t_start"] < 170.0
    assert first["success"] and first["t_end"] - first["t_start"] < 20.0
    assert any("refused its last" in e["reason"] for e in res.events if e["kind"] == "recovery")

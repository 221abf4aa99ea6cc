"""``auslun estimate`` and ``auslun bench estimate`` as a user meets them: a simulated measurement log
written with measlog.write_log, replayed through the CLI; estimate files, JSON counters, and exit code 2
with a message naming the column or the line on bad input."""

from __future__ import annotations

import csv
import json
import math
from dataclasses import replace

import numpy as np
import pytest

from auslun_core.cli import main
from auslun_core.estimation import DirectConversion, TrackerParams, VesselTracker
from auslun_core.measlog import ESTIMATE_COLUMNS, REQUIRED, observations, read_log, write_log
from auslun_core.sim.measurement_chain import ChainParams, simulate_run

HEADER = "t,x,y,z,vx,vy,vz,sigma_x,sigma_y,sigma_z,cov_xy,updated"
N_BLIND = 15  # leading frames without a detection: no estimate yet


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.fixture(scope="module")
def sim():
    r = simulate_run(np.random.default_rng(77), motion="straight", params=replace(ChainParams(), duration_s=30.0))
    cols = {k: v.copy() for k, v in r.columns.items()}
    cols["det_valid"][:N_BLIND] = 0.0
    for c in ("conf", "u", "v", "az_deg", "el_deg"):
        cols[c][:N_BLIND] = np.nan
    return r, cols


@pytest.fixture
def log(tmp_path, sim):
    path = tmp_path / "run.csv"
    write_log(path, sim[1])
    return path


def read_estimates(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], [[float(v) for v in r] for r in rows[1:]]


def test_log_round_trips_through_write_and_read(log, sim):
    cols = read_log(log)
    for c in (*REQUIRED, "settled", "true_x", "true_y", "true_z"):
        np.testing.assert_array_equal(cols[c], sim[1][c])  # repr() floats, NaN as "nan"


def test_estimate_writes_one_row_per_frame(tmp_path, log, sim, capsys):
    est = tmp_path / "est.csv"
    code, out, err = run(capsys, "estimate", log, "-o", est)
    assert code == 0, err
    assert f"estimates written to {est}" in out
    assert est.read_text().splitlines()[0] == HEADER
    header, rows = read_estimates(est)
    assert tuple(header) == ESTIMATE_COLUMNS
    n = len(sim[1]["t"])
    assert len(rows) == n
    A = np.array(rows)
    np.testing.assert_array_equal(A[:, 0], sim[1]["t"])
    # the estimator's output, frame by frame; NaN before its first estimate
    tr = VesselTracker()
    ests = [tr.step(o) for o in observations(sim[1])]
    k0 = next(k for k, e in enumerate(ests) if e.valid)
    has_range = np.isfinite(sim[1]["datalink_range_m"])
    # the second gated range frame after the blind start: a track starts on two consistent frames
    range_frames = N_BLIND + np.flatnonzero(has_range[N_BLIND:])
    assert k0 == range_frames[1]
    assert np.isnan(A[:k0, 1:11]).all() and not A[:k0, 11].any()
    assert np.isfinite(A[k0:, 1:11]).all() and A[k0, 11] == 1
    X = np.array([e.x for e in ests[k0:]])
    P = np.array([e.P for e in ests[k0:]])
    np.testing.assert_allclose(A[k0:, 1:7], X, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(A[k0:, 7:10], np.sqrt(np.diagonal(P, axis1=1, axis2=2)[:, :3]), rtol=1e-12)
    np.testing.assert_allclose(A[k0:, 10], P[:, 0, 1], rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(A[:, 11], [float(e.updated) for e in ests])
    # and it follows the truth
    err = np.hypot(A[k0:, 1] - sim[0].truth_xyz_m[k0:, 0], A[k0:, 2] - sim[0].truth_xyz_m[k0:, 1])
    assert err[-50:].max() < 20


def test_estimate_json_counters(log, sim, capsys):
    code, out, _ = run(capsys, "estimate", log, "--json")
    assert code == 0
    doc = json.loads(out)
    tr = VesselTracker()
    for o in observations(sim[1]):
        tr.step(o)
    c = tr.counters
    n = len(sim[1]["t"])
    assert doc["frames"] == n
    assert doc["accepted"] == c["accepted"] > 0
    assert doc["bearing_only"] == c["bearing_only"] > 0
    assert doc["rejected"]["no_detection"] == c["no_detection"] >= N_BLIND
    assert doc["accepted"] + doc["bearing_only"] + sum(
        v for k, v in doc["rejected"].items() if k != "range_outliers" and not k.startswith("range_")) == n
    assert doc["reinitialisations"] == c.get("reinitialisations", 0)
    assert doc["estimator"] == "ekf (async)" and doc["range_source"] == "datalink"
    k0 = (N_BLIND + np.flatnonzero(np.isfinite(sim[1]["datalink_range_m"][N_BLIND:])))[1]
    assert doc["events"][0] == {"t": float(sim[1]["t"][k0]),
                                "event": "initialised from 2 consistent gated bearing-range frames"}
    assert set(doc["integrity"]) == {"reinit_divergence", "reinit_reverted", "reinit_bearings",
                                     "reinit_bearings_undone", "range_rolled_back", "range_held_back",
                                     "range_unconfirmed", "nis_inflations", "speed_constrained"}
    assert doc["integrity"]["reinit_divergence"] == c.get("reinit_divergence", 0)
    assert math.isfinite(doc["final"]["x"]) and doc["final"]["sigma_xy_m"] > 0
    assert doc["error_vs_truth_m"]["rmse"] < 30  # the log has truth columns


def test_estimate_paper_mode_fuses_no_bearing_only_frames(tmp_path, log, sim, capsys):
    est = tmp_path / "paper.csv"
    code, out, _ = run(capsys, "estimate", log, "--mode", "paper", "--json", "-o", est)
    assert code == 0
    doc = json.loads(out)
    assert doc["estimator"] == "ekf (paper)"
    assert doc["bearing_only"] == 0
    n_range = int(np.isfinite(sim[1]["datalink_range_m"]).sum())
    assert 0 < doc["accepted"] <= n_range
    _, rows = read_estimates(est)
    assert sum(r[11] for r in rows) == doc["accepted"]


def test_estimate_direct_baseline(tmp_path, log, sim, capsys):
    est = tmp_path / "direct.csv"
    code, out, _ = run(capsys, "estimate", log, "--baseline", "direct", "-o", est)
    assert code == 0
    assert out.startswith("direct, datalink range:")
    _, rows = read_estimates(est)
    d = DirectConversion(TrackerParams())
    X = np.array([d.step(o).x for o in observations(sim[1])])
    A = np.array(rows)
    assert len(A) == len(X)
    np.testing.assert_allclose(A[:, 1:4], X[:, :3], rtol=1e-12, atol=1e-9, equal_nan=True)
    assert np.isnan(A[:, 4:7]).all()  # no velocity from a direct conversion


def test_estimate_human_summary(log, capsys):
    code, out, _ = run(capsys, "estimate", log)
    assert code == 0
    assert "ekf (async), datalink range:" in out
    assert "re-initialisations 0" in out
    assert "final estimate at t = 30.0 s" in out
    assert "error vs truth columns" in out


# ----------------------------------------------------------------------------- bad input
def rewrite(path, fn):
    lines = path.read_text().splitlines()
    path.write_text("\n".join(fn(lines)) + "\n")


def test_missing_required_column_is_named(log, capsys):
    def drop_az(lines):
        header = lines[0].split(",")
        i = header.index("az_deg")
        return [",".join(c for j, c in enumerate(line.split(",")) if j != i) for line in lines]

    rewrite(log, drop_az)
    code, out, err = run(capsys, "estimate", log)
    assert code == 2 and out == ""
    assert err.startswith("error: header:") and "az_deg" in err
    assert "el_deg" not in err


def test_non_numeric_cell_names_line_and_column(log, capsys):
    def spoil(lines):
        header = lines[0].split(",")
        row = lines[4].split(",")  # file line 5
        row[header.index("conf")] = "high"
        lines[4] = ",".join(row)
        return lines

    rewrite(log, spoil)
    code, _, err = run(capsys, "estimate", log)
    assert code == 2
    assert err.startswith("error: line 5, column conf: not a number")
    assert "'high'" in err


def test_time_going_backwards_names_the_line(log, capsys):
    def back(lines):
        row = lines[20].split(",")  # file line 21, data row 20
        row[0] = "0.5"
        lines[20] = ",".join(row)
        return lines

    rewrite(log, back)
    code, _, err = run(capsys, "estimate", log)
    assert code == 2
    assert err.startswith("error: line 21, column t: time goes backwards")


def test_missing_file(tmp_path, capsys):
    code, out, err = run(capsys, "estimate", tmp_path / "nope.csv")
    assert code == 2 and out == ""
    assert err.startswith("error: file: cannot read") and "nope.csv" in err


def test_bad_accel_sigma(log, capsys):
    code, _, err = run(capsys, "estimate", log, "--accel-sigma", "-1")
    assert code == 2
    assert "--accel-sigma" in err


# ----------------------------------------------------------------------------- bench
def test_bench_estimate_json(capsys):
    code, out, _ = run(capsys, "bench", "estimate", "--runs", "2", "--json", "--no-progress")
    assert code == 0
    doc = json.loads(out)
    assert doc["runs"] == 2 and doc["seed"] == 2026
    assert math.isfinite(doc["ekf_updates_per_s"]) and doc["ekf_updates_per_s"] > 0
    names = [r["name"] for r in doc["results"]]
    assert names == ["async", "paper schedule", "paper-faithful", "async, paper gates", "direct", "mean filter"]
    for r in doc["results"]:
        for k in ("mean_m", "p95_m", "rmse_m", "pcrlb_rmse_m", "worst_run_ratio", "nees_x", "nees_y",
                  "beyond_3sigma", "rmse_over_pcrlb"):
            assert isinstance(r[k], float) and math.isfinite(r[k]), (r["name"], k, r[k])
        assert r["mean_m"] > 0 and r["pcrlb_rmse_m"] > 0 and 0 <= r["beyond_3sigma"] <= 1
        assert r["frames"] == 2 * 1501
        assert 0 < r["updates"] <= r["frames"]
    res = {r["name"]: r for r in doc["results"]}
    assert res["async"]["updates"] > 5 * res["paper schedule"]["updates"]
    assert res["async"]["mean_m"] < res["direct"]["mean_m"]


@pytest.mark.parametrize("motion, moving", [("stationary", False), ("straight", True)])
def test_the_imm_tells_a_still_target_from_a_moving_one(tmp_path, capsys, motion, moving):
    r = simulate_run(np.random.default_rng(5), motion=motion, source="laser",
                     params=replace(ChainParams(), duration_s=60.0))
    path = tmp_path / f"{motion}.csv"
    write_log(path, r.columns)
    code, out, _ = run(capsys, "estimate", path, "--target", "laser", "--motion", "imm", "--accel-sigma", "0.05",
                       "--json")
    assert code == 0
    p = json.loads(out)["final"]["moving_probability"]
    assert (p > 0.9) if moving else (p < 0.5)
    code, out, _ = run(capsys, "estimate", path, "--target", "laser", "--motion", "imm", "--accel-sigma", "0.05")
    assert code == 0 and "moving with probability" in out
    code, out, _ = run(capsys, "estimate", path, "--target", "laser", "--json")
    assert json.loads(out)["final"]["moving_probability"] is None  # one model: no mode probability


def test_motion_picks_the_turn_state_or_the_papers_six_states(tmp_path, capsys):
    # ct (default) and cv are different filters on a curved run: their estimates differ
    r = simulate_run(np.random.default_rng(9), motion="curved", params=replace(ChainParams(), duration_s=40.0))
    path = tmp_path / "curved.csv"
    write_log(path, r.columns)
    outs = {}
    for motion in ("ct", "cv"):
        est = tmp_path / f"{motion}.csv"
        code, _, _ = run(capsys, "estimate", path, "--motion", motion, "-o", est)
        assert code == 0
        outs[motion] = est.read_text()
    assert outs["ct"] != outs["cv"]
    with pytest.raises(SystemExit) as exc:
        run(capsys, "estimate", path, "--motion", "ca")
    assert exc.value.code == 2 and "--motion" in capsys.readouterr().err

"""Second opinion: the independent verifier (../shared/tools/verify_plan.py) on our plans.

The verifier rebuilds true footprints on its own; a disagreement is a bug in one of us.  It is
part of the development workspace, not of the package: without it these tests are skipped
with a loud reason (CI always has it beside the clone).
"""

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from auslun_core.mission import load_mission
from auslun_core.planning import RingPlanner, SectorBaseline

ROOT = Path(__file__).resolve().parents[2]
VERIFIER = ROOT.parent / "shared" / "tools" / "verify_plan.py"
CASES = ROOT.parent / "shared" / "cases"

pytestmark = pytest.mark.skipif(
    not VERIFIER.exists(), reason=f"INDEPENDENT VERIFIER NOT FOUND at {VERIFIER}: plan cross-check skipped"
)


def flatten(plan):
    """Our plan in the verifier's form: every constant-zoom segment as its own ring entry."""
    return {"rings": [
        {"pitch_deg": math.degrees(s.pitch_rad), "hfov_deg": math.degrees(s.hfov_rad),
         "sweep_rate_deg_s": math.degrees(s.rate_rad_s),
         "sweeps": [{"yaw_start_deg": math.degrees(s.yaw_start_rad), "yaw_end_deg": math.degrees(s.yaw_end_rad)}]}
        for s in plan.segments
    ]}


def verify(tmp_path, case, plan):
    f = tmp_path / "plan.json"
    f.write_text(json.dumps(flatten(plan)))
    out = tmp_path / "out.json"
    r = subprocess.run(
        [sys.executable, str(VERIFIER), str(CASES / f"{case}.json"), "--plan", str(f), "--mode", "plan",
         "--grid-points", "20000", "--json-out", str(out)],
        capture_output=True, text=True, check=False, timeout=600,
    )
    assert r.returncode == 0, r.stderr
    return json.loads(out.read_text())["plan"]


def test_verifier_selftest():
    r = subprocess.run([sys.executable, str(VERIFIER), "--selftest"], capture_output=True, text=True, check=False)
    assert r.returncode == 0, r.stdout


@pytest.mark.parametrize("case", ["yas", "corridor", "bay"])
def test_verifier_agrees_with_our_plans(tmp_path, case):
    m = load_mission(case)
    for plan in (RingPlanner("auto").plan(m), SectorBaseline().plan(m)):
        res = verify(tmp_path, case, plan)
        assert res["coverage_fraction"] >= 0.999
        assert res["detectability"]["covered_but_below_gamma_fraction"] == 0.0
        assert math.isclose(res["scan_time_formula_s"], plan.scan_time_s, rel_tol=1e-9)
        # we also count zoom time, so our repositioning can only be longer
        assert res["reposition_time_s"] <= plan.reposition_time_s + 1e-9

"""The API against its OpenAPI document: schemathesis's ``st run --checks all`` (every check:
undocumented status codes and content types, response schemas, schema-valid requests refused,
schema-violating ones accepted, undeclared methods, auth, use after delete...) against a live
``auslun serve`` on 127.0.0.1, with the project's hooks (auslun_core/cli/bench/api_hooks.py)
and a fixed seed.

Bounded for CI: at most 8 cases per operation in the fuzzing phase, and ``POST /api/plan`` (a
plan takes up to seconds) without the coverage phase and with 3; ``auslun bench api`` runs the
whole of it with other seeds.  Its figures are printed."""

from __future__ import annotations

from pathlib import Path

import httpx

from auslun_core.cli.bench.api import LiveServer, run_contract

#: the CI seed (``auslun bench api`` defaults to another one)
SEED = 4242
MAX_EXAMPLES = 8
PLAN_LIMITS = {"/api/plan": {"phases.coverage.enabled": False, "generation.max-examples": 3}}
#: enough stateful scenarios to store missions and start, command and abort runs on them
STATEFUL = {"phases.stateful.generation.max-examples": 40}


def test_schemathesis_checks_all_find_nothing(tmp_path: Path) -> None:
    with LiveServer(tmp_path / "var", speed=50.0) as server:
        res = run_contract(server.url, server.token, seed=SEED, max_examples=MAX_EXAMPLES, workdir=tmp_path,
                           per_operation=PLAN_LIMITS, settings=STATEFUL)
        cpu = server.cpu_s()
        doc = httpx.get(server.url.rstrip("/") + "/openapi.json", timeout=10).json()
    methods = ("get", "put", "post", "delete", "patch")
    operations = sum(1 for item in doc["paths"].values() for m in item if m in methods)
    print(f"schemathesis seed {SEED}: {res['cases_generated']} cases over {res['operations_tested']} operations in "
          f"{res['wall_s']:.1f} s (CPU: schemathesis {res['schemathesis_cpu_s']:.1f} s, server {cpu} s); "
          f"failures {res['failure_count']}, server errors {res['server_errors']}, errors {len(res['errors'])}, "
          f"planner refusals dropped {res['filtered_planning_refusals']}; warnings {res['warnings']}")
    output = Path(res["output"]).read_text()
    assert res["complete"] and res["stop_reason"] == "completed", output[-3000:]
    assert res["operations_tested"] == operations and res["cases_generated"] >= 1000, (operations, res)
    assert res["failures"] == [] and res["errors"] == [] and res["server_errors"] == 0, output[-6000:]
    assert res["exit_code"] == 0, output[-3000:]

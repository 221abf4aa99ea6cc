"""Property-based API fuzzing from the OpenAPI schema (schemathesis), in process: no 5xx, no
traceback in a response, and nothing stored from a rejected request, on the operations that
write missions (the whole contract, every check on every operation, is
test_api_contract.py's)."""

import atexit
import json
import shutil
import tempfile
from pathlib import Path

import schemathesis
from hypothesis import HealthCheck, settings

from gcs_server.app import create_app
from gcs_server.settings import Settings
from gcs_server.store import Store

DATA = Path(tempfile.mkdtemp(prefix="auslun-fuzz-")) / "var"
atexit.register(shutil.rmtree, DATA.parent, True)
APP = create_app(Settings(data_dir=DATA, speed=50.0, viser_port=0))
AUTH = {"Authorization": f"Bearer {APP.state.token}"}
schema = schemathesis.openapi.from_asgi("/openapi.json", APP).include(
    method=["POST", "PUT", "DELETE"], path_regex="^/api/missions")


def stored() -> str:
    s = Store(DATA)
    try:
        return json.dumps([s.get_mission(m["id"]) for m in s.list_missions()], sort_keys=True)
    finally:
        s.close()


@schema.parametrize()
@settings(max_examples=30, deadline=None, derandomize=True, database=None,
          suppress_health_check=list(HealthCheck))
def test_no_server_error_and_no_side_effect_on_rejection(case):
    before = stored()
    r = case.call(headers=AUTH)
    assert r.status_code < 500, (case.method, case.path, r.status_code, r.text[:500])
    assert "Traceback" not in r.text
    if r.status_code >= 400 and case.method.upper() in ("POST", "PUT", "DELETE"):
        assert stored() == before, "a rejected request changed stored missions"

"""pytest set-up shared by every test folder."""

import pytest

# the contract suites are plain modules of asserting checks: give their asserts pytest's messages
pytest.register_assert_rewrite("contracts")

#: tests that keep wall-clock goals (latencies, message rates and mission time on real-time
#: links, browsers): marked ``realtime``.  ``make test`` runs the others on two workers
#: (pytest-xdist), then these one at a time on a quiet machine; plain ``pytest`` runs all, serially
REALTIME_FILES = ("test_video_", "test_serve_mavlink", "test_reliability", "test_mavproxy_router",
                  "test_mavlink", "test_pod_contest", "test_camera_view", "test_replay_frames")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        path = item.path
        if "e2e" in path.parts or path.name.startswith(REALTIME_FILES):
            item.add_marker(pytest.mark.realtime)

"""pytest set-up shared by every test folder."""

import pytest

# the contract suites are plain modules of asserting checks: give their asserts pytest's messages
pytest.register_assert_rewrite("contracts")

#: tests that keep wall-clock goals (latencies, mission time on real-time links, browsers): under
#: ``make test`` (pytest-xdist, two workers, ``--dist loadgroup``) they all run in one worker, one
#: at a time, while the other worker takes the rest (unit, property and the other integration
#: tests); run alone (plain ``pytest``) nothing changes
REALTIME_FILES = ("test_video_", "test_serve_mavlink", "test_reliability", "test_mavproxy_router",
                  "test_mavlink_signing", "test_camera_view", "test_replay_frames")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        path = item.path
        if "e2e" in path.parts or path.name.startswith(REALTIME_FILES):
            item.add_marker(pytest.mark.xdist_group("realtime"))

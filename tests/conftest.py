"""pytest set-up shared by every test folder."""

import pytest

# the contract suites are plain modules of asserting checks: give their asserts pytest's messages
pytest.register_assert_rewrite("contracts")

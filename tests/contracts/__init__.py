"""Contract suites: plain modules of checks that several test files run against their own harnesses."""

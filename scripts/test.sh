#!/usr/bin/env bash
# Set up (if needed) and run the whole test suite, slow tests included.
# Extra arguments go to pytest, e.g. scripts/test.sh -m "not slow".
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
# --strict-skips: a skip whose reason test/skip_allowlist.txt does not allow fails the run.
# A whole run records each test's duration for the README's table of the slowest tests.
record=()
[[ $# -eq 0 ]] && record=(--durations-json=docs/results/test_durations.json)
# Two workers (AC_TEST_WORKERS=0: none). Each takes a test module whole, the longest first
# (test/conftest.py), and claims a ROS domain of its own.
workers=(-n "${AC_TEST_WORKERS:-2}" --dist loadgroup --no-loadscope-reorder)
exec .venv/bin/python -m pytest -ra --strict-skips "${workers[@]}" "${record[@]}" "$@"

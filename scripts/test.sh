#!/usr/bin/env bash
# One command: install hybridgi with its test dependencies and run the whole test suite.
#   bash scripts/test.sh [PYTEST ARGS]   e.g. test_sampling.py -x: only those tests (paths relative to tests/)
# The build is incremental (scripts/setup.sh): a rerun recompiles only what changed.
set -euo pipefail
cd "$(dirname "$0")/.."
EXTRAS=test bash scripts/setup.sh
# Run against the installed package, not the source tree. Without path arguments pytest collects
# the current folder, tests/; with them, only what they name. Two pytest-xdist workers (PYTEST_WORKERS=N
# for another count): the suite's modules are independent, Ray's run each in a namespace of its own.
# setup.sh installed Playwright and Debian's chromium: a browser test that would skip fails instead.
export HYBRIDGI_REQUIRE_BROWSER=1
cd tests && ../.venv/bin/python -m pytest -q -p no:cacheprovider -n "${PYTEST_WORKERS:-2}" "$@"

#!/usr/bin/env bash
# One command: install hybridgi with its test dependencies and run the whole test suite.
#   bash scripts/test.sh [PYTEST ARGS]   e.g. test_sampling.py -x: only those tests (paths relative to tests/)
# The build is incremental (scripts/setup.sh): a rerun recompiles only what changed.
set -euo pipefail
cd "$(dirname "$0")/.."
EXTRAS=test bash scripts/setup.sh
# Run against the installed package, not the source tree. Without path arguments pytest collects
# the current folder, tests/; with them, only what they name.
cd tests && ../.venv/bin/python -m pytest -q -p no:cacheprovider "$@"

#!/usr/bin/env bash
# One command: install hybridgi with its test dependencies and run the whole test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
EXTRAS=test bash scripts/setup.sh
# Run against the installed package, not the source tree.
cd tests && ../.venv/bin/python -m pytest -q -p no:cacheprovider "$@" .

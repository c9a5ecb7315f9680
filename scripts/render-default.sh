#!/usr/bin/env bash
# One command: install hybridgi and render the default scene (Mitsuba's Cornell box).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/hybridgi render -o "${1:-cornell_box.png}" --spp "${SPP:-256}"

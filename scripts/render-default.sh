#!/usr/bin/env bash
# One command: install hybridgi and render the default scene (Mitsuba's Cornell box).
set -euo pipefail
cd "$(dirname "$0")/.."
# The same build as scripts/test.sh (HYBRIDGI_CUDA, default AUTO: CUDA too when nvcc is found; Release;
# build/{wheel_tag}), so whichever of the two runs second recompiles nothing.
bash scripts/setup.sh
.venv/bin/hybridgi render -o "${1:-cornell_box.png}" --spp "${SPP:-256}"

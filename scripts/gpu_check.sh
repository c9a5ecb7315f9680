#!/usr/bin/env bash
# One-shot GPU check for a machine with an NVIDIA GPU (the device tool):
# builds with CUDA, runs the CUDA tests, times CPU vs GPU renders, prints a table.
# Usage: bash scripts/gpu_check.sh [OUTDIR]
set -uo pipefail
cd "$(dirname "$0")/.."
out="${1:-${OUT:-/tmp/gpu_check}}"; mkdir -p "$out"
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv 2>&1 | tee "$out/gpu.txt"
python3 -m venv /tmp/hgvenv >/dev/null && . /tmp/hgvenv/bin/activate
export OPENBLAS_NUM_THREADS=1
HYBRIDGI_CUDA=ON pip install -q ".[test]" 2>&1 | tail -3 | tee "$out/build.txt"
(cd tests && python -m pytest -q -p no:cacheprovider test_cuda.py test_render.py test_bvh.py 2>&1 | tail -15) | tee "$out/tests.txt"
python - <<'PY' 2>&1 | tee "$out/timings.md"
import time, hybridgi as hg
print("| scene | integrator | device | Msamples/s | MRays/s |\n|---|---|---|---|---|")
for integ in ("path", "bdpt"):
    for device in ("cpu", "cuda"):
        s = hg.cornell_box(); s.camera.width, s.camera.height = 800, 600; s.integrator.max_depth = 10
        s.integrator.type = integ
        ses = hg.Session(s, device=device); ses.render_pass(1)
        ses.reset(); t = time.perf_counter(); st = ses.render_pass((16 if device == "cpu" else 256) // (4 if integ == "bdpt" else 1))
        print(f"| cbox 800x600 d10 | {integ} | {device} | {st['samples_per_s']/1e6:.2f} | {st['mrays_per_s']:.1f} |")
PY

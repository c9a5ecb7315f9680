#!/usr/bin/env bash
# Builds the CUDA module HERE for the GPU machine's Python (3.12) into .whl/prebuilt/, so that
# scripts/gpu_check.sh does not spend 3-5 minutes of the device's time in nvcc. The device image
# has the same nvcc (13.0) and CUDA driver 580; the CUDA runtime is linked statically. The CPU code
# is built for x86-64-v3 (AVX2), not -march=native: the device's host CPU is not this one.
# gpu_check.sh uses the module only if the C++ sources hash the same there (--hash) and it imports.
# Usage: bash scripts/gpu_prebuild.sh          build (needs network once, for a Python 3.12 venv)
#        bash scripts/gpu_prebuild.sh --hash   print the hash of the C++ sources (used by gpu_check.sh)
set -euo pipefail
cd "$(dirname "$0")/.."
src_hash() { find cpp CMakeLists.txt -type f | LC_ALL=C sort | xargs sha256sum | sha256sum | cut -d' ' -f1; }
if [ "${1:-}" = "--hash" ]; then src_hash; exit 0; fi
is312() { "$1" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 12))' 2>/dev/null; }
if [ -z "${PY312:-}" ]; then  # the first Python 3.12 found (a pyenv shim may exist without the version)
  for c in python3.12 /root/.pyenv/versions/3.12*/bin/python3 /usr/bin/python3.12; do
    p=$(command -v "$c" 2>/dev/null) && is312 "$p" && { PY312=$p; break; }
  done
fi
[ -n "${PY312:-}" ] && is312 "$PY312" \
  || { echo "gpu_prebuild: need a Python 3.12 (the device's version): set PY312=/path/to/python3.12" >&2; exit 1; }
venv=/tmp/hg-prebuild-py312
if [ ! -x "$venv/bin/python" ]; then
  "$PY312" -m venv "$venv"
  "$venv/bin/python" -m pip install -q "nanobind==3.1.0"  # gpu_wheels.sh carries the same version
fi
t0=$(date +%s)
cmake -S . -B build/gpu-prebuild -G Ninja -DCMAKE_BUILD_TYPE=Release -DHYBRIDGI_CUDA=ON -DHYBRIDGI_NATIVE=OFF \
  -DCMAKE_CXX_FLAGS="-march=x86-64-v3" -DCMAKE_CUDA_ARCHITECTURES=90 -DPython_EXECUTABLE="$venv/bin/python" \
  -Dnanobind_DIR="$("$venv/bin/python" -m nanobind --cmake_dir)" > /dev/null
ninja -C build/gpu-prebuild
ext=$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_config_var("EXT_SUFFIX"))')
mkdir -p .whl/prebuilt
cp "build/gpu-prebuild/_core$ext" ".whl/prebuilt/_core$ext"
cp build/gpu-prebuild/libhybridgi_cpu_passes.so .whl/prebuilt/  # the CPU passes' library, beside the module ($ORIGIN)
src_hash > .whl/prebuilt/SOURCES.sha256
echo "gpu_prebuild: .whl/prebuilt/_core$ext ($(du -h ".whl/prebuilt/_core$ext" | cut -f1)) in $(( $(date +%s) - t0 )) s," \
     "sources $(cut -c1-12 .whl/prebuilt/SOURCES.sha256); .whl now $(du -sh .whl | cut -f1)"

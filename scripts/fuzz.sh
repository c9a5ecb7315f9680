#!/usr/bin/env bash
# Coverage-guided fuzzing of every file input path (issue #20; docs/reliability.md, "Fuzzing").
#
#   scripts/fuzz.sh [RUNS_PER_TARGET [TARGET...]]     default 100000 runs, every target
#   JOBS=2 scripts/fuzz.sh 100000                     targets two at a time
#
# Each target runs in its own process (tests/fuzz/run.py under atheris/libFuzzer), so a segfault or abort
# is caught and reported instead of ending the script. Seeds: tests/fuzz/corpus/<target> (read only); new
# inputs go to build/fuzz/corpus/<target>, findings to build/fuzz/artifacts/<target>-crash-* (or
# -timeout-*: a hang past 10 s), logs to build/fuzz/logs/<target>.log. The summary prints each target's
# executions, libFuzzer's coverage (cov: edges in the instrumented Python), coverage.py's line coverage of
# the target's own modules (tests/fuzz/cover.py: the seeds alone, then with the fuzzer's corpus) and its findings. After a finding
# libFuzzer is restarted (next -seed) for the remaining runs, up to MAX_FINDINGS (10) per target.
# Exit status 1 when any target had a finding.
#
# volume_vdb (targets.OPENVDB_TARGETS) runs under Debian's python3, the interpreter with python3-openvdb:
# VDB_PYTHON, by default a venv made here on first use (build/vdb-venv: `--system-site-packages` over
# /usr/bin/python3, plus atheris and coverage from PyPI). Where that python3 cannot import OpenVDB the target
# is left out, saying so. Its reader runs in a fork per input under an address-space cap of
# HG_FUZZ_VDB_HEADROOM_MB (256 here; hybridgi's reader process gets 2048) over the process's mapped size, and
# HG_FUZZ_VDB_CPU_S of CPU time (0.25 here, far under libFuzzer's 10 s timeout, as about 1% of the inputs spin;
# the reader gets 5 s + 1 s per 16 MiB, OPENVDB_CPU_BASE_S).
set -u
cd "$(dirname "$0")/.."
RUNS=${1:-100000}
shift || true
PY=${PYTHON:-python}
export PYTHONPATH="$PWD/src${PYTHONPATH:+:$PYTHONPATH}" OMP_NUM_THREADS=1
export HG_FUZZ_VDB_HEADROOM_MB=${HG_FUZZ_VDB_HEADROOM_MB:-256} HG_FUZZ_VDB_CPU_S=${HG_FUZZ_VDB_CPU_S:-0.25}
mapfile -t VDB_TARGETS < <(cd tests/fuzz && "$PY" -c "import targets; print('\n'.join(targets.OPENVDB_TARGETS))")
vdb_python() {  # the OpenVDB interpreter with atheris, made once; empty where there is none
  local venv=build/vdb-venv sys=${HYBRIDGI_OPENVDB_PYTHON:-/usr/bin/python3}
  if [ -n "${VDB_PYTHON:-}" ]; then echo "$VDB_PYTHON"; return; fi
  "$sys" -c "import numpy
try:
    import pyopenvdb
except ImportError:
    import openvdb" 2>/dev/null || { echo "fuzz.sh: $sys cannot import OpenVDB (apt install python3-openvdb): volume_vdb left out" >&2; return; }
  if [ ! -x "$venv/bin/python" ] || ! "$venv/bin/python" -c "import atheris, coverage" 2>/dev/null; then
    "$sys" -m venv --system-site-packages "$venv" && "$venv/bin/pip" install -q atheris==3.0.0 coverage==7.18.0 >&2 \
      || { echo "fuzz.sh: could not make $venv: volume_vdb left out" >&2; return; }
  fi
  echo "$PWD/$venv/bin/python"
}
VDB_PY=$(vdb_python)
TARGETS=("$@")
if [ ${#TARGETS[@]} -eq 0 ]; then
  mapfile -t TARGETS < <(cd tests/fuzz && "$PY" -c "import targets; print('\n'.join(targets.ALL))")
  [ -n "$VDB_PY" ] && TARGETS+=("${VDB_TARGETS[@]}")
fi
export VDB_PY VDB_LIST=" ${VDB_TARGETS[*]} "
OUT=${FUZZ_OUT:-build/fuzz}
mkdir -p "$OUT/logs" "$OUT/artifacts"
export HG_FUZZ_VDB_SIGNALS=$OUT/logs/volume_vdb.signals  # one line per input that killed OpenVDB's reader

py_for() {  # the interpreter that runs target $1
  case "$VDB_LIST" in *" $1 "*) echo "${VDB_PY:-false}" ;; *) echo "$PY" ;; esac
}
export -f py_for

one() {  # a target until RUNS executions or MAX_FINDINGS findings, restarting libFuzzer after each finding
  local t=$1 runs=$2 out=$3 py done=0 found=0 ooms=0 n rc
  py=$(py_for "$t")
  mkdir -p "$out/corpus/$t"
  : >"$out/logs/$t.log"
  [ "$t" = volume_vdb ] && : >"$HG_FUZZ_VDB_SIGNALS"
  while [ "$done" -lt "$runs" ] && [ "$found" -lt "${MAX_FINDINGS:-10}" ]; do
    timeout --signal=KILL $(((runs - done) / 10 + 3600)) "$py" tests/fuzz/run.py "$t" -runs=$((runs - done)) \
      -seed=$((1 + found)) -timeout=10 -rss_limit_mb=4096 -max_len=65536 -print_final_stats=1 \
      -artifact_prefix="$out/artifacts/$t-" "$out/corpus/$t" "tests/fuzz/corpus/$t" >"$out/logs/$t.part" 2>&1
    rc=$?
    cat "$out/logs/$t.part" >>"$out/logs/$t.log"
    n=$(grep -aoE 'stat::number_of_executed_units: [0-9]+' "$out/logs/$t.part" | grep -oE '[0-9]+$' | tail -1)
    [ -z "$n" ] && n=$(grep -aoE '^#[0-9]+' "$out/logs/$t.part" | tail -1 | tr -d '#')
    done=$((done + ${n:-0}))
    [ "$rc" = 0 ] && break
    # RSS growth over many inputs (not one input's allocation, which libFuzzer reports as malloc(N)): a
    # restart, not a finding. Measured: volume targets grow ~1 MB per DVR Session only under atheris'
    # instrumentation, and stay flat in a plain interpreter (docs/reliability.md).
    if grep -aq 'out-of-memory (used:' "$out/logs/$t.part" && [ "$ooms" -lt 100 ]; then
      ooms=$((ooms + 1)); rm -f "$out"/artifacts/"$t"-oom-*; continue
    fi
    found=$((found + 1))
    [ -z "$n" ] || [ "$n" = 0 ] && done=$((done + 1))  # a crash on the very first input still makes progress
  done
  rm -f "$out/logs/$t.part"
  echo "$done $found $ooms" >"$out/logs/$t.result"
}
export -f one
printf '%s\n' "${TARGETS[@]}" | xargs -P "${JOBS:-1}" -I{} bash -c 'one "$@"' _ {} "$RUNS" "$OUT"

status=0
printf '%-14s %10s %6s %6s  %-12s %-12s %s\n' target execs cov ft lines-seeds lines-after findings
for t in "${TARGETS[@]}"; do
  log=$OUT/logs/$t.log
  read -r execs found ooms <"$OUT/logs/$t.result" 2>/dev/null || { execs=0; found='?'; }
  cov=$(grep -aoE 'cov: [0-9]+' "$log" | tail -1 | grep -oE '[0-9]+')
  ft=$(grep -aoE 'ft: [0-9]+' "$log" | tail -1 | grep -oE '[0-9]+')
  if [ "$found" = 0 ]; then s="0${ooms:+ (rss restarts: $ooms)}"; else
    s="$found: $(grep -aE '^[A-Za-z]*(Error|Exception|Finding)[A-Za-z]*: |deadly signal|libFuzzer: timeout|out-of-memory' "$log" | sort | uniq -c | sort -rn | head -3 | tr -s ' ' | tr '\n' ';')"
    status=1
  fi
  # coverage.py lines of the target's own modules: the seeds alone, then the seeds and what the fuzzer added
  seeds=$("$(py_for "$t")" -W ignore tests/fuzz/cover.py "$t" "tests/fuzz/corpus/$t" 2>/dev/null | tail -1 | cut -d' ' -f2-3)
  after=$("$(py_for "$t")" -W ignore tests/fuzz/cover.py "$t" "tests/fuzz/corpus/$t" "$OUT/corpus/$t" 2>/dev/null | tail -1 | cut -d' ' -f2-3)
  if [ "$t" = volume_vdb ] && [ -s "$HG_FUZZ_VDB_SIGNALS" ]; then  # contained, each a one-line error
    s="$s; OpenVDB's reader killed by: $(cut -d' ' -f1 "$HG_FUZZ_VDB_SIGNALS" | sort | uniq -c | tr -s ' ' | tr '\n' ',')"
  fi
  printf '%-14s %10s %6s %6s  %-12s %-12s %s\n' "$t" "$execs" "${cov:-?}" "${ft:-?}" "${seeds:-?}" "${after:-?}" "$s"
done
exit $status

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
set -u
cd "$(dirname "$0")/.."
RUNS=${1:-100000}
shift || true
PY=${PYTHON:-python}
export PYTHONPATH="$PWD/src${PYTHONPATH:+:$PYTHONPATH}" OMP_NUM_THREADS=1
TARGETS=("$@")
if [ ${#TARGETS[@]} -eq 0 ]; then
  mapfile -t TARGETS < <(cd tests/fuzz && "$PY" -c "import targets; print('\n'.join(targets.ALL))")
fi
OUT=${FUZZ_OUT:-build/fuzz}
mkdir -p "$OUT/logs" "$OUT/artifacts"

one() {  # a target until RUNS executions or MAX_FINDINGS findings, restarting libFuzzer after each finding
  local t=$1 runs=$2 out=$3 py=$4 done=0 found=0 ooms=0 n rc
  mkdir -p "$out/corpus/$t"
  : >"$out/logs/$t.log"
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
printf '%s\n' "${TARGETS[@]}" | xargs -P "${JOBS:-1}" -I{} bash -c 'one "$@"' _ {} "$RUNS" "$OUT" "$PY"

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
  seeds=$("$PY" -W ignore tests/fuzz/cover.py "$t" "tests/fuzz/corpus/$t" 2>/dev/null | tail -1 | cut -d' ' -f2-3)
  after=$("$PY" -W ignore tests/fuzz/cover.py "$t" "tests/fuzz/corpus/$t" "$OUT/corpus/$t" 2>/dev/null | tail -1 | cut -d' ' -f2-3)
  printf '%-14s %10s %6s %6s  %-12s %-12s %s\n' "$t" "$execs" "${cov:-?}" "${ft:-?}" "${seeds:-?}" "${after:-?}" "$s"
done
exit $status

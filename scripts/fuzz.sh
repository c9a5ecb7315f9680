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
# executions, libFuzzer's coverage (cov: edges in the instrumented Python) and its status.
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
OUT=build/fuzz
mkdir -p "$OUT/logs" "$OUT/artifacts"

one() {
  local t=$1 runs=$2 out=$3 py=$4
  mkdir -p "$out/corpus/$t"
  timeout --signal=KILL $((runs / 10 + 3600)) "$py" tests/fuzz/run.py "$t" -runs="$runs" -seed=1 -timeout=10 \
    -rss_limit_mb=4096 -max_len=65536 -print_final_stats=1 -artifact_prefix="$out/artifacts/$t-" \
    "$out/corpus/$t" "tests/fuzz/corpus/$t" >"$out/logs/$t.log" 2>&1
  echo $? >"$out/logs/$t.rc"
}
export -f one
printf '%s\n' "${TARGETS[@]}" | xargs -P "${JOBS:-1}" -I{} bash -c 'one "$@"' _ {} "$RUNS" "$OUT" "$PY"

status=0
printf '%-14s %10s %6s %6s  %s\n' target execs cov ft status
for t in "${TARGETS[@]}"; do
  log=$OUT/logs/$t.log
  rc=$(cat "$OUT/logs/$t.rc" 2>/dev/null || echo '?')
  execs=$(grep -aoE 'stat::number_of_executed_units: [0-9]+' "$log" | grep -oE '[0-9]+$' | tail -1)
  [ -z "$execs" ] && execs=$(grep -aoE '^#[0-9]+' "$log" | tail -1 | tr -d '#')
  cov=$(grep -aoE 'cov: [0-9]+' "$log" | tail -1 | grep -oE '[0-9]+')
  ft=$(grep -aoE 'ft: [0-9]+' "$log" | tail -1 | grep -oE '[0-9]+')
  if [ "$rc" = 0 ]; then s=ok; else
    s="FINDING (rc $rc): $(grep -aE 'Uncaught Python exception|deadly signal|ERROR: libFuzzer: timeout|out-of-memory|Finding' "$log" | head -1)"
    status=1
  fi
  printf '%-14s %10s %6s %6s  %s\n' "$t" "${execs:-0}" "${cov:-?}" "${ft:-?}" "$s"
done
exit $status

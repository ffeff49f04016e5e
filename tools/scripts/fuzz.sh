#!/usr/bin/env bash
# Fuzzes every reader (tests/fuzz, docs/reliability.md): builds the libFuzzer binary with clang,
# ASan and UBSan in build-fuzz (once), then runs each target for a time budget from its seeds,
# keeps every crashing input under tests/fuzz/regressions/<target>/ (which test_fuzz replays)
# and prints one table row per target. Not part of the normal test run.
#
#   bash tools/scripts/fuzz.sh [--seconds 60] [--build build-fuzz] [target ...]
#
# Exit status 0 when no target crashed, 1 otherwise.
set -euo pipefail
cd "$(dirname "$0")/../.."
seconds=60
build=build-fuzz
targets=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --seconds) seconds="$2"; shift 2 ;;
    --build) build="$2"; shift 2 ;;
    -h|--help) sed -n '2,9p' "$0"; exit 0 ;;
    *) targets+=("$1"); shift ;;
  esac
done

bin="$build/tests/fuzz_readers"
if [[ ! -x "$bin" ]]; then
  CC=clang-14 CXX=clang++-14 cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DVDBSCAN_FUZZ=ON \
    -DVDBSCAN_BUILD_BENCHMARKS=OFF >/dev/null
fi
cmake --build "$build" -j2 --target fuzz_readers >/dev/null

if [[ ${#targets[@]} -eq 0 ]]; then
  # The binary lists its targets when none is named.
  read -r -a targets <<<"$(VDBSCAN_FUZZ_TARGET= "$bin" -runs=0 2>&1 | sed -n 's/^set VDBSCAN_FUZZ_TARGET to one of: //p')"
fi

export ASAN_OPTIONS="detect_leaks=0:allocator_may_return_null=0:abort_on_error=1"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
status=0
printf '| target | seconds | executions | corpus | crashes |\n|---|---:|---:|---:|---:|\n'
for t in "${targets[@]}"; do
  corpus="$build/fuzz-corpus/$t"
  artifacts="$build/fuzz-artifacts/$t"
  mkdir -p "$corpus" "$artifacts"
  log="$build/fuzz-artifacts/$t.log"
  : >"$log"
  executions=0
  crashes=0
  start=$(date +%s)
  # libFuzzer stops at a crash: save it and go on for the rest of the budget.
  while true; do
    left=$((seconds - ($(date +%s) - start)))
    [[ $left -le 0 ]] && break
    if VDBSCAN_FUZZ_TARGET="$t" VDBSCAN_FUZZ_SEED_DIR="$corpus" "$bin" -max_total_time="$left" \
      -rss_limit_mb=2048 -timeout=20 -max_len=65536 -print_final_stats=1 \
      -artifact_prefix="$artifacts/" "$corpus" >>"$log" 2>&1; then
      :
    else
      crashes=$((crashes + 1))
    fi
    n=$(grep -o 'stat::number_of_executed_units: [0-9]*' "$log" | tail -1 | awk '{print $2}')
    executions=$((executions + ${n:-0}))
    # Count once per run: clear the stat line so the next run's is read.
    sed -i 's/stat::number_of_executed_units/stat::counted_executed_units/' "$log"
  done
  shopt -s nullglob
  for f in "$artifacts"/crash-* "$artifacts"/leak-* "$artifacts"/timeout-* "$artifacts"/oom-*; do
    mkdir -p "tests/fuzz/regressions/$t"
    cp "$f" "tests/fuzz/regressions/$t/"
    status=1
  done
  shopt -u nullglob
  printf '| %s | %s | %s | %s | %s |\n' "$t" "$seconds" "$executions" "$(ls "$corpus" | wc -l)" "$crashes"
done
exit $status

#!/usr/bin/env bash
# Runs the benchmark suites and prints their tables; nothing here is run by the tests.
#   bash benchmarks/run.sh            # every suite
#   bash benchmarks/run.sh render     # one suite
# A suite NAME is the micro-benchmark build/benchmarks/bench_NAME (Google Benchmark) and, when
# present, the end-to-end script benchmarks/NAME_peers.* that puts peers beside it in the same
# run. Output also goes to out/bench/NAME.txt. Install the peers first with
# `bash tools/scripts/install-deps.sh --bench`.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bench_dir="$root/build/benchmarks"
out="$root/out/bench"
mkdir -p "$out"
if [[ -z "${VDBSCAN_DATA:-}" && -d "$root/../shared/data" ]]; then
  export VDBSCAN_DATA=$(cd "$root/../shared/data" && pwd)
fi
suites=("$@")
if (( ${#suites[@]} == 0 )); then
  for exe in "$bench_dir"/bench_*; do
    [[ -x "$exe" ]] && suites+=("$(basename "$exe" | sed 's/^bench_//')")
  done
fi
if (( ${#suites[@]} == 0 )); then
  echo "run.sh: no benchmarks built in $bench_dir (run tools/scripts/build.sh first)" >&2
  exit 2
fi
for s in "${suites[@]}"; do
  exe="$bench_dir/bench_$s"
  [[ -x "$exe" ]] || { echo "run.sh: no suite '$s' ($exe missing)" >&2; exit 2; }
  {
    echo "== suite $s: $(date -u +%FT%TZ), $(nproc) cores, $(uname -m)"
    "$exe" --benchmark_counters_tabular=true
    for peer in "$root/benchmarks/${s}_peers".*; do
      [[ -e "$peer" ]] || continue
      echo "-- peers: $(basename "$peer")"
      case "$peer" in
        *.py) /usr/bin/python3 "$peer" ;;
        *.sh) bash "$peer" ;;
      esac
    done
  } 2>&1 | tee "$out/$s.txt"
done

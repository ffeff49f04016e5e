#!/usr/bin/env bash
# Runs the benchmark suites and keeps their tables in out/bench/SUITE.txt; nothing here is run
# by the tests. A thin wrapper over `vdbscan bench` (see `build/vdbscan bench --help`):
#   bash benchmarks/run.sh            # every suite
#   bash benchmarks/run.sh render     # one suite
# Install the peers first with `bash tools/scripts/install-deps.sh --bench`.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
if [[ -z "${VDBSCAN_DATA:-}" && -d "$root/../shared/data" ]]; then
  export VDBSCAN_DATA=$(cd "$root/../shared/data" && pwd)
fi
[[ -x "$root/build/vdbscan" ]] || { echo "run.sh: build first (bash tools/scripts/build.sh)" >&2; exit 2; }
exec "$root/build/vdbscan" bench --out "$root/out/bench" "$@"

#!/usr/bin/env bash
# Installs what is missing, builds, and runs the whole test suite with ctest.
# Tests that need the real data in ../shared/data find it through $VDBSCAN_DATA (set here when
# that folder exists) and skip with a message otherwise.
# Usage: bash tools/scripts/test.sh
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
bash "$root/tools/scripts/install-deps.sh"
bash "$root/tools/scripts/build.sh"
if [[ -z "${VDBSCAN_DATA:-}" && -d "$root/../shared/data" ]]; then
  export VDBSCAN_DATA=$(cd "$root/../shared/data" && pwd)
fi
echo "test: VDBSCAN_DATA=${VDBSCAN_DATA:-<unset: real-data tests will skip>}"
cd "$root/build"
ctest --output-on-failure -j"$(nproc 2>/dev/null || echo 2)"

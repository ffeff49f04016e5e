#!/usr/bin/env bash
# Configures and builds vdbscan (Release) into ./build. Usage: bash tools/scripts/build.sh
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
cd "$root"
# ccache keys on paths relative to the checkout, so another clone of the tree reuses the cache.
export CCACHE_BASEDIR="$root"
jobs=$(nproc 2>/dev/null || echo 2)
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j"$jobs"

#!/usr/bin/env bash
# The sanitizer job (docs/reliability.md): AddressSanitizer + UBSan (VDBSCAN_SANITIZE) in
# build-asan, building only the core, io and fuzz-replay suites and running them with
# `ctest -L '^(core|io|fuzz)$'`. Any invalid access or undefined behaviour aborts the test.
# Usage: bash tools/scripts/sanitize.sh [build-dir]
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
build="${1:-$root/build-asan}"
start=$(date +%s)
# -O1 -g1: line tables for the reports' stack traces at a fraction of the compile time of full
# debug information; NDEBUG as in the release build, so the same code paths are checked.
cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=Debug "-DCMAKE_CXX_FLAGS_DEBUG=-O1 -g1 -DNDEBUG" \
  -DVDBSCAN_SANITIZE=ON -DVDBSCAN_BUILD_BENCHMARKS=OFF -DVDBSCAN_BUILD_PYTHON=OFF >/dev/null
cmake --build "$build" -j"$(nproc 2>/dev/null || echo 2)" --target test_core test_io test_fuzz
built=$(date +%s)
cd "$build"
ASAN_OPTIONS="detect_leaks=0:abort_on_error=1" UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1" \
  ctest -L '^(core|io|fuzz)$' --output-on-failure -j"$(nproc 2>/dev/null || echo 2)"
echo "sanitize: build $((built - start)) s, tests $(($(date +%s) - built)) s"

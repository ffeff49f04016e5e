#!/usr/bin/env bash
# Checks the formatter (.clang-format) and the linter (.clang-tidy) on the tracked C++ sources.
# Usage: bash tools/scripts/lint.sh [--fix] [--tidy-all | --tidy-since REF] [--no-tidy]
#   (default)        format check on every file; clang-tidy on the files changed since the
#                    previous commit (HEAD~1), or on all when there is no history
#   --fix            reformat in place instead of checking
#   --tidy-all       clang-tidy on every library, tool, test and benchmark source (slow: ~as long
#                    as a build)
#   --tidy-since REF clang-tidy on the sources changed since REF (e.g. origin/main)
#   --no-tidy        only the format check
# clang-tidy needs build/compile_commands.json (bash tools/scripts/build.sh writes it).
# Exits non-zero on the first kind of failure, after listing every finding of that kind.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
cd "$root"

fix=0 tidy=since ref=HEAD~1
while (( $# )); do
  case "$1" in
    --fix) fix=1 ;;
    --tidy-all) tidy=all ;;
    --tidy-since) tidy=since; ref=${2:?--tidy-since needs a git ref}; shift ;;
    --no-tidy) tidy=none ;;
    -h|--help) sed -n '2,12p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "lint: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
  shift
done

for tool in clang-format clang-tidy; do
  command -v "$tool" >/dev/null || { echo "lint: $tool is not installed (bash tools/scripts/install-deps.sh)" >&2; exit 2; }
done

mapfile -t sources < <(git ls-files '*.h' '*.cc')
if (( fix )); then
  clang-format -i "${sources[@]}"
  echo "lint: formatted ${#sources[@]} files"
else
  if ! clang-format --dry-run --Werror "${sources[@]}" 2>/tmp/lint-format.$$; then
    grep -E '^[^ ].*: (error|warning):' /tmp/lint-format.$$ | cut -d: -f1 | sort -u | sed 's/^/  not formatted: /'
    rm -f /tmp/lint-format.$$
    echo "lint: run 'bash tools/scripts/lint.sh --fix' to format" >&2
    exit 1
  fi
  rm -f /tmp/lint-format.$$
  echo "lint: ${#sources[@]} files formatted"
fi

[[ "$tidy" == none ]] && exit 0
[[ -f build/compile_commands.json ]] || { echo "lint: build/compile_commands.json missing: build first (bash tools/scripts/build.sh)" >&2; exit 2; }
if [[ "$tidy" == since ]] && git rev-parse -q --verify "$ref^{commit}" >/dev/null; then
  mapfile -t units < <(git diff --name-only --diff-filter=AM "$ref" -- '*.cc')
else
  mapfile -t units < <(git ls-files '*.cc')
fi
# Only translation units the build knows (a .cc of a target that is not built has no flags).
known=()
for u in "${units[@]}"; do grep -q "\"file\": \"$root/$u\"" build/compile_commands.json && known+=("$u"); done
if (( ${#known[@]} == 0 )); then
  echo "lint: clang-tidy: no changed sources to check"
  exit 0
fi
echo "lint: clang-tidy on ${#known[@]} sources"
jobs=$(nproc 2>/dev/null || echo 2)
# GCC-only flags in the compile database are dropped; findings are errors (.clang-tidy).
log=$(mktemp)
trap 'rm -f "$log"' EXIT
status=0
printf '%s\n' "${known[@]}" | xargs -P "$jobs" -n 1 clang-tidy -p build --quiet \
  --extra-arg=-Wno-unknown-warning-option --extra-arg=-Wno-ignored-optimization-argument \
  >"$log" 2>/dev/null || status=$?
if (( status != 0 )) || grep -qE '(error|warning):' "$log"; then
  grep -E '(error|warning):' -A3 "$log" || true
  echo "lint: clang-tidy found problems (exit $status) in the sources above" >&2
  exit 1
fi
echo "lint: clang-tidy clean"

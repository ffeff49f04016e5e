#!/usr/bin/env bash
# The main job on a built-in default: installs what is missing, builds, simulates a turntable
# data set of a built-in scene and describes what it wrote.
# Usage: bash tools/scripts/demo.sh [OUT_DIR]   (default: out/demo)
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
out=${1:-$root/out/demo}
bash "$root/tools/scripts/install-deps.sh"
bash "$root/tools/scripts/build.sh"
vdbscan="$root/build/vdbscan"
"$vdbscan" simulate turntable --scene torus --views 36 --out "$out/dataset"
"$vdbscan" info "$out/dataset"

#!/usr/bin/env bash
# The main job on a built-in default: installs what is missing, builds, simulates a turntable
# data set of the built-in torus (36 views from 45 degrees above, so the hole is visible), and
# reconstructs it: visual hull on the sparse carving engine (with the turntable plane the
# simulator records, which removes the cone under the torus), then generalized voxel colouring
# (`--method gvc`), which carves the cap over the hole that no silhouette can carve, dual
# marching cubes, colours. (`--method hull` stops after the hull: 2 pieces, +15 % volume.)
# Usage: bash tools/scripts/demo.sh [OUT_DIR]   (default: out/demo)
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
out=${1:-$root/out/demo}
bash "$root/tools/scripts/install-deps.sh"
bash "$root/tools/scripts/build.sh"
vdbscan="$root/build/vdbscan"
"$vdbscan" simulate turntable --scene torus --views 36 --elevation 45 --out "$out/dataset"
"$vdbscan" reconstruct "$out/dataset" --resolution 128 --method gvc --out "$out/reconstruction"
"$vdbscan" info "$out/reconstruction/mesh.ply"
echo "demo: open $out/reconstruction/preview.png (photograph | reconstruction) or mesh.ply in MeshLab"

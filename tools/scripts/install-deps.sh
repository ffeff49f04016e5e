#!/usr/bin/env bash
# Installs the Debian 12 packages vdbscan builds and tests with, only those that are missing.
# Needs root (or sudo). Usage: bash tools/scripts/install-deps.sh [--bench]
#   --bench  also the peers the benchmarks compare against (VTK, scikit-image, SciPy, Open3D, OpenCV, OctoMap)
set -euo pipefail

packages=(build-essential cmake ccache pkg-config
  libopenvdb-dev libboost-iostreams-dev libopencv-dev libeigen3-dev libtbb-dev libceres-dev
  libgtest-dev libgmock-dev libbenchmark-dev libcli11-dev nlohmann-json3-dev libembree-dev libgdcm-dev zlib1g-dev
  libnanoflann-dev clang-format clang-tidy)
# The Python module and its tests (docs/python.md), pyopenvdb for the interop test, and the
# viewer's three.js and the headless browser its tests run in (docs/viewer.md).
packages+=(pybind11-dev python3-pybind11 python3-dev python3-pytest python3-numpy python3-openvdb
  libjs-three chromium)
# The OctoMap agreement test of test_fusion (docs/range-scans.md).
packages+=(liboctomap-dev)
# `mpirun -np N vdbscan ct` and its test (docs/scaling.md).
packages+=(libopenmpi-dev openmpi-bin)
if [[ "${1:-}" == "--bench" ]]; then
  packages+=(python3-vtk9 python3-skimage python3-numpy python3-scipy python3-open3d python3-opencv liboctomap-dev octomap-tools time)
fi

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if (( ${#missing[@]} == 0 )); then
  echo "install-deps: all ${#packages[@]} packages present"
  exit 0
fi
echo "install-deps: installing ${missing[*]}"
SUDO=""
if [[ $(id -u) -ne 0 ]]; then
  command -v sudo >/dev/null || { echo "install-deps: need root or sudo to install: ${missing[*]}" >&2; exit 1; }
  SUDO=sudo
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"

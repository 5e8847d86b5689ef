#!/usr/bin/env bash
# Installs the Debian packages vsl needs (idempotent), then configures and builds.
# Usage: scripts/setup.sh [--deps-only] [--with PKG]... [--cmake -DX=Y]... [build-dir [target...]]
#   (default: build, all targets; --deps-only installs and stops; --with adds a package the
#   caller needs, e.g. clang for scripts/fuzz.sh; --cmake passes a configure option)
set -euo pipefail
cd "$(dirname "$0")/.."
DEPS_ONLY=0
EXTRA_PKGS=()
CMAKE_EXTRA=()
while [ $# -gt 0 ]; do
  case "$1" in
    --deps-only) DEPS_ONLY=1; shift ;;
    --with) EXTRA_PKGS+=("$2"); shift 2 ;;
    --cmake) CMAKE_EXTRA+=("$2"); shift 2 ;;
    --*) echo "setup: unknown option $1" >&2; exit 2 ;;
    *) break ;;
  esac
done
BUILD_DIR="${1:-build}"
shift || true
TARGETS=("$@")
# libgloo-dev: Gloo's headers, which LibTorch's c10d headers include (distributed training,
# agents/communicator.cc); python3-torch: torchrun; openmpi-bin: mpirun (docs/distributed.md
# recipes); pybind11-dev, python3-dev: the Python module (python/, CMake option VSL_PYTHON),
# python3-pytest: its tests (ctest python_tests); hdf5-tools: h5dump and h5ls, with which
# scripts/breakdown_onset.py reads `vsl evaluate --out` files. libopenblas0-serial: the BLAS
# every vsl binary links explicitly, with its kernel pinned (src/util/blas.h; CMake fails
# without it unless -DVSL_OWN_BLAS=OFF).
PKGS=(build-essential cmake ninja-build pkg-config libopenblas0-serial
      libtorch-dev libeigen3-dev libtbb-dev libcli11-dev libhdf5-dev hdf5-tools
      libtomlplusplus-dev nlohmann-json3-dev libgtest-dev libgmock-dev libbenchmark-dev
      libplplot-dev plplot-driver-cairo python3-torch python3-numpy coinor-libipopt-dev
      zlib1g-dev
      sumo
      libgloo-dev openmpi-bin
      pybind11-dev python3-dev python3-pytest)
PKGS+=("${EXTRA_PKGS[@]}")
missing=()
for p in "${PKGS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ "${#missing[@]}" -gt 0 ]; then
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  echo "setup: installing ${missing[*]}"
  $SUDO apt-get update -q
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q "${missing[@]}"
fi
[ "$DEPS_ONLY" -eq 1 ] && exit 0
cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=Release "${CMAKE_EXTRA[@]}"
# Two cores, and LibTorch translation units need ~1.5 GB each: -j2 is the safe maximum.
if [ "${#TARGETS[@]}" -gt 0 ]; then
  cmake --build "$BUILD_DIR" -j "${VSL_JOBS:-2}" --target "${TARGETS[@]}"
else
  cmake --build "$BUILD_DIR" -j "${VSL_JOBS:-2}"
fi

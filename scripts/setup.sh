#!/usr/bin/env bash
# Installs the Debian packages vsl needs (idempotent), then configures and builds.
# Usage: scripts/setup.sh [build-dir [target...]]   (default: build, all targets)
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR="${1:-build}"
shift || true
TARGETS=("$@")
PKGS=(build-essential cmake ninja-build pkg-config
      libtorch-dev libeigen3-dev libtbb-dev libcli11-dev libhdf5-dev
      libtomlplusplus-dev nlohmann-json3-dev libgtest-dev libgmock-dev libbenchmark-dev
      libplplot-dev plplot-driver-cairo python3-torch python3-numpy)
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
cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=Release
# Two cores, and LibTorch translation units need ~1.5 GB each: -j2 is the safe maximum.
if [ "${#TARGETS[@]}" -gt 0 ]; then
  cmake --build "$BUILD_DIR" -j "${VSL_JOBS:-2}" --target "${TARGETS[@]}"
else
  cmake --build "$BUILD_DIR" -j "${VSL_JOBS:-2}"
fi

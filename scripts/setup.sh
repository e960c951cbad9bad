#!/usr/bin/env bash
# Installs the Debian 12 packages cider needs (only those missing), then configures and builds
# a Release tree in ./build. Usage: scripts/setup.sh [extra cmake args...]
# CIDER_TARGETS="a b" builds only those targets (default: everything).
set -euo pipefail
cd "$(dirname "$0")/.."

packages=(build-essential cmake pkg-config libeigen3-dev nlohmann-json3-dev doctest-dev
          libbullet-dev libbenchmark-dev libcli11-dev python3-numpy libzmq3-dev cppzmq-dev
          libprotobuf-dev protobuf-compiler  # cider::metrics: TensorBoard event files (--tensorboard)
          pybind11-dev python3-dev python3-matplotlib  # the Python module cider (python/) and its example's plot
          clang libclang-rt-dev)  # clang: the fuzzers (scripts/fuzz.sh)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "[setup] installing: ${missing[*]}"
  sudo_cmd=""
  [ "$(id -u)" -ne 0 ] && sudo_cmd="sudo"
  $sudo_cmd apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo_cmd apt-get install -y -qq "${missing[@]}" >/dev/null
fi

jobs=$(nproc 2>/dev/null || echo 2)
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release "$@" >/dev/null
if [ -n "${CIDER_TARGETS:-}" ]; then
  # shellcheck disable=SC2086
  cmake --build build -j"$jobs" --target $CIDER_TARGETS
else
  cmake --build build -j"$jobs"
fi

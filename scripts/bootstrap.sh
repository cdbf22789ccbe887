#!/usr/bin/env bash
# Installs what is missing (Debian 12 packages, as root or through sudo), then configures and
# builds granula into build/. Safe to run again: it installs and rebuilds only what changed.
set -euo pipefail
cd "$(dirname "$0")/.."

packages=(build-essential cmake pkg-config libopenmpi-dev openmpi-bin libeigen3-dev
          libhdf5-openmpi-dev libmetis-dev libgtest-dev libtomlplusplus-dev libcli11-dev libcairo2-dev
          python3-h5py python3-numpy python3-matplotlib python3-pytest python3-tomli-w)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "granula: installing ${missing[*]}"
  sudo=""
  [ "$(id -u)" -ne 0 ] && sudo="sudo"
  $sudo apt-get update -q
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -q --no-install-recommends "${missing[@]}"
fi

jobs=$(nproc 2>/dev/null || echo 2)
# CI (CI=true) treats the project's warnings as errors.
werror=OFF
[ "${CI:-}" = "true" ] && werror=ON
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DGRANULA_WERROR=$werror > build.configure.log 2>&1 || { cat build.configure.log; exit 1; }
cmake --build build -j "$jobs"
# Which vector kernels this CPU runs (the tests compare the builds it has; CI's log shows it).
echo "granula: built $(build/granula --version)"

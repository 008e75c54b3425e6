#!/usr/bin/env bash
# Installs diffusolve's build and test dependencies from Debian's packages. Idempotent: installs
# only what is missing, and runs apt-get update only when something is.
set -euo pipefail
packages=(build-essential cmake ninja-build pkg-config git python3
  libeigen3-dev coinor-libipopt-dev libnlopt-cxx-dev libceres-dev libspdlog-dev libcli11-dev
  libgtest-dev nlohmann-json3-dev libtomlplusplus-dev clang-format clang libclang-rt-14-dev
  librsvg2-bin libopenblas0-pthread
  libhdf5-dev python3-h5py python3-numpy libopenmpi-dev openmpi-bin libtorch-dev
  pybind11-dev python3-dev python3-scipy python3-pytest python3-torch)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#packages[@]} packages present"
  exit 0
fi
echo "install-deps: installing ${missing[*]}"
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"

#!/usr/bin/env bash
# Sets everything up: dependencies (Debian packages), configure, build. Safe to re-run.
#   BUILD_DIR (default build), DS_WERROR (default OFF), JOBS (default: cores)
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
BUILD_DIR=${BUILD_DIR:-build}
cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=Release -DDS_WERROR="${DS_WERROR:-OFF}"
cmake --build "$BUILD_DIR" -j "${JOBS:-$(nproc)}"

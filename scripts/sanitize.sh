#!/usr/bin/env bash
# Builds the whole tree (plugins included) with AddressSanitizer + UndefinedBehaviorSanitizer in
# build-asan/ and runs the test suite there. Any sanitizer report aborts the test that hit it
# (-fno-sanitize-recover=all, halt_on_error), so a green run means no report. CI runs this.
#   BUILD_DIR (default build-asan), JOBS (default: cores), CTEST_ARGS (extra ctest arguments)
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
BUILD_DIR=${BUILD_DIR:-build-asan}
cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=Release -DDS_SANITIZE=address,undefined \
  -DDS_WERROR="${DS_WERROR:-OFF}"
cmake --build "$BUILD_DIR" -j "${JOBS:-$(nproc)}"
# Leak checking is off: plugins stay mapped for the life of the process on purpose (RTLD_NODELETE)
# and Ipopt, OpenMPI and LibTorch keep process-lifetime allocations; everything else is on.
export ASAN_OPTIONS=detect_leaks=0:halt_on_error=1:abort_on_error=1:detect_stack_use_after_return=1
export UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1
# shellcheck disable=SC2086
ctest --test-dir "$BUILD_DIR" --output-on-failure -j2 ${CTEST_ARGS:-}

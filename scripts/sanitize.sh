#!/usr/bin/env bash
# Builds the whole tree (plugins included) with AddressSanitizer + UndefinedBehaviorSanitizer in
# build-asan/ and runs the test suite there. Any sanitizer report aborts the test that hit it
# (-fno-sanitize-recover=all, halt_on_error), so a green run means no report. CI runs this.
#   BUILD_DIR (default build-asan), JOBS (default: cores), CTEST_ARGS (extra ctest arguments),
#   DS_SANITIZE_TORCH (default ON; OFF leaves out the LibTorch parts, learn/ and the tasks'
#   tensor companions, which are most of the sanitizer compile time)
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
BUILD_DIR=${BUILD_DIR:-build-asan}
# -O1 for the instrumented code (instrumented Jet-heavy sources take many minutes per file at
# -O3); the uninstrumented task numerics (ds_uninstrumented_here) are compiled at -O3, so solves
# in the sanitizer suite run at the normal build's speed.
# (CMakeLists.txt, DS_SANITIZE_EXCLUDE, says which UBSan checks are left out and why). The
# benchmark programs are not built here (DS_BUILD_BENCH=OFF): no test runs them.
cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_FLAGS_RELEASE="-O1 -DNDEBUG" \
  -DCMAKE_C_FLAGS_RELEASE="-O1 -DNDEBUG" -DDS_SANITIZE=address,undefined \
  -DDS_WERROR="${DS_WERROR:-OFF}" -DDS_WITH_TORCH="${DS_SANITIZE_TORCH:-ON}" -DDS_BUILD_BENCH=OFF
cmake --build "$BUILD_DIR" -j "${JOBS:-$(nproc)}"
# Leak checking is off: plugins stay mapped for the life of the process on purpose (RTLD_NODELETE)
# and Ipopt, OpenMPI and LibTorch keep process-lifetime allocations; everything else is on.
export ASAN_OPTIONS=detect_leaks=0:halt_on_error=1:abort_on_error=1:detect_stack_use_after_return=1
export UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1
# shellcheck disable=SC2086
ctest --test-dir "$BUILD_DIR" --output-on-failure -j2 ${CTEST_ARGS:-}

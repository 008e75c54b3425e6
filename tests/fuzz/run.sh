#!/usr/bin/env bash
# Builds the libFuzzer targets (tests/fuzz) with Debian's clang and runs each for a bounded time
# on a scratch copy of the committed corpus. Exit 0 = no crash, no sanitizer report, no hang,
# no leak of exceptions other than ds::InvalidInput.
#   run.sh MAIN_BUILD_DIR [SECONDS_PER_TARGET (default 30)]   (ctest: Fuzz.Loaders)
#   run.sh MAIN_BUILD_DIR --seeds      rewrites the generated seeds of tests/fuzz/corpus
#   FUZZ_KEEP=1 keeps new interesting inputs: copy them into tests/fuzz/corpus to commit them.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
main_build=$(cd "$1" && pwd)
arg=${2:-30}
out=$main_build/fuzz
command -v clang++ > /dev/null || { echo "run.sh: clang++ missing (apt-get install clang)"; exit 1; }
cmake -S "$here" -B "$out" -G Ninja -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ \
  -DCMAKE_BUILD_TYPE=Release -DDS_BUILD_DIR="$main_build" > "$out.cmake.log" 2>&1 ||
  { cat "$out.cmake.log"; exit 1; }
cmake --build "$out" -j "${JOBS:-2}" > "$out.build.log" 2>&1 || { tail -40 "$out.build.log"; exit 1; }
if [ "$arg" = "--seeds" ]; then
  "$out/make_seeds" "$here/corpus"
  exit 0
fi
export ASAN_OPTIONS=detect_leaks=0:abort_on_error=1 UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1
total_runs=0
for t in dataset model sweep journal; do
  scratch=$(mktemp -d /tmp/ds_fuzz_${t}_XXXXXX)
  cp -r "$here/corpus/$t/." "$scratch/"
  log=$out/fuzz_$t.log
  # -timeout: a single input taking > 10 s is a hang; -rss_limit_mb: a runaway allocation is a bug.
  if ! (cd "$out" && ./fuzz_$t -max_total_time="$arg" -timeout=10 -rss_limit_mb=2048 \
          -max_len=65536 -print_final_stats=1 "$scratch" > "$log" 2>&1); then
    echo "fuzz_$t: FAILED (crash, sanitizer report or hang); the input is saved in $out:"
    tail -60 "$log"
    exit 1
  fi
  runs=$(grep -oE "stat::number_of_executed_units: *[0-9]+" "$log" | grep -oE "[0-9]+$")
  corpus=$(ls "$scratch" | wc -l)
  echo "fuzz_$t: $runs executions in ${arg} s, 0 crashes, corpus $(ls "$here/corpus/$t" | wc -l) -> $corpus inputs"
  total_runs=$((total_runs + runs))
  [ "${FUZZ_KEEP:-0}" = 1 ] && echo "  new corpus kept in $scratch" || rm -rf "$scratch"
done
echo "fuzz: $total_runs executions over 4 targets, 0 crashes"

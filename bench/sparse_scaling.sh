#!/usr/bin/env bash
# The sparse derivative path as the collocation example grows (issue 18): ds_sparse_scaling at
# N = 99, 999 and 9,999 intervals (n = 500, 5,000 and 50,000), side by side, with a worker solving
# each size with Ipopt from a straight-line guess. Writes bench/results/sparse/scaling.txt; then
# bench/results/sparse/task_eval.txt: ds_task_eval on the example at its default n = 5,000 (the
# tool a new user runs first), with its wall time and peak memory; and torch.txt, the LibTorch
# companion (OUT overrides bench/results).
#   Usage: bench/sparse_scaling.sh [sizes]   (default 99,999,9999)   BUILD (default build)
set -euo pipefail
cd "$(dirname "$0")/.."
source bench/lib.sh
bench_setup
sizes=${1:-99,999,9999}
mkdir -p "$out/sparse"
{
  echo "$machine"
  echo "revision $rev"
  echo "command: bench/sparse_scaling.sh $sizes (BUILD=$build)"
  "$build/bench/ds_sparse_scaling" "$build/examples/libcartpole_collocation.so" \
    --option intervals --sizes "$sizes" --reps 20
} | tee "$out/sparse/scaling.txt"
# ds_task_eval on the example at n = 5,000, with the tool's own wall time and peak memory.
{
  echo "$machine"
  echo "revision $rev"
  echo "command: bench/sparse_scaling.sh (BUILD=$build): /usr/bin/time -v ds_task_eval libcartpole_collocation.so --reps 20"
  /usr/bin/time -v "$build/bench/ds_task_eval" "$build/examples/libcartpole_collocation.so" \
    --reps 20 2> "$out/sparse/.time.txt"
  grep -E 'Elapsed \(wall clock\)|Maximum resident set size' "$out/sparse/.time.txt" | sed 's/^\s*/  tool: /'
  rm -f "$out/sparse/.time.txt"
} | tee "$out/sparse/task_eval.txt"
# The LibTorch companion (cdm's violation loss) on the same example.
if [ -x "$build/bench/ds_torch_collocation" ]; then
  {
    echo "$machine"
    echo "revision $rev"
    echo "command: bench/sparse_scaling.sh (BUILD=$build): ds_torch_collocation --sizes 99,999 --batch 32"
    "$build/bench/ds_torch_collocation" --sizes 99,999 --batch 32
  } | tee "$out/sparse/torch.txt"
fi

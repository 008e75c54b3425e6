#!/usr/bin/env bash
# Evaluation costs of the shipped tasks (ds_task_eval: constraints, constraint_jacobian,
# lagrangian_hessian, objective gradient), one file per task:
#   bench/results/<task>/task_eval.txt (OUT overrides bench/results). cr3bp's is written by
#   bench/cr3bp.sh with its other figures.
#   Usage: bench/task_eval.sh [task ...]   (default: two_car quadrotor)   BUILD (default build)
set -euo pipefail
cd "$(dirname "$0")/.."
source bench/lib.sh
bench_setup
tasks=("$@")
[ ${#tasks[@]} -gt 0 ] || tasks=(two_car quadrotor)
for t in "${tasks[@]}"; do
  mkdir -p "$out/$t"
  { echo "$machine"; echo "revision $rev"; "$build/bench/ds_task_eval" "$t" --reps 100; } |
    tee "$out/$t/task_eval.txt"
done

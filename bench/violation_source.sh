#!/usr/bin/env bash
# cdm's two sources of V side by side (violation_source=companion: the task's LibTorch companion;
# task: the plugin's own constraints and sparse Jacobian, diffusolve/learn/task_violation.hpp):
# the same short cdm training from each on the shipped data/<task>/train.h5 (seed 1), with the
# wall time per epoch and the last epoch's losses and capped violation weight. two_car and
# quadrotor: the same V (torch_task_test), so the losses agree; cr3bp: the companion as the
# shipped cdm was trained (fixed-step RK4, 40 steps per piece), the task with its adaptive
# integrator. Writes $OUT/violation_source.txt (OUT default bench/results).
#   EPOCHS (3)  THREADS (2)  BUILD (build)
set -euo pipefail
cd "$(dirname "$0")/.."
source bench/lib.sh
bench_setup
epochs=${EPOCHS:-3} threads=${THREADS:-2}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
{
  echo "$machine"
  echo "revision $rev; cdm, $epochs epochs, seed 1, --threads $threads, data/<task>/train.h5"
  printf "%-10s %-10s %6s %8s %14s %14s %14s %8s\n" task source batch "s/epoch" "train loss" \
    "diffusion" "violation" weight
  for task in two_car quadrotor cr3bp; do
    batch=1024 extra=()
    [ "$task" = cr3bp ] && batch=256
    for src in companion task; do
      extra=(--generator-opt "violation_source=$src")
      if [ "$task" = cr3bp ] && [ "$src" = companion ]; then
        extra+=(--generator-opt 'violation_task_options={"fixed_steps":40}')
      fi
      "$build/dsrun" train --task "$task" --generator cdm --data "data/$task/train.h5" \
        --out "$work/$task-$src.h5" --epochs "$epochs" --batch "$batch" --seed 1 \
        --threads "$threads" --no-progress "${extra[@]}" > "$work/log" 2>&1 || { cat "$work/log"; exit 1; }
      tail -1 "$work/$task-$src.h5.loss.csv" | awk -F, -v t="$task" -v s="$src" -v b="$batch" -v e="$epochs" \
        '{ printf "%-10s %-10s %6d %8.3f %14.6f %14.6f %14.6f %8.4f\n", t, s, b, $NF / e, $2, $3, $4, $5 }'
    done
  done
} | tee "$out/violation_source.txt"

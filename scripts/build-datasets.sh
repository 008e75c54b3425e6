#!/usr/bin/env bash
# Regenerates the shipped datasets (data/<task>/train.h5) with the exact commands we used.
# two_car: one collection (resumable: rerun after an interruption and it continues), then
# `dsrun data filter` into the float32 training set / solution bank. quadrotor and cr3bp: the
# committed shards of the at-scale collection, assembled (scripts/collect-at-scale.sh). Collections go to
# $COLLECT_DIR (default collections/, not in git). Usage: scripts/build-datasets.sh [TASK...]
#   JOBS (default: every core)   DSRUN (default build/dsrun)
# Paper scale on a cluster: the same commands under MPI with more conditions, e.g.
#   mpirun -np 256 build/dsrun collect --task two_car --solver slsqp --conditions 3000 \
#     --guesses 100 --seed 1 --jobs 1 --time-limit 5 --out two_car.h5
# or as a job array (--shard $SLURM_ARRAY_TASK_ID/64 --out part-$SLURM_ARRAY_TASK_ID.h5, then
# dsrun data merge part-*.h5 --out two_car.h5).
set -euo pipefail
cd "$(dirname "$0")/.."
dsrun=${DSRUN:-build/dsrun}
dir=${COLLECT_DIR:-collections}
jobs=${JOBS:-0}
mkdir -p "$dir"
tasks=("$@")
[ ${#tasks[@]} -gt 0 ] || tasks=(two_car quadrotor cr3bp)
for task in "${tasks[@]}"; do
  case $task in
    two_car)
      "$dsrun" collect --task two_car --solver slsqp --conditions 1000 --guesses 64 --seed 1 \
        --jobs "$jobs" --time-limit 5 --out "$dir/two_car.h5"
      src=$dir/two_car.h5 ;;
    quadrotor | cr3bp)
      # The shards of the at-scale collection (data/<task>/collection/, committed as they
      # finish; each shard's dsrun collect command is in its .json), merged and de-duplicated
      # across shards. scripts/collect-at-scale.sh collects the shards that are missing.
      scripts/collect-at-scale.sh --assemble "$task"
      continue ;;
    *) echo "unknown task $task (two_car, quadrotor, cr3bp)" >&2; exit 2 ;;
  esac
  mkdir -p "data/$task"
  "$dsrun" data filter "$src" --out "data/$task/train.h5" --float32
  "$dsrun" data info "data/$task/train.h5" | head -4
done

#!/usr/bin/env bash
# Regenerates the shipped datasets (data/<task>/train.h5) with the exact commands we used.
# Every task: the committed shards of the at-scale collection (data/<task>/collection/, each
# shard's dsrun collect command in its .json), merged, de-duplicated across shards and filtered
# into the float32 training set / solution bank by scripts/collect-at-scale.sh --assemble.
# --assemble collects nothing; scripts/collect-at-scale.sh without it collects the missing
# shards (resumable; collections go to its $COLLECT_DIR, not in git).
# Usage: scripts/build-datasets.sh [TASK...]   DSRUN (default build/dsrun)
# Paper scale on a cluster: the same commands under MPI with more conditions, e.g.
#   mpirun -np 256 build/dsrun collect --task two_car --solver slsqp --conditions 3000 \
#     --guesses 100 --seed 1 --jobs 1 --time-limit 5 --out two_car.h5
# or as a job array (--shard $SLURM_ARRAY_TASK_ID/64 --out part-$SLURM_ARRAY_TASK_ID.h5, then
# dsrun data merge part-*.h5 --out two_car.h5).
set -euo pipefail
cd "$(dirname "$0")/.."
dsrun=${DSRUN:-build/dsrun}
tasks=("$@")
[ ${#tasks[@]} -gt 0 ] || tasks=(two_car quadrotor cr3bp)
for task in "${tasks[@]}"; do
  case $task in
    two_car | quadrotor | cr3bp) DSRUN=$dsrun scripts/collect-at-scale.sh --assemble "$task" ;;
    *) echo "unknown task $task (two_car, quadrotor, cr3bp)" >&2; exit 2 ;;
  esac
done

#!/usr/bin/env bash
# The uniform-start collections at the data-at-scale targets (two_car >= 100k verified optima
# in the training set, quadrotor >= 50k): the baseline that a bootstrapped collection is
# compared with, and training data. Hours on this machine: run it in the background; it is
# resumable (stop it at any moment, run it again with the same arguments and it continues).
# Collections go to $COLLECT_DIR (default /work/collections, outside the work tree).
#   Usage: scripts/collect-at-scale.sh [two_car] [quadrotor] [cr3bp]
#   JOBS (default 1: one core stays free)   DSRUN (default build/dsrun)
# Sizes: two_car 2500 sampled conditions x 64 guesses (160k attempts; at about 70% kept after
# the filter, ~110k optima), quadrotor 2400 x 25 (60k attempts; ~89% kept, ~53k), cr3bp the
# 12-thrust grid x 2500 (30k attempts; ~83% verified, about 2k per thrust after the filter).
# Then: dsrun data filter $COLLECT_DIR/<task>.h5 --out data/<task>/train.h5 --float32
set -euo pipefail
cd "$(dirname "$0")/.."
dsrun=${DSRUN:-build/dsrun}
dir=${COLLECT_DIR:-/work/collections}
jobs=${JOBS:-1}
mkdir -p "$dir"
tasks=("$@")
[ ${#tasks[@]} -gt 0 ] || tasks=(two_car quadrotor)
for task in "${tasks[@]}"; do
  case $task in
    two_car)
      "$dsrun" collect --task two_car --solver slsqp --conditions 2500 --guesses 64 --seed 1 \
        --jobs "$jobs" --time-limit 5 --no-progress --out "$dir/two_car_scale.h5" ;;
    quadrotor)
      "$dsrun" collect --task quadrotor --solver ipopt --conditions 2400 --guesses 25 --seed 1 \
        --jobs "$jobs" --time-limit 10 --no-progress --out "$dir/quadrotor_scale.h5" ;;
    cr3bp)
      # Rounds of 25 guesses per thrust: whenever it stops, every thrust has its share.
      "$dsrun" collect --task cr3bp --solver slsqp --grid --guesses 2500 --seed 1 \
        --jobs "$jobs" --time-limit 60 --interleave 25 --no-progress \
        --out "$dir/cr3bp_scale.h5" ;;
    *) echo "unknown task $task (two_car, quadrotor, cr3bp)" >&2; exit 2 ;;
  esac
done

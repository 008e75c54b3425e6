#!/usr/bin/env bash
# What the constrained diffusion model's violation term does: trains cdm on the same data, seed
# and epochs under several (violation_schedule, violation_grad_cap, lambda) settings and prints,
# for each and for the dm it is compared with, the raw samples' violation V (mean, q25, median)
# over SAMPLES guesses at the protocol conditions, and the training time.
#   TASK (quadrotor)  CONFIGS ("inverse_k:1:1 inverse_k:0.1:1 alpha_bar:1:1 low_noise:1:1",
#   each SCHEDULE:CAP:LAMBDA)  EPOCHS (600)  BATCH (1024)  SAMPLES (600)  THREADS (0: all)
#   DM (the dm model to compare with; default data/TASK/dm.h5)  OUT (/work/cdm_violation/TASK)
#   BUILD_DIR (build). Trained models are kept in OUT; a config whose model exists is not
#   retrained, so the script resumes.
set -euo pipefail
cd "$(dirname "$0")/.."
build=${BUILD_DIR:-build}
task=${TASK:-quadrotor}
configs=${CONFIGS:-"inverse_k:1:1 inverse_k:0.1:1 alpha_bar:1:1 low_noise:1:1"}
epochs=${EPOCHS:-600} batch=${BATCH:-1024} samples=${SAMPLES:-600} threads=${THREADS:-0}
dm=${DM:-data/$task/dm.h5} out=${OUT:-/work/cdm_violation/$task}
mkdir -p "$out"
source bench/lib.sh
machine_line
echo "revision $(revision)"
echo "task $task, data data/$task/train.h5, $epochs epochs, batch $batch, $samples raw samples (seed 1)"
printf "%-26s %10s %12s %10s %10s\n" model "train [s]" "raw V mean" "raw V q25" "raw V med"
rawv() {  # NAME MODEL GENERATOR SECONDS
  "$build/dsrun" --task "$task" --generator "$3" --model "$2" --raw-only --samples "$samples" \
    --seed 1 -q --json "$out/$1.json" 2> "$out/$1.err" || { echo "$1: run failed"; return; }
  python3 - "$out/$1.json" "$1" "$4" <<'PY'
import json, sys
v = json.load(open(sys.argv[1]))["violation_raw"]
print("%-26s %10s %12.4g %10.4g %10.4g" % (sys.argv[2], sys.argv[3], v["mean"], v["q25"], v["median"]))
PY
}
rawv dm "$dm" dm "-"
for c in $configs; do
  IFS=: read -r sched cap lambda <<< "$c"
  name=cdm-$sched-cap$cap-l$lambda m=$out/$name.h5
  secs=-
  if [ ! -s "$m" ]; then
    start=$(date +%s)
    "$build/dsrun" train --task "$task" --generator cdm --data "data/$task/train.h5" --out "$m" \
      --epochs "$epochs" --batch "$batch" --seed 1 --threads "$threads" --lambda "$lambda" \
      --generator-opt violation_schedule="$sched" --generator-opt violation_grad_cap="$cap" \
      > "$out/$name.train.log" 2>&1 || { echo "$name: training failed ($out/$name.train.log)"; continue; }
    secs=$(($(date +%s) - start))
  fi
  rawv "$name" "$m" cdm "$secs"
done

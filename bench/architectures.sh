#!/usr/bin/env bash
# Benchmark: denoiser size vs quality. Trains the diffusion model with each architecture
# (hidden width x residual blocks) on the same data, seed and epochs, then evaluates each model
# with the paper's protocol: raw-sample violation V and raw feasible ratio, and, unless SOLVE=0,
# the feasible-optimal ratio and q25 time to solution. Prints parameters and training time too.
#   TASK (default cr3bp)  GENERATOR (dm)  ARCHS (default "128x2 256x3 512x4 1024x6")
#   EPOCHS (400)  BATCH (32)  SAMPLES (600)  SOLVE (0)  SOLVER (ipopt)  THREADS (0: all cores)
#   DATA (default data/TASK/train.h5: the training set)
#   TRAIN_EXTRA / EXTRA (more flags for train / run)  OUT (a temporary directory)  BUILD_DIR
set -euo pipefail
cd "$(dirname "$0")/.."
build=${BUILD_DIR:-build}
task=${TASK:-cr3bp} gen=${GENERATOR:-dm} archs=${ARCHS:-"128x2 256x3 512x4 1024x6"}
epochs=${EPOCHS:-400} batch=${BATCH:-32} samples=${SAMPLES:-600} solve=${SOLVE:-0}
out=${OUT:-$(mktemp -d /tmp/ds_arch_XXXXXX)}
data=${DATA:-data/$task/train.h5}
mkdir -p "$out"
source bench/lib.sh
machine_line
echo "task $task, generator $gen, $epochs epochs, batch $batch, data $data (SHA-256 $(sha256sum "$data" | cut -c1-12))"
"$build/dsrun" data info "$data" > "$out/data_info.txt"
sed -n 1,3p "$out/data_info.txt"
printf "%-8s %10s %10s %10s %12s %11s %9s %8s %10s\n" arch params "train [s]" "val loss" \
  "raw V mean" "raw V med" "raw feas" ratio "q25 t [s]"
for a in $archs; do
  h=${a%x*} b=${a#*x} m=$out/$gen-$a.h5
  start=$(date +%s.%N)
  "$build/dsrun" train --task "$task" --generator "$gen" --data "$data" --out "$m" \
    --epochs "$epochs" --batch "$batch" --seed 1 --threads "${THREADS:-0}" \
    --generator-opt hidden="$h" --generator-opt blocks="$b" ${TRAIN_EXTRA:-} > "$out/$a.train.log" 2>&1 \
    || { echo "$a: training failed (see $out/$a.train.log)"; continue; }
  secs=$(python3 -c "import sys; print('%.0f' % (float(sys.argv[2]) - float(sys.argv[1])))" "$start" "$(date +%s.%N)")
  mode=(--raw-only)
  [ "$solve" = 1 ] && mode=(--solver "${SOLVER:-ipopt}")
  "$build/dsrun" --task "$task" --generator "$gen" --model "$m" "${mode[@]}" --samples "$samples" \
    --seed 1 -q --json "$out/$a.json" ${EXTRA:-} 2> "$out/$a.err" || { echo "$a: run failed"; continue; }
  /usr/bin/python3 - "$out/$a.json" "$m" "$a" "$secs" <<'PY'
import json, sys
import h5py
s = json.load(open(sys.argv[1])); v = s["violation_raw"]
with h5py.File(sys.argv[2], "r") as f:
    params = sum(f["params"][k].size for k in f["params"].keys() if k.startswith("net."))
loss = open(sys.argv[2] + ".loss.csv").read().strip().splitlines()[-1].split(",")
head = open(sys.argv[2] + ".loss.csv").readline().strip().split(",")
val = float(loss[head.index("validation_loss")])
ratio = "-" if s.get("raw_only") else "%.3f" % s["feasible_optimal_ratio"]
q25 = "-" if s.get("raw_only") or not s["time_s"].get("count") else "%.4f" % s["time_s"]["q25"]
print("%-8s %10d %10s %10.4f %12.4g %11.4g %9.3f %8s %10s" % (sys.argv[3], params, sys.argv[4], val,
      v["mean"], v["median"], s["feasible_ratio_raw"], ratio, q25))
PY
done
echo "(models and JSON in $out)"

#!/usr/bin/env bash
# Benchmark: raw samples of learned models before any solver, side by side on the same protocol
# conditions and seed. For each model x sampler: raw violation V (mean, q25, median), raw
# feasible ratio, sampling time, and the spread of the samples' objective J (q5-q95) against
# the training set's, for each model its training x_range (the box x was scaled over).
#   TASK (quadrotor)  SAMPLERS ("ddim ddpm"; ddim:STEPS for other DDIM step counts,
#   ddim:STEPS:ETA for stochastic DDIM, e.g. ddim:50:1)
#   SAMPLES (600)  SEED (1)  BUILD_DIR (build)  PYTHON (/usr/bin/python3, with h5py)
#   OUT (a temporary directory: the runs' records)
#   MODELS: "LABEL=GENERATOR=MODEL ...", MODEL a path or REV:PATH (that file at git revision
#   REV), default: the shipped dm at HEAD and at REV_BEFORE (if set), e.g.
#   REV_BEFORE=fb65aba bench/raw_violation.sh   # the quadrotor dm before x_range=data
set -euo pipefail
cd "$(dirname "$0")/.."
build=${BUILD_DIR:-build}
py=${PYTHON:-/usr/bin/python3}
task=${TASK:-quadrotor} samplers=${SAMPLERS:-"ddim ddpm"}
samples=${SAMPLES:-600} seed=${SEED:-1}
out=${OUT:-$(mktemp -d /tmp/ds_rawv_XXXXXX)}
models=${MODELS:-"$([ -n "${REV_BEFORE:-}" ] && echo "before=dm=$REV_BEFORE:data/$task/dm.h5 ")now=dm=data/$task/dm.h5"}
mkdir -p "$out"
source bench/lib.sh
machine_line
echo "revision $(revision)"
echo "task $task, $samples raw samples (seed $seed) at the protocol conditions, one LibTorch thread"
"$py" - "data/$task/train.h5" <<'PY'
import sys, h5py, numpy as np
d = h5py.File(sys.argv[1], "r")["attempts"]
j = d["objective"][:][d["verified"][:].astype(bool)]
print("training set data/%s: %d optima, J q5-q95 %.4g .. %.4g" % (sys.argv[1].split("/")[1], len(j), *np.quantile(j, [0.05, 0.95])))
PY
printf "%-10s %-9s %-8s %-8s %10s %10s %10s %10s %11s %18s\n" model gen x_range sampler \
  "V mean" "V q25" "V median" "raw feas" "sample [s]" "J q5 .. q95"
for entry in $models; do
  IFS== read -r label gen spec <<< "$entry"
  file=$spec
  if [[ $spec == *:* ]]; then
    file=$out/$label-$gen.h5
    git show "$spec" > "$file" || { echo "$label: git show $spec failed"; continue; }
  fi
  [ -f "$file" ] || { echo "$label: no model file $file"; continue; }
  xr=$("$py" -c "import sys, json, h5py; print(json.loads(h5py.File(sys.argv[1], 'r').attrs['hyperparameters']).get('x_range', 'bounds'))" "$file")
  gs=$samplers
  [[ $gen == dm || $gen == cdm ]] || gs=-  # no sampler choice
  for s in $gs; do
    run=$out/$label-$gen-${s//:/-} sopt=()
    [ "$s" = - ] || sopt=(--generator-opt sampler="${s%%:*}")
    IFS=: read -r _ steps eta <<< "$s"
    [ -n "$steps" ] && sopt+=(--generator-opt steps="$steps")
    [ -n "$eta" ] && sopt+=(--generator-opt eta="$eta")
    "$build/dsrun" --task "$task" --generator "$gen" --model "$file" "${sopt[@]}" \
      --generator-opt threads=1 --raw-only --samples "$samples" --seed "$seed" -j 1 -q \
      --out "$run" 2> "$run.err" || { echo "$label $s: run failed ($run.err)"; continue; }
    "$py" - "$run" "$label" "$gen" "$xr" "$s" <<'PY'
import json, sys
import numpy as np
run, label, gen, xr, s = sys.argv[1:]
summ = json.load(open(run + "/summary.json"))
v = summ["violation_raw"]
j = np.array([json.loads(l)["objective"] for l in open(run + "/records.jsonl")])
print("%-10s %-9s %-8s %-8s %10.4g %10.4g %10.4g %10.4g %11.3g %8.4g .. %-8.4g" % (
    label, gen, xr, s, v["mean"], v["q25"], v["median"], summ["feasible_ratio_raw"],
    summ["sampling_time_s"], *np.quantile(j, [0.05, 0.95])))
PY
  done
done

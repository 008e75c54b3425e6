#!/usr/bin/env bash
# Benchmark: the diffusion samplers' quality/time trade-off (the paper names slow sampling as a
# limitation). For each task x generator x sampler: sampling time for SAMPLES guesses, raw-sample
# violation V (mean, median) and raw feasible ratio, and, unless SOLVE=0, the feasible-optimal
# ratio and the q25 time to solution (sampling + solving) after the solver.
#   TASKS (default two_car)  GENERATORS (default "dm cdm")  SOLVER (default ipopt)
#   SAMPLERS (default "ddpm ddim:100 ddim:50 ddim:20 ddim:10": ddpm = all K steps)
#   SAMPLES (600)  SEED (1)  SOLVE (1)  EXTRA (more dsrun flags)  BUILD_DIR (build)
set -euo pipefail
cd "$(dirname "$0")/.."
build=${BUILD_DIR:-build}
tasks=${TASKS:-two_car} gens=${GENERATORS:-"dm cdm"} solver=${SOLVER:-ipopt}
samplers=${SAMPLERS:-"ddpm ddim:100 ddim:50 ddim:20 ddim:10"}
samples=${SAMPLES:-600} seed=${SEED:-1} solve=${SOLVE:-1}
out=${OUT:-$(mktemp -d /tmp/ds_samplers_XXXXXX)}
mkdir -p "$out"
source bench/lib.sh
machine_line
printf "%-10s %-5s %-9s %11s %12s %11s %9s %8s %10s\n" task gen sampler "sample [s]" "raw V mean" \
  "raw V med" "raw feas" ratio "q25 t [s]"
for task in $tasks; do
  for g in $gens; do
    for s in $samplers; do
      opts=(--generator-opt "sampler=${s%%:*}")
      [[ $s == *:* ]] && opts+=(--generator-opt "steps=${s##*:}")
      f=$out/$task-$g-${s/:/}
      mode=(--raw-only)
      [ "$solve" = 1 ] && mode=(--solver "$solver")
      "$build/dsrun" --task "$task" --generator "$g" "${opts[@]}" "${mode[@]}" --samples "$samples" \
        --seed "$seed" -q --json "$f.json" ${EXTRA:-} 2> "$f.err" || { echo "$task $g $s: failed"; continue; }
      python3 - "$f.json" "$task" "$g" "$s" <<'PY'
import json, sys
s = json.load(open(sys.argv[1])); v = s["violation_raw"]
ratio = "-" if s.get("raw_only") else "%.3f" % s["feasible_optimal_ratio"]
q25 = "-" if s.get("raw_only") or not s["time_s"].get("count") else "%.4f" % s["time_s"]["q25"]
print("%-10s %-5s %-9s %11.3f %12.4g %11.4g %9.3f %8s %10s" % (sys.argv[2], sys.argv[3], sys.argv[4],
      s["sampling_time_s"], v["mean"], v["median"], s["feasible_ratio_raw"], ratio, q25))
PY
    done
  done
done
echo "(JSON summaries in $out)"

#!/usr/bin/env bash
# Benchmark: every generator on every task with the paper's protocol (docs/protocol.md):
# raw-sample violation (Table 3: mean +- std, q25, median, raw feasible ratio) and, after
# solving, the feasible-optimal ratio and time to solution (q25, speedup over uniform).
#   TASKS (default "two_car quadrotor cr3bp")  GENERATORS (default "uniform optimal-uniform
#   cvae-lstm dm cdm")  SOLVER (default: the task's protocol solver)  SAMPLES (default 600)  SEED (1)
#   MODEL_DIR (default: the shipped data/<task>/<generator>.h5)  EXTRA (more dsrun flags)
#   BUILD_DIR (default build). Prints one table per task; JSON summaries in $OUT (default a
#   temporary directory).
set -euo pipefail
cd "$(dirname "$0")/.."
build=${BUILD_DIR:-build}
tasks=${TASKS:-"two_car quadrotor cr3bp"}
gens=${GENERATORS:-"uniform optimal-uniform cvae-lstm dm cdm"}
solver=${SOLVER:-} samples=${SAMPLES:-600} seed=${SEED:-1}
out=${OUT:-$(mktemp -d /tmp/ds_gbench_XXXXXX)}
mkdir -p "$out"
source bench/lib.sh
machine_line
for task in $tasks; do
  echo "task $task, solver ${solver:-(protocol)}, $samples samples, seed $seed${EXTRA:+, $EXTRA}"
  for g in $gens; do
    model=()
    if [ -n "${MODEL_DIR:-}" ] && [ -f "$MODEL_DIR/$task/$g.h5" ]; then model=(--model "$MODEL_DIR/$task/$g.h5"); fi
    [ -n "$solver" ] && model+=(--solver "$solver")
    if ! "$build/dsrun" --task "$task" --generator "$g" "${model[@]}" \
        --samples "$samples" --seed "$seed" -q --json "$out/$task-$g.json" ${EXTRA:-} 2> "$out/$task-$g.err"; then
      echo "  $g: failed ($(head -c 200 "$out/$task-$g.err"))"
    fi
  done
  python3 - "$out" "$task" $gens <<'PY'
import json, os, sys
out, task, gens = sys.argv[1], sys.argv[2], sys.argv[3:]
rows = {}
for g in gens:
    p = os.path.join(out, f"{task}-{g}.json")
    if os.path.exists(p):
        rows[g] = json.load(open(p))
base = rows.get("uniform", {}).get("time_s", {}).get("q25")
print("  %-16s %8s %10s %8s %22s %9s %9s %8s %7s" % ("generator", "ratio", "q25 t [s]", "speedup",
      "raw V mean +- std", "raw q25", "raw med", "raw feas", "vendi"))
for g, s in rows.items():
    t, v = s["time_s"], s["violation_raw"]
    sp = base / t["q25"] if base and t["q25"] > 0 else float("nan")
    print("  %-16s %8.3f %10.4f %8.2f %11.4g +- %-9.3g %9.4g %9.4g %8.3f %7.2f" % (g,
          s["feasible_optimal_ratio"], t["q25"], sp, v["mean"], v["std"], v["q25"], v["median"],
          s["feasible_ratio_raw"], s["vendi_samples"]))
PY
done
echo "(JSON summaries in $out)"

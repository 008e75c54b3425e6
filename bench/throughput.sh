#!/usr/bin/env bash
# Benchmark: solves per second on two_car (uniform starts) for each solver at 1 and 2 worker
# processes. Prints one table; run from the repository root after scripts/setup.sh.
#   SAMPLES (default 60)  SEED (default 1)  BUILD_DIR (default build)  TASK (default two_car)
set -euo pipefail
cd "$(dirname "$0")/.."
build=${BUILD_DIR:-build}
samples=${SAMPLES:-60}
seed=${SEED:-1}
task=${TASK:-two_car}
out=$(mktemp -d /tmp/ds_bench_XXXXXX)
trap 'rm -rf "$out"' EXIT
source bench/lib.sh
machine_line
echo "task $task, $samples uniform starts, seed $seed, git $(git rev-parse --short HEAD 2>/dev/null || echo unknown)"
printf "%-8s %5s %10s %10s %10s %12s %12s\n" solver jobs solves/s wall_s ratio median_s q25_s
for solver in ipopt slsqp; do
  for jobs in 1 2; do
    "$build/dsrun" --task "$task" --solver "$solver" --samples "$samples" --seed "$seed" \
      --jobs "$jobs" -q --json "$out/$solver-$jobs.json"
    python3 - "$out/$solver-$jobs.json" "$solver" "$jobs" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
t = s["time_s"]
print("%-8s %5s %10.2f %10.2f %10.3f %12.4f %12.4f" % (sys.argv[2], sys.argv[3],
      s["solves_per_second"], s["wall_time_s"], s["feasible_optimal_ratio"], t["median"], t["q25"]))
PY
  done
done

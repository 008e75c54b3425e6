#!/usr/bin/env bash
# Benchmark: uniform multi-start on every task's protocol conditions with each solver:
# feasible-optimal ratio, conditions with at least one verified optimum, time per solve.
#   TASKS ("two_car quadrotor cr3bp")  SOLVERS ("ipopt slsqp")  SEED (1)  BUILD_DIR (build)
#   samples per task: SAMPLES_two_car (60) SAMPLES_quadrotor (20) SAMPLES_cr3bp (6)
#   CONDITIONS (protocol; two_car/quadrotor default 20 -> 10 here to keep it short)
set -euo pipefail
cd "$(dirname "$0")/.."
build=${BUILD_DIR:-build}
out=$(mktemp -d /tmp/ds_tasks_XXXXXX)
trap 'rm -rf "$out"' EXIT
source bench/lib.sh
machine_line
printf "%-10s %-6s %8s %10s %12s %12s %10s\n" task solver samples ratio cond_w_opt median_s best_J
for task in ${TASKS:-two_car quadrotor cr3bp}; do
  var="SAMPLES_$task"; samples=${!var:-}
  case $task in
    two_car) samples=${samples:-60}; extra="--conditions ${CONDITIONS:-10}" ;;
    quadrotor) samples=${samples:-20}; extra="--conditions ${CONDITIONS:-10}" ;;
    cr3bp) samples=${samples:-6}; extra="--time-limit 120" ;;
    *) samples=${samples:-20}; extra="" ;;
  esac
  for solver in ${SOLVERS:-ipopt slsqp}; do
    opts=""
    [ "$task" = cr3bp ] && [ "$solver" = ipopt ] && opts="--solver-opt tol=1e-5"
    # shellcheck disable=SC2086
    "$build/dsrun" --task "$task" --solver "$solver" $opts --samples "$samples" --seed "${SEED:-1}" \
      $extra -q --json "$out/$task-$solver.json"
    python3 - "$out/$task-$solver.json" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
pc = s["per_condition"]
print("%-10s %-6s %8d %10.3f %12s %12.3f %10.4g" % (s["task"], s["solver"], s["samples"],
      s["feasible_optimal_ratio"], "%d/%d" % (sum(c["successes"] > 0 for c in pc if c["samples"] > 0), sum(c["samples"] > 0 for c in pc)),
      s["solve_time_s"]["median"], s["best_objective"] if s["best_objective"] is not None else float("nan")))
PY
  done
done

#!/usr/bin/env bash
# Benchmark: `dsrun collect` throughput (solves/s) at 1 and 2 worker processes, and under
# `mpirun -np 2` (1 worker per rank), on one small collection. Prints one table.
#   TASK (default two_car)  SOLVER (default slsqp)  CONDITIONS (4)  GUESSES (25)  SEED (1)
#   BUILD_DIR (default build). Run on a quiet machine: other load skews every figure.
set -euo pipefail
cd "$(dirname "$0")/.."
build=${BUILD_DIR:-build}
task=${TASK:-two_car} solver=${SOLVER:-slsqp}
conds=${CONDITIONS:-4} guesses=${GUESSES:-25} seed=${SEED:-1}
out=$(mktemp -d /tmp/ds_cbench_XXXXXX)
trap 'rm -rf "$out"' EXIT
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_btl=self,vader,tcp \
  OMPI_MCA_rmaps_base_oversubscribe=1 OMPI_MCA_btl_vader_single_copy_mechanism=none
source bench/lib.sh
machine_line
echo "collect: task $task, solver $solver, $conds conditions x $guesses guesses, seed $seed, git $(git rev-parse --short HEAD 2>/dev/null || echo unknown)"
printf "%-22s %8s %10s %10s %10s %10s\n" mode attempts wall_s solves/s per_rank verified
run() {
  local label=$1 ranks=$2
  shift 2
  local t0 t1
  t0=$(date +%s.%N)
  "$@" collect --task "$task" --solver "$solver" --conditions "$conds" --guesses "$guesses" \
    --seed "$seed" --no-progress -q --out "$out/$label.h5"
  t1=$(date +%s.%N)
  "$build/dsrun" data info "$out/$label.h5" -q --json "$out/$label.json"
  python3 - "$out/$label.json" "$label" "$t0" "$t1" "$ranks" <<'PY'
import json, sys
i = json.load(open(sys.argv[1]))
wall = float(sys.argv[4]) - float(sys.argv[3])
rate = i["attempts"] / wall
print("%-22s %8d %10.2f %10.2f %10.2f %10d" % (sys.argv[2], i["attempts"], wall, rate,
      rate / int(sys.argv[5]), i["verified"]))
PY
}
run "jobs=1" 1 "$build/dsrun" --jobs 1
run "jobs=2" 1 "$build/dsrun" --jobs 2
if command -v mpirun > /dev/null; then
  run "mpirun-np2-jobs=1" 2 mpirun -np 2 "$build/dsrun" --jobs 1
fi
echo "(wall time includes process start, plugin loading and the final HDF5 write)"

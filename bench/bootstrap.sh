#!/usr/bin/env bash
# Bootstrapped collection (collect -> train -> collect again with the better model) against a
# uniform-only collection of the same conditions and the same number of attempts, round by round:
#   round 0: a uniform collection on conditions of seed 1; dm_0 trained on its optima.
#   round r >= 1: on new conditions (seed r + 1), two collections of equal size:
#     B_r  the mixture uniform:U,dm:(1-U) with dm_{r-1}        (bootstrapped)
#     U_r  uniform only                                         (the baseline)
#   `dsrun data compare U_r B_r` gives, per condition, distinct optima, their Vendi score and the
#   best J of each; dm_r is trained on the optima of round 0 and B_1..B_r.
# Writes $OUT/bootstrap.md (the table) and $OUT/r<r>.compare.json; every step is skipped when
# its output exists, so the script resumes where it stopped.
#   Usage: bench/bootstrap.sh TASK   (two_car: SLSQP, quadrotor: Ipopt; any task with a solver)
#   ROUNDS (2) CONDITIONS (60) GUESSES (16) UNIFORM (0.3) EPOCHS (300) JOBS (nproc)
#   SOLVER (task's collection solver) SOLVER_OPTS (NAME=VALUE ..., e.g. hessian_approximation=exact)
#   OUT (/work/bootstrap/TASK) BUILD (build)
# A mixture's guesses are solved with their own component's start hint (dm: near-optimal, so the
# solver's warm profile under profile=auto; uniform: cold).
set -euo pipefail
cd "$(dirname "$0")/.."
task=${1:?usage: bench/bootstrap.sh TASK}
build=${BUILD:-build}
ds=$build/dsrun
rounds=${ROUNDS:-2} nc=${CONDITIONS:-60} ng=${GUESSES:-16} u=${UNIFORM:-0.3}
epochs=${EPOCHS:-300} jobs=${JOBS:-$(nproc)} out=${OUT:-/work/bootstrap/$task}
case $task in
  two_car) solver=${SOLVER:-slsqp} limit=5 ;;
  quadrotor) solver=${SOLVER:-ipopt} limit=10 ;;
  *) solver=${SOLVER:-slsqp} limit=60 ;;
esac
source bench/lib.sh
mkdir -p "$out"
rev=$(revision)
w=$(awk -v u="$u" 'BEGIN { printf "%g", 1 - u }')
collect() {  # SEED GENERATOR FILE [extra flags]
  local seed=$1 gen=$2 file=$3
  shift 3
  [ -s "$file" ] && [ ! -e "$file.journal" ] && return 0
  local sopts=()
  for o in ${SOLVER_OPTS:-}; do sopts+=(--solver-opt "$o"); done
  "$ds" collect --task "$task" --solver "$solver" "${sopts[@]}" --conditions "$nc" --guesses "$ng" \
    --seed "$seed" --generator "$gen" --jobs "$jobs" --time-limit "$limit" --no-progress \
    --out "$file" "$@" 2> "$file.log" || { cat "$file.log"; exit 1; }
}
train() {  # DATA... -> MODEL (the last argument)
  local args=("$@") model=${*: -1}
  unset 'args[${#args[@]}-1]'
  [ -s "$model" ] && return 0
  local all=${args[0]}
  if [ ${#args[@]} -gt 1 ]; then
    all=$model.all.h5
    "$ds" data merge --concat "${args[@]}" --out "$all" > /dev/null
  fi
  "$ds" data filter "$all" --out "$model.train.h5" --float32 > /dev/null
  "$ds" train --task "$task" --generator dm --data "$model.train.h5" --out "$model" --seed 1 \
    --epochs "$epochs" --threads "$jobs" > "$model.log" 2>&1 || { cat "$model.log"; exit 1; }
}
collect 1 uniform "$out/r0.h5"
train "$out/r0.h5" "$out/dm0.h5"
data=("$out/r0.h5")
{
  echo "$(machine_line)"
  echo "revision $rev; task $task, solver $solver ${SOLVER_OPTS:-(defaults)}, $nc conditions x $ng guesses per collection,"
  echo "bootstrapped generator uniform:$u,dm:$w (dm of the previous round), dm trained $epochs epochs"
  echo
  echo "| round | collection | attempts | verified | solver core-h | verified per core-h | distinct optima per condition | Vendi of optima per condition | conditions: best J worse / better | fewer / more distinct |"
  echo "|---|---|---|---|---|---|---|---|---|---|"
} > "$out/bootstrap.md.part"
for r in $(seq 1 "$rounds"); do
  prev=$out/dm$((r - 1)).h5
  collect $((r + 1)) "uniform:$u,dm:$w" "$out/b$r.h5" --generator-opt "dm.model=$prev"
  collect $((r + 1)) uniform "$out/u$r.h5"
  "$ds" data compare "$out/u$r.h5" "$out/b$r.h5" --json "$out/r$r.compare.json" > /dev/null
  python3 - "$out/r$r.compare.json" "$r" >> "$out/bootstrap.md.part" <<'PY'
import json, sys
j, r = json.load(open(sys.argv[1])), sys.argv[2]
for k in ("base", "other"):
    s = j[k]
    ch = s["solver_time_s"] / 3600
    rate = s["verified_per_solver_core_hour"] or 0
    cmp = (f'{j["other_best_j_worse"]} / {j["other_best_j_better"]}' if k == "other" else "")
    few = (f'{j["other_fewer_distinct"]} / {j["other_more_distinct"]}' if k == "other" else "")
    print(f'| {r} | {s["generator"]} | {s["attempts"]} | {s["verified"]} | {ch:.3f} | {rate:.0f} | '
          f'{s["distinct_optima_per_condition"]:.2f} | {s["vendi_solutions_per_condition"]:.3f} | {cmp} | {few} |')
PY
  data+=("$out/b$r.h5")
  train "${data[@]}" "$out/dm$r.h5"
done
{
  echo
  echo "Each row pair: the same $nc conditions and $((nc * ng)) attempts; 'worse / better' and"
  echo "'fewer / more' count conditions where the bootstrapped collection's best J is worse /"
  echo "better than uniform's (by > 1e-6 relative) and where it has fewer / more distinct optima"
  echo "(dsrun data compare; de-duplicated as dsrun data filter)."
} >> "$out/bootstrap.md.part"
mv "$out/bootstrap.md.part" "$out/bootstrap.md"
cat "$out/bootstrap.md"

#!/usr/bin/env bash
# Bootstrapped collection (collect -> train -> collect again with the better model) against a
# uniform-only collection of the same conditions and the same number of attempts, round by round:
#   round 0: a uniform collection on conditions of seed 1; dm_0 trained on its optima. Or, with
#     DM0=MODEL (and DATA0, default data/TASK/train.h5, the data it was trained on), that model:
#     bootstrapping from the model we have rather than from nothing.
#   round r >= 1: on new conditions (seed r + 1), two collections of equal size:
#     B_r  the mixture uniform:U,dm:(1-U) with dm_{r-1}        (bootstrapped)
#     U_r  uniform only                                         (the baseline)
#     C_r  uniform only on U_r's conditions with other guesses (seed 1000 + r): the control
#   `dsrun data compare U_r B_r` gives, per condition, distinct optima, their Vendi score and the
#   best J of each; `dsrun data compare U_r C_r` is the noise floor of those counts (two uniform
#   collections that differ only in their guesses: best-of-GUESSES J and the distinct count vary
#   by chance alone). dm_r is trained on the optima of round 0 and B_1..B_r (not after the last
#   round: no row uses it).
# Writes $OUT/bootstrap.md (the table), $OUT/r<r>.compare.json and $OUT/r<r>.control.json; every step is skipped when
# its output exists, so the script resumes where it stopped.
#   Usage: bench/bootstrap.sh TASK   (two_car: SLSQP, quadrotor: Ipopt; any task with a solver)
#   ROUNDS (2) CONDITIONS (60) GUESSES (16) UNIFORM (0.3) EPOCHS (300) JOBS (nproc)
#   SOLVER (task's collection solver) SOLVER_OPTS (NAME=VALUE ..., e.g. hessian_approximation=exact)
#   OUT (/work/bootstrap/TASK) BUILD (build) PYTHON (/usr/bin/python3: Debian's, with h5py)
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
collect() {  # SEED GENERATOR FILE [extra flags; --condition Y... replaces --conditions NC]
  local seed=$1 gen=$2 file=$3
  shift 3
  [ -s "$file" ] && [ ! -e "$file.journal" ] && return 0
  local sopts=() cond=(--conditions "$nc")
  for o in ${SOLVER_OPTS:-}; do sopts+=(--solver-opt "$o"); done
  case " $* " in *" --condition "*) cond=() ;; esac
  "$ds" collect --task "$task" --solver "$solver" "${sopts[@]}" "${cond[@]}" --guesses "$ng" \
    --seed "$seed" --generator "$gen" --jobs "$jobs" --time-limit "$limit" --no-progress \
    --out "$file" "$@" 2> "$file.log" || { cat "$file.log"; exit 1; }
}
conditions_of() {  # FILE -> --condition Y for each of its conditions (%.17g: the same doubles)
  "${PYTHON:-/usr/bin/python3}" -c 'import h5py, sys
for y in h5py.File(sys.argv[1], "r")["conditions"][:]:
    print("--condition", ",".join("%.17g" % v for v in y))' "$1"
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
if [ -n "${DM0:-}" ]; then  # round 0 is a model we have, and the data it was trained on
  [ -s "$DM0" ] || { echo "bootstrap: DM0=$DM0: no such model file" >&2; exit 2; }
  data=("${DATA0:-data/$task/train.h5}")
  [ -s "${data[0]}" ] || { echo "bootstrap: DATA0=${data[0]}: no such dataset" >&2; exit 2; }
  [ -s "$out/dm0.h5" ] || cp "$DM0" "$out/dm0.h5"
else
  collect 1 uniform "$out/r0.h5"
  train "$out/r0.h5" "$out/dm0.h5"
  data=("$out/r0.h5")
fi
{
  echo "$(machine_line)"
  echo "script at revision $rev, dsrun $("$ds" --version); task $task, solver $solver ${SOLVER_OPTS:-(defaults)}, $nc conditions x $ng guesses per collection,"
  echo "bootstrapped generator uniform:$u,dm:$w (dm of the previous round), dm trained $epochs epochs"
  if [ -n "${DM0:-}" ]; then
    echo "round 0: DM0=$DM0 (SHA-256 $(sha256sum "$DM0" | cut -c1-12)), trained on ${data[0]}; no round-0 collection"
  fi
  echo
  echo "| round | collection | attempts | verified | solver core-h | verified per core-h | distinct optima per condition | Vendi of optima per condition | conditions: best J worse / better | fewer / more distinct |"
  echo "|---|---|---|---|---|---|---|---|---|---|"
} > "$out/bootstrap.md.part"
for r in $(seq 1 "$rounds"); do
  prev=$out/dm$((r - 1)).h5
  collect $((r + 1)) "uniform:$u,dm:$w" "$out/b$r.h5" --generator-opt "dm.model=$prev"
  collect $((r + 1)) uniform "$out/u$r.h5"
  mapfile -t cflags < <(conditions_of "$out/u$r.h5")
  # shellcheck disable=SC2068
  collect $((r + 1000)) uniform "$out/c$r.h5" ${cflags[@]}
  "$ds" data compare "$out/u$r.h5" "$out/b$r.h5" --json "$out/r$r.compare.json" > /dev/null
  "$ds" data compare "$out/u$r.h5" "$out/c$r.h5" --json "$out/r$r.control.json" > /dev/null
  python3 - "$out/r$r.compare.json" "$out/r$r.control.json" "$r" >> "$out/bootstrap.md.part" <<'PY'
import json, sys
b, c, r = json.load(open(sys.argv[1])), json.load(open(sys.argv[2])), sys.argv[3]
rows = [(b["base"], "uniform", None), (b["other"], b["other"]["generator"], b),
        (c["other"], "uniform, other guesses (control)", c)]
for s, name, j in rows:
    ch = s["solver_time_s"] / 3600
    rate = s["verified_per_solver_core_hour"] or 0
    cmp = f'{j["other_best_j_worse"]} / {j["other_best_j_better"]}' if j else ""
    few = f'{j["other_fewer_distinct"]} / {j["other_more_distinct"]}' if j else ""
    print(f'| {r} | {name} | {s["attempts"]} | {s["verified"]} | {ch:.3f} | {rate:.0f} | '
          f'{s["distinct_optima_per_condition"]:.2f} | {s["vendi_solutions_per_condition"]:.3f} | {cmp} | {few} |')
PY
  data+=("$out/b$r.h5")
  if [ "$r" -lt "$rounds" ]; then train "${data[@]}" "$out/dm$r.h5"; fi
done
{
  echo
  echo "Each round: the same $nc conditions and $((nc * ng)) attempts per collection; 'worse / better'"
  echo "and 'fewer / more' count conditions where that collection's best J is worse / better than"
  echo "uniform's (by > 1e-6 relative) and where it has fewer / more distinct optima (dsrun data"
  echo "compare; de-duplicated as dsrun data filter). The control differs from uniform only in its"
  echo "guesses (seed 1000 + round): its counts are what chance alone gives."
} >> "$out/bootstrap.md.part"
mv "$out/bootstrap.md.part" "$out/bootstrap.md"
cat "$out/bootstrap.md"

#!/usr/bin/env bash
# Benchmark (issue 40, item 3): the diffusion parameterisation at equal training cost. Trains the
# same denoiser (dm, the task's shipped width) with prediction eps, x0 and v (uniform weights)
# and v with min-SNR weights, EPOCHS epochs each on data/<task>/train.h5 (the same updates, so
# the same wall time up to the machine's load: the loss curve's elapsed_s is printed), then
# prints each model's x0-reconstruction error on the held-out rows at noise levels 0.01 .. 1 of
# K (build/bench/ds_denoiser_precision) and its final validation loss.
#   TASK (two_car)  EPOCHS (30)  THREADS (1)  DSRUN (build/dsrun; its ../bench beside it)
#   WORK (the models; default /tmp/ds_prediction_<task>: a rerun keeps the finished models and
#   resumes an interrupted training)
set -euo pipefail
cd "$(dirname "$0")/.."
task=${TASK:-two_car} epochs=${EPOCHS:-30} threads=${THREADS:-1}
dsrun=${DSRUN:-build/dsrun}
bench=$(dirname "$dsrun")/bench
work=${WORK:-/tmp/ds_prediction_$task}
mkdir -p "$work"
source bench/lib.sh
machine_line
echo "dsrun: $("$dsrun" --version); task $task, dm, $epochs epochs each, $threads thread(s)"
width=()
[ "$task" = cr3bp ] && width=(--generator-opt hidden=512)
variants=("eps:prediction=eps" "x0:prediction=x0" "v:prediction=v" "v-minsnr:prediction=v loss_weight=min_snr")
models=()
for v in "${variants[@]}"; do
  name=${v%%:*} opts=()
  for o in ${v#*:}; do opts+=(--generator-opt "$o"); done
  models+=("$work/$name.h5")
  [ -f "$work/$name.h5" ] && continue  # trained already (an interrupted one resumes)
  "$dsrun" train --task "$task" --generator dm --data "data/$task/train.h5" --out "$work/$name.h5" \
    --epochs "$epochs" --seed 1 --threads "$threads" --no-progress "${width[@]}" "${opts[@]}" \
    2> "$work/$name.log" || { cat "$work/$name.log"; exit 1; }
done
"$bench/ds_denoiser_precision" "$task" "data/$task/train.h5" "${models[@]}" --rows 4000
/usr/bin/python3 - "${models[@]}" <<'PY'
import sys
for m in sys.argv[1:]:
    lines = open(m + ".loss.csv").read().strip().split("\n")
    head, last = lines[0].split(","), lines[-1].split(",")
    print("%-40s epochs %4s  validation loss %.4f (in its own terms)  training %.0f s" % (
        m, last[0], float(last[head.index("validation_loss")]), float(last[-1])))
PY

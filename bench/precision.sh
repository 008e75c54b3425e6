#!/usr/bin/env bash
# Benchmark (issue 40, item 1): how precisely a task's diffusion models reconstruct held-out
# optima (build/bench/ds_denoiser_precision: x0 error per noise level on each model's own
# validation split, next to the mode-matched lookup's error), and their learning curves (the
# val_x0_rmse_1 column of each MODEL.loss.csv against updates and wall time, when the model was
# trained with it). Writes bench/results/<task>/precision.txt (OUT_FILE overrides).
#   TASK (two_car)  MODELS (default: the shipped data/<task>/dm.h5 and cdm.h5)  ROWS (4000)
#   BUILD_DIR (build)
set -euo pipefail
cd "$(dirname "$0")/.."
task=${TASK:-two_car} build=${BUILD_DIR:-build}
models=(${MODELS:-data/$task/dm.h5 data/$task/cdm.h5})
file=${OUT_FILE:-bench/results/$task/precision.txt}
mkdir -p "$(dirname "$file")"
source bench/lib.sh
{
  echo "# TASK=$task MODELS=\"${models[*]}\" ROWS=${ROWS:-4000} bench/precision.sh"
  machine_line
  echo "dsrun: $("$build/dsrun" --version)"
  echo "x0 RMSE on the unit box [-1, 1] of each model's normalisation, held-out rows, noise level t of K:"
  "$build/bench/ds_denoiser_precision" "$task" "data/$task/train.h5" "${models[@]}" --rows "${ROWS:-4000}"
  echo "learning curves (held-out x0 RMSE from pure noise, t = 1; updates = epochs x batches):"
  /usr/bin/python3 - "${models[@]}" <<'PY'
import sys
for m in sys.argv[1:]:
    try:
        lines = open(m + ".loss.csv").read().strip().split("\n")
    except OSError:
        print("%s: no loss curve" % m); continue
    head = lines[0].split(",")
    if "val_x0_rmse_1" not in head:
        print("%s: trained before the x0 columns (validation_loss only)" % m); continue
    rows = [l.split(",") for l in lines[1:]]
    pick = sorted(set([0, len(rows) // 4, len(rows) // 2, 3 * len(rows) // 4, len(rows) - 1]))
    print("%s: " % m + "; ".join("epoch %s %.0f s x0 %.4f" % (rows[i][0], float(rows[i][-1]),
          float(rows[i][head.index("val_x0_rmse_1")])) for i in pick))
PY
} | tee "$file"

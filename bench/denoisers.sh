#!/usr/bin/env bash
# Benchmark (issue 40, item 2): denoiser bodies (denoiser=mlp / unet) of one task side by side.
# Per model: parameters, training epochs and wall time, the learning curves read at the same
# training wall times (the held-out x0 RMSE at noise levels 0.3 and 1 from MODEL.loss.csv), the
# x0 precision per noise level (build/bench/ds_denoiser_precision), and the sampling cost per
# guess with the raw violation (200 raw guesses, 1 LibTorch thread, the generator's defaults);
# then the solve against nearest (bench/learned_vs_lookup.sh with these models).
# Writes bench/results/<task>/denoisers.txt (OUT_FILE overrides).
#   TASK (two_car)  MODELS (files of dm or cdm models of TASK)  ROWS (4000)  BUILD_DIR (build)
#   SEEDS ("1 2 3")  SAMPLES (200)  SOLVE (1; 0: no solve)
# Run the trainings being compared side by side or on a quiet machine: the curves' wall times
# are only comparable under the same load.
set -euo pipefail
cd "$(dirname "$0")/.."
task=${TASK:-two_car} build=${BUILD_DIR:-build}
models=(${MODELS:?MODELS: the model files to compare})
file=${OUT_FILE:-bench/results/$task/denoisers.txt}
mkdir -p "$(dirname "$file")"
tmp=$(mktemp -d /tmp/ds_denoisers_XXXXXX)
source bench/lib.sh
gens=()  # each model's generator (dm or cdm), from its file
for m in "${models[@]}"; do
  gens+=("$(/usr/bin/python3 -c "import h5py,sys; v=h5py.File(sys.argv[1],'r').attrs['generator']; print(v.decode() if isinstance(v, bytes) else v)" "$m")")
done
{
  echo "# TASK=$task MODELS=\"${models[*]}\" ROWS=${ROWS:-4000} SEEDS=\"${SEEDS:-1 2 3}\" SAMPLES=${SAMPLES:-200} bench/denoisers.sh"
  machine_line
  echo "dsrun: $("$build/dsrun" --version)"
  for i in "${!models[@]}"; do
    m=${models[i]}
    "$build/dsrun" --task "$task" --generator "${gens[i]}" --model "$m" --samples 200 --raw-only -j 1 -q \
      --no-progress --generator-opt threads=1 --json "$tmp/$(basename "$m").json"
  done
  /usr/bin/python3 - "$tmp" "${models[@]}" <<'PY'
import json, os, sys
import h5py, numpy as np
tmp, models = sys.argv[1], sys.argv[2:]
text = lambda v: v.decode() if isinstance(v, bytes) else str(v)
curves = {}
print("%-40s %8s %-22s %7s %9s %12s %9s %9s" % ("model", "gen", "denoiser", "params", "epochs",
      "train [s]", "sample/g", "raw V"))
for m in models:
    f = h5py.File(m, "r")
    a = {k: text(v) for k, v in f.attrs.items()}
    body = a.get("denoiser", "mlp")
    desc = ("unet %sx(%s)x%s" % (a["unet_width"], a["unet_mults"], a["unet_blocks"]) if body == "unet"
            else "mlp %sx%s" % (a["hidden"], a["blocks"]))
    params = sum(f["params"][k].size for k in f["params"] if k.startswith("net.") and
                 f["params"][k].dtype.kind == "f" and "res_scale" not in k)
    lines = open(m + ".loss.csv").read().strip().split("\n")
    head = lines[0].split(",")
    rows = np.array([[float(v) for v in l.split(",")] for l in lines[1:]])
    curves[m] = (head, rows)
    r = json.load(open(os.path.join(tmp, os.path.basename(m) + ".json")))
    print("%-40s %8s %-22s %6.2fM %9d %12.0f %7.1fms %9.3f" % (m, a["generator"], desc + " " + a.get("prediction", "eps"),
          params / 1e6, rows.shape[0], rows[-1, -1], 1e3 * r["sampling_time_s"] / r["samples"],
          r["violation_raw"]["mean"]))
have = [m for m in models if "val_x0_rmse_1" in curves[m][0]]
if have:
    shortest = min(curves[m][1][-1, -1] for m in have)
    times = [shortest * q for q in (0.125, 0.25, 0.5, 1.0)]
    print("learning curves at the same training wall time (held-out x0 RMSE at t = 0.3 / t = 1, "
          "the last epoch finished by then; the shortest training's %.0f s):" % shortest)
    print("%-40s " % "model" + " ".join("%17s" % ("%.0f s" % t) for t in times))
    for m in have:
        head, rows = curves[m]
        c3, c1 = head.index("val_x0_rmse_0.3"), head.index("val_x0_rmse_1")
        cells = []
        for t in times:
            done = rows[rows[:, -1] <= t + 1e-6]
            cells.append("%17s" % ("-" if len(done) == 0 else "%.4f / %.4f (e%d)" % (
                done[-1, c3], done[-1, c1], int(done[-1, 0]))))
        print("%-40s " % m + " ".join(cells))
PY
  echo "x0 RMSE on the unit box [-1, 1] of each model's normalisation, held-out rows, noise level t of K:"
  "$build/bench/ds_denoiser_precision" "$task" "data/$task/train.h5" "${models[@]}" --rows "${ROWS:-4000}"
  if [ "${SOLVE:-1}" = 1 ]; then
    specs=()
    for i in "${!models[@]}"; do specs+=("${gens[i]}=${models[i]}"); done
    TASK=$task GENS=nearest MODELS="${specs[*]}" OUT_FILE=$tmp/solve.txt BUILD_DIR=$build \
      bash bench/learned_vs_lookup.sh | sed 1d
  fi
} | tee "$file"
rm -rf "$tmp"

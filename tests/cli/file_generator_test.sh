#!/usr/bin/env bash
# --generator file: guesses written by another program (here h5py) are read per condition in
# file order, float32 as well as float64; too few rows, a foreign condition or a malformed file
# is refused with a message naming the file. Arguments: BUILD_DIR PYTHON.
set -uo pipefail
build=$1 py=$2
work=$(mktemp -d /tmp/ds_filegen_XXXXXX)
trap 'rm -rf "$work"' EXIT
. "$(dirname "$0")/lib.sh"
ds=$build/dsrun
tc=$build/plugins/libtwo_car.so
run=(--task "$tc" --raw-only --samples 40 --conditions 4 --seed 3 --no-progress -q)
# The conditions of the run (and reference guesses) from a uniform run.
"$ds" "${run[@]}" --generator uniform --out "$work/u" || bad "uniform run"
"$py" - "$work/u" "$work" <<'PY' || bad "writing guess files with h5py"
import json, sys, h5py, numpy as np
recs = [json.loads(l) for l in open(sys.argv[1] + "/records.jsonl")]
ys = np.array([r["y"] for r in recs]); x0 = np.array([r["x0"] for r in recs])
# Reverse the rows (so file order != run order) and add rows of a foreign condition between.
order = np.arange(len(recs))[::-1]
foreign_y = ys[:3] + 1.0
x = np.concatenate([x0[order][:20], x0[:3] * 0.5, x0[order][20:]])
y = np.concatenate([ys[order][:20], foreign_y, ys[order][20:]])
with h5py.File(sys.argv[2] + "/g64.h5", "w") as f:
    f["x0"] = x; f["y"] = y
with h5py.File(sys.argv[2] + "/g32.h5", "w") as f:
    f["x0"] = x.astype(np.float32); f["y"] = y
with h5py.File(sys.argv[2] + "/short.h5", "w") as f:
    first = next(i for i in range(len(y)) if np.allclose(y[i], ys[0]))  # one row fewer for ys[0]
    keep = np.array([i for i in range(len(y)) if i != first])
    f["x0"] = x[keep]; f["y"] = y[keep]
with h5py.File(sys.argv[2] + "/wrong_n.h5", "w") as f:
    f["x0"] = x[:, :5]; f["y"] = y
with h5py.File(sys.argv[2] + "/no_y.h5", "w") as f:
    f["x0"] = x
PY
for prec in 64 32; do
  "$ds" "${run[@]}" --generator file --generator-opt "path=$work/g$prec.h5" --out "$work/f$prec" ||
    bad "file generator float$prec"
done
"$py" - "$work/u" "$work/f64" "$work/f32" "$work/g64.h5" <<'PY' && ok "per condition, in file order; float32 read as float32 values" || bad "file generator rows"
import json, sys, h5py, numpy as np
load = lambda d: [json.loads(l) for l in open(d + "/records.jsonl")]
u, f64, f32 = load(sys.argv[1]), load(sys.argv[2]), load(sys.argv[3])
g = h5py.File(sys.argv[4]); gx, gy = g["x0"][:], g["y"][:]
assert len(f64) == len(u) == 40
for recs, cast in ((f64, lambda v: v), (f32, lambda v: v.astype(np.float32).astype(np.float64))):
    by_cond = {}
    for r in recs:
        by_cond.setdefault(tuple(r["y"]), []).append(r)
    for y, rs in by_cond.items():
        rows = [i for i in range(len(gy)) if np.allclose(gy[i], y, rtol=1e-9, atol=1e-9)]
        rs.sort(key=lambda r: r["sample"])
        for k, r in enumerate(rs):
            assert np.array_equal(np.array(r["x0"]), cast(gx[rows[k]])), (y, k)
PY
expect 2 "short.h5 has 9 rows for the condition y = .*the run needs 10" -- "$ds" "${run[@]}" --generator file --generator-opt "path=$work/short.h5"
expect 2 "wrong_n.h5: x0 has 5 columns, the task has n = 81" -- "$ds" "${run[@]}" --generator file --generator-opt "path=$work/wrong_n.h5"
expect 2 "no_y.h5: dataset 'y' is missing" -- "$ds" "${run[@]}" --generator file --generator-opt "path=$work/no_y.h5"
expect 2 "generator 'file' needs --generator-opt path=G.h5" -- "$ds" "${run[@]}" --generator file
echo "not hdf5" > "$work/text.h5"
expect 2 "text.h5: not a readable HDF5 file" -- "$ds" "${run[@]}" --generator file --generator-opt "path=$work/text.h5"
exit $fail

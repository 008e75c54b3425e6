#!/usr/bin/env bash
# dsrun train end to end on a tiny two_car dataset: dm and cdm train, write a model file with its
# provenance, a loss curve (CSV, SVG) and resume exactly after kill -9; the models sample through
# dsrun; wrong-task, corrupt and missing models are refused with one clear message.
# Arguments: BUILD_DIR PYTHON (with h5py).
set -uo pipefail
build=$1 py=$2
dsrun=$build/dsrun
work=$(mktemp -d /tmp/ds_train_XXXXXX)
trap 'rm -rf "$work"' EXIT
source "$(dirname "$0")/lib.sh"
task=$build/plugins/libtwo_car.so
[ -f "$build/plugins/libgenerator_dm.so" ] || { echo "no LibTorch generators built: skipped"; exit 77; }
"$dsrun" collect --task "$task" --solver slsqp --conditions 4 --guesses 8 --seed 3 --jobs 2 -q \
  --out "$work/c.h5" && "$dsrun" data filter "$work/c.h5" --out "$work/t.h5" --max-objective 100 -q \
  || { bad "dataset"; exit 1; }

"$dsrun" train --task "$task" --generator dm --data "$work/t.h5" --out "$work/dm.h5" --epochs 4 \
  --seed 2 --threads 1 --no-progress 2> "$work/dm.log" || { bad "dm train"; cat "$work/dm.log"; }
[ -f "$work/dm.h5" ] && [ -f "$work/dm.h5.loss.csv" ] && [ -f "$work/dm.h5.loss.svg" ] && [ ! -f "$work/dm.h5.ckpt" ] \
  && ok "dm: model, loss CSV and SVG written, checkpoint removed" || bad "dm outputs"
"$py" - "$work/dm.h5" "$work/t.h5" <<'PY' && ok "model file provenance" || bad "model file provenance"
import hashlib, sys, h5py
m = h5py.File(sys.argv[1], "r")
a = {k: (v.decode() if isinstance(v, bytes) else str(v)) for k, v in m.attrs.items()}
assert a["schema"] == "diffusolve-model" and a["generator"] == "dm" and a["task"] == "two_car", a
assert a["num_variables"] == "81" and a["dataset_sha256"] == hashlib.sha256(open(sys.argv[2], "rb").read()).hexdigest()
assert "git_revision" in a and "hyperparameters" in a and "norm.x_lo" in m["params"]
PY
[ "$(wc -l < "$work/dm.h5.loss.csv")" = 5 ] && ok "loss curve: header + 4 epochs" || bad "loss curve lines"

# kill -9 at random moments of training (many times), resume each time: the checkpoint and the
# loss curve are readable after every kill, the epochs done never go back, and the final model
# equals an uninterrupted run's.
train_r=(train --task "$task" --generator dm --data "$work/t.h5" --out "$work/r.h5" --epochs 30
         --seed 2 --threads 1 --no-progress)
model_written() { [ -f "$work/r.h5" ]; }
pause_before_kill() { sleep "$((RANDOM % 2)).$((RANDOM % 10))"; }  # ROUND PID: not used
count_epochs_done() {  # fails when the checkpoint or the loss curve is unreadable
  "$py" - "$work/r.h5" <<'PY'
import os, sys, h5py
out = sys.argv[1]
ck = out + ".ckpt"
done = 0
if os.path.exists(ck):
    done = int(h5py.File(ck, "r").attrs["epochs_done"].decode())
if os.path.exists(out):
    h5py.File(out, "r")["params"]; done = 30
if os.path.exists(out + ".loss.csv"):
    rows = [l for l in open(out + ".loss.csv").read().split("\n")[1:] if l]
    epochs = [int(l.split(",")[0]) for l in rows]
    assert epochs == list(range(1, len(epochs) + 1)) and len(epochs) >= done, (epochs, done)
print(done)
PY
}
kill_resume_loop 10 model_written pause_before_kill count_epochs_done "checkpoint or loss curve" \
  "epochs done" -- "$dsrun" "${train_r[@]}"
echo "train: killed $kills times; epochs done before->after each kill:$counts"
[ "$kills" -ge 3 ] || bad "only $kills kills landed during training"
"$dsrun" "${train_r[@]}" 2> "$work/r.log" || bad "resume"
"$dsrun" train --task "$task" --generator dm --data "$work/t.h5" --out "$work/u.h5" --epochs 30 \
  --seed 2 --threads 1 --no-progress 2> /dev/null || bad "uninterrupted"
"$py" - "$work/r.h5" "$work/u.h5" "$work/r.h5.loss.csv" <<'PY' && ok "resumed training equals the uninterrupted one" || bad "resume differs"
import sys, h5py, numpy as np
a, b = h5py.File(sys.argv[1], "r")["params"], h5py.File(sys.argv[2], "r")["params"]
assert set(a) == set(b)
worst = max(float(np.abs(a[k][:] - b[k][:]).max()) for k in a)
assert worst < 1e-5, worst
rows = [l.split(",") for l in open(sys.argv[3]).read().split("\n")[1:] if l]
epochs = [int(r[0]) for r in rows]
assert epochs == list(range(1, 31)), epochs
# elapsed_s is the training time over every run: a resume counts on, it never starts again at 0
elapsed = [float(r[-1]) for r in rows]
for e, (a, b) in enumerate(zip(elapsed, elapsed[1:]), start=2):
    assert b >= a, f"elapsed_s decreases at epoch {e}: {a} -> {b}"
PY

# The samples themselves (records.jsonl's x0, --raw-only): one per guess, 81 finite values each,
# no two alike; ddpm with guidance draws other samples than the default sampler.
dm_samples() {  # DIR COUNT [OTHER_DIR: samples that must differ]
  "$py" - "$@" <<'PY'
import json, math, sys
def samples(d):
    recs = sorted((json.loads(l) for l in open(d + "/records.jsonl")), key=lambda r: r["index"])
    return [r["x0"] for r in recs]
x = samples(sys.argv[1])
assert len(x) == int(sys.argv[2]), (len(x), sys.argv[2])
assert all(len(s) == 81 for s in x), [len(s) for s in x]
assert all(v is not None and math.isfinite(v) for s in x for v in s), "a non-finite sample"
assert len({tuple(s) for s in x}) == len(x), "equal samples"
if len(sys.argv) > 3:
    other = samples(sys.argv[3])
    assert all(a != b for a, b in zip(x, other)), "the same samples as " + sys.argv[3]
PY
}
"$dsrun" --task "$task" --generator dm --model "$work/dm.h5" --raw-only --samples 6 --conditions 2 \
  --seed 4 -q --out "$work/dm-raw" --json "$work/dm.json" && dm_samples "$work/dm-raw" 6 \
  && ok "dm samples through dsrun: 6 of 81 finite values" || bad "dm sampling"
"$dsrun" --task "$task" --generator dm --model "$work/dm.h5" --generator-opt sampler=ddpm \
  --generator-opt guidance=1 --raw-only --samples 6 --conditions 2 --seed 4 -q --out "$work/ddpm-raw" \
  && dm_samples "$work/ddpm-raw" 6 "$work/dm-raw" && ok "ddpm sampler: 6 finite samples, not the default sampler's" \
  || bad "ddpm"
"$dsrun" train --task "$task" --generator cdm --data "$work/t.h5" --out "$work/cdm.h5" --epochs 2 \
  --threads 1 --no-progress 2> "$work/cdm.log" && grep -q "violation" "$work/cdm.h5.loss.csv" \
  && ok "cdm trains with the violation term" || { bad "cdm train"; cat "$work/cdm.log"; }

# cdm's two sources of V give the same V and gradient (torch_task_test), so the same training;
# a task plugin without a LibTorch companion (a copy of two_car's, alone) trains cdm on V from
# the plugin itself (the default, violation_source=task); the model says which source it used.
for src in companion task; do
  "$dsrun" train --task "$task" --generator cdm --data "$work/t.h5" --out "$work/cdm-$src.h5" \
    --epochs 2 --threads 1 --no-progress --generator-opt "violation_source=$src" \
    2> "$work/cdm-$src.log" || { bad "cdm violation_source=$src"; cat "$work/cdm-$src.log"; }
done
mkdir -p "$work/alone" && cp "$task" "$work/alone/libtwo_car.so"
"$dsrun" train --task "$work/alone/libtwo_car.so" --generator cdm --data "$work/t.h5" \
  --out "$work/cdm-alone.h5" --epochs 2 --threads 1 --no-progress 2> "$work/cdm-alone.log" \
  || { bad "cdm without a companion"; cat "$work/cdm-alone.log"; }
"$py" - "$work" <<'PY' && ok "cdm: V from the companion or the plugin itself, the same training" || bad "cdm violation_source"
import json, sys, h5py
w = sys.argv[1]
rows = lambda p: [[float(v) for v in l.split(",")[:-1]] for l in open(p).read().strip().split("\n")[1:]]
src = lambda p: json.loads(h5py.File(p, "r").attrs["hyperparameters"])["violation_source"]
a, b, c = (rows(f"{w}/cdm-{s}.h5.loss.csv") for s in ("companion", "task", "alone"))
assert len(a) == len(b) == len(c) == 2, (a, b, c)
for ra, rb, rc in zip(a, b, c):
    for x, y, z in zip(ra, rb, rc):
        assert abs(x - y) <= 1e-4 * (1 + abs(x)) and y == z, (ra, rb, rc)
assert (src(f"{w}/cdm-companion.h5"), src(f"{w}/cdm-task.h5"), src(f"{w}/cdm-alone.h5")) == ("companion", "task", "task")
PY
# cdm's subsampled V (violation_rows < 1): it trains, the model records the fraction, and
# violation_rows=1 is the default training to the bit (no extra random draws).
for r in 1 0.25; do
  "$dsrun" train --task "$task" --generator cdm --data "$work/t.h5" --out "$work/cdm-r$r.h5" \
    --epochs 2 --threads 1 --no-progress --generator-opt "violation_rows=$r" \
    2> "$work/cdm-r$r.log" || { bad "cdm violation_rows=$r"; cat "$work/cdm-r$r.log"; }
done
"$py" - "$work" <<'PY' && ok "cdm violation_rows: recorded, and 1 is the default training" || bad "cdm violation_rows"
import sys, json, h5py
w = sys.argv[1]
hyper = lambda m: json.loads(h5py.File(f"{w}/{m}.h5", "r").attrs["hyperparameters"])
rows = lambda m: [l.split(",")[:5] for l in open(f"{w}/{m}.h5.loss.csv").read().strip().split("\n")[1:]]
assert "violation_rows" not in hyper("cdm") and "violation_rows" not in hyper("cdm-r1"), hyper("cdm-r1")
assert hyper("cdm-r0.25")["violation_rows"] == 0.25, hyper("cdm-r0.25")
assert rows("cdm-r1") == rows("cdm-task"), (rows("cdm-r1"), rows("cdm-task"))
v = [float(r[3]) for r in rows("cdm-r0.25")]
assert all(x == x and x > 0 for x in v) and rows("cdm-r0.25") != rows("cdm-task"), v
PY
expect 2 "violation_rows" -- "$dsrun" train --task "$task" --generator cdm --data "$work/t.h5" --out "$work/x.h5" --epochs 1 --generator-opt violation_rows=0
expect 2 "violation_source" -- "$dsrun" train --task "$task" --generator cdm --data "$work/t.h5" --out "$work/x.h5" --epochs 1 --generator-opt violation_source=nosuch

# cdm: the capped violation gradient's weight is a column of the loss curve; a cdm fine-tuned from
# the dm starts from its weights (epoch 1's validation loss is the dm's, not a fresh network's).
"$py" - "$work/cdm.h5.loss.csv" <<'PY' && ok "cdm loss curve has the violation weight" || bad "cdm weight column"
import sys
head = open(sys.argv[1]).readline().strip().split(",")
x0 = ["val_x0_rmse_%s" % l for l in ("0.01", "0.05", "0.1", "0.3", "0.6", "1")]
assert head == ["epoch", "train_loss", "diffusion_loss", "violation_loss", "weight", "validation_loss", *x0, "elapsed_s"], head
PY
"$dsrun" train --task "$task" --generator cdm --data "$work/t.h5" --out "$work/ft.h5" --epochs 1   --threads 1 --no-progress --generator-opt "init=$work/u.h5" 2> "$work/ft.log" || { bad "cdm init"; cat "$work/ft.log"; }
"$dsrun" train --task "$task" --generator cdm --data "$work/t.h5" --out "$work/fs.h5" --epochs 1   --threads 1 --no-progress 2> /dev/null || bad "cdm from scratch"
"$py" - "$work/ft.h5.loss.csv" "$work/fs.h5.loss.csv" "$work/u.h5.loss.csv" "$work/ft.h5" <<'PY' && ok "cdm init=dm starts from the dm's weights" || bad "cdm init"
import sys, h5py, json
def column(p, row):
    lines = open(p).read().strip().split("\n")
    return float(lines[row].split(",")[lines[0].split(",").index("validation_loss")])
val = lambda p: column(p, 1)
last = lambda p: column(p, -1)
ft, fs, dm = val(sys.argv[1]), val(sys.argv[2]), last(sys.argv[3])
assert ft < 0.8 * fs, (ft, fs)
# After one epoch with the violation term the loss has moved off the dm's (by 55% on the data of
# the SLSQP with feasibility restarts), but it stays closer to it than a fresh network's.
assert abs(ft - dm) < abs(fs - dm), (ft, fs, dm)
a = h5py.File(sys.argv[4], "r").attrs
assert "init_sha256" in json.loads(a["hyperparameters"]), a["hyperparameters"]
PY
# x_range: by default x is scaled over the box of the training optima (their range widened by 5%
# each side, at least 1e-3 of the bounds, inside the bounds); x_range=bounds over the task's
# box; a cdm started from another model's weights keeps that model's box.
"$dsrun" train --task "$task" --generator dm --data "$work/t.h5" --out "$work/xb.h5" --epochs 1 \
  --threads 1 --no-progress --generator-opt x_range=bounds 2> /dev/null || bad "dm x_range=bounds"
"$dsrun" train --task "$task" --generator cdm --data "$work/t.h5" --out "$work/xi.h5" --epochs 1 \
  --threads 1 --no-progress --generator-opt "init=$work/xb.h5" 2> /dev/null || bad "cdm init=bounds dm"
"$dsrun" train --task "$task" --generator cvae-lstm --data "$work/t.h5" --out "$work/xc.h5" \
  --epochs 1 --threads 1 --no-progress 2> /dev/null || bad "cvae-lstm x_range"
"$py" - "$work/t.h5" "$work/u.h5" "$work/xb.h5" "$work/xi.h5" "$work/xc.h5" <<'PY' && ok "x_range: the optima's box by default, the bounds on request, an init model's box kept" || bad "x_range"
import json, sys, h5py, numpy as np
d = h5py.File(sys.argv[1], "r")
lo, hi = d["bounds/lower"][:], d["bounds/upper"][:]
x = d["attempts/x"][:][d["attempts/verified"][:].astype(bool)]
norm = lambda p: (h5py.File(p, "r")["params/norm.x_lo"][:], h5py.File(p, "r")["params/norm.x_hi"][:])
a, b = norm(sys.argv[2])
dlo, dhi = x.min(0), x.max(0)
tol = 1e-5 * (hi - lo) + 1e-6
assert np.all(a >= lo - tol) and np.all(b <= hi + tol), "outside the bounds"
assert np.all(a <= dlo + tol) and np.all(b >= dhi - tol), "does not cover the data"
want = np.minimum(np.maximum((dhi - dlo) * 1.1, 1e-3 * (hi - lo)), hi - lo)
assert np.allclose(b - a, want, rtol=1e-4, atol=1e-5), np.abs(b - a - want).max()
assert np.any(b - a < 0.5 * (hi - lo)), "no column narrower than the bounds: the test shows nothing"
for p in sys.argv[3:5]:
    a, b = norm(p)
    assert np.allclose(a, lo, atol=1e-5) and np.allclose(b, hi, atol=1e-5), p
assert json.loads(h5py.File(sys.argv[3], "r").attrs["hyperparameters"])["x_range"] == "bounds"
a, b = norm(sys.argv[5])
assert np.allclose(b - a, want, rtol=1e-4, atol=1e-5), "cvae-lstm"
PY
expect 2 "option 'x_range': invalid value 'box' .expected one of: data, bounds" -- "$dsrun" train --task "$task" --generator dm --data "$work/t.h5" --out "$work/x.h5" --epochs 1 --generator-opt x_range=box
expect 2 "hidden = 256, this training uses 32" -- "$dsrun" train --task "$task" --generator cdm --data "$work/t.h5" --out "$work/x.h5" --epochs 1 --generator-opt "init=$work/u.h5" --generator-opt hidden=32
expect 2 "violation_task_options: option nosuch" -- "$dsrun" train --task "$task" --generator cdm --data "$work/t.h5" --out "$work/x.h5" --epochs 1 --generator-opt 'violation_task_options={"nosuch":1}'

"$dsrun" train --task "$task" --generator cvae-lstm --data "$work/t.h5" --out "$work/cv.h5" --epochs 2 \
  --threads 1 --no-progress 2> "$work/cv.log" && grep -q "kl_loss" "$work/cv.h5.loss.csv" \
  && "$dsrun" --task "$task" --generator cvae-lstm --model "$work/cv.h5" --solver slsqp --samples 2 \
     --conditions 1 -q && ok "cvae-lstm trains and samples" || { bad "cvae-lstm"; cat "$work/cv.log"; }

expect 2 "init=$work/cv.h5: a cvae-lstm model, expected a dm or cdm model" -- "$dsrun" train --task "$task" --generator cdm --data "$work/t.h5" --out "$work/x.h5" --epochs 1 --generator-opt "init=$work/cv.h5"
# prediction x0 / v and min-SNR weights train (finite loss and x0 errors in the curve); a
# retrieval model (issue 40) records its settings, its residual scale and the lookup's error,
# and at the lowest start level returns the neighbours it was handed: the rows nearest draws
# from the same bank with the same seed.
for pv in x0 v; do
  "$dsrun" train --task "$task" --generator dm --data "$work/t.h5" --out "$work/p-$pv.h5" --epochs 2 \
    --threads 1 --no-progress --generator-opt prediction=$pv --generator-opt loss_weight=min_snr \
    2> "$work/p-$pv.log" || { bad "dm prediction=$pv"; cat "$work/p-$pv.log"; }
done
"$dsrun" train --task "$task" --generator dm --data "$work/t.h5" --out "$work/rd.h5" --epochs 3 \
  --threads 1 --no-progress --generator-opt retrieval=on --generator-opt retrieval_pool=8 \
  2> "$work/rd.log" || { bad "dm retrieval=on"; cat "$work/rd.log"; }
"$py" - "$work" <<'PY' && ok "prediction x0/v, min_snr and retrieval: settings, scale and curves recorded" || bad "prediction/retrieval model files"
import json, sys, h5py, numpy as np
w = sys.argv[1]
text = lambda v: v.decode() if isinstance(v, bytes) else v
def curve(m):
    lines = open(f"{w}/{m}.h5.loss.csv").read().strip().split("\n")
    head = lines[0].split(",")
    return head, np.array([[float(v) for v in l.split(",")] for l in lines[1:]])
for m, pv in (("p-x0", "x0"), ("p-v", "v")):
    a = h5py.File(f"{w}/{m}.h5", "r").attrs
    assert text(a["prediction"]) == pv and text(a["retrieval"]) == "off", dict(a)
    h = json.loads(a["hyperparameters"])
    assert h["prediction"] == pv and h["loss_weight"] == "min_snr", h
    head, c = curve(m)
    assert head[-1] == "elapsed_s" and "val_x0_rmse_0.01" in head and "val_lookup_rmse" not in head, head
    assert c.shape[0] == 2 and np.isfinite(c).all() and (c[:, head.index("val_x0_rmse_1")] > 0).all(), c
f = h5py.File(f"{w}/rd.h5", "r")
assert text(f.attrs["retrieval"]) == "on" and text(f.attrs["prediction"]) == "eps", dict(f.attrs)
assert json.loads(f.attrs["hyperparameters"])["retrieval_pool"] == 8
s = f["params/net.res_scale"][:]
assert s.shape == (f["params/norm.x_lo"].shape[0],) and (s >= 1e-3).all() and (s < 2).all(), s
assert f["params/net.in.weight"].shape[1] == 2 * s.shape[0], "the input is [x_t, x_nn]"
head, c = curve("rd")
lk = c[:, head.index("val_lookup_rmse")]
assert (lk > 0).all() and np.ptp(lk) == 0, lk  # the held-out pairs are fixed
PY
for g in nearest rd; do
  if [ $g = nearest ]; then gargs=(--generator nearest --data "$work/t.h5")
  else gargs=(--generator dm --model "$work/rd.h5" --generator-opt "retrieval_data=$work/t.h5"
    --generator-opt start=nearest --generator-opt start_level=1e-6 --generator-opt threads=1); fi
  "$dsrun" --task "$task" "${gargs[@]}" --raw-only --samples 16 --conditions 2 --seed 5 -q \
    --out "$work/g-$g" 2> "$work/g-$g.err" || { bad "raw guesses of $g"; cat "$work/g-$g.err"; }
done
"$dsrun" --task "$task" --generator dm --model "$work/rd.h5" --generator-opt "retrieval_data=$work/t.h5" \
  --raw-only --samples 16 --conditions 2 --seed 5 -q --out "$work/g-noise" 2> "$work/g-noise.err" \
  || { bad "raw guesses of the retrieval dm"; cat "$work/g-noise.err"; }
"$py" - "$work" "$work/t.h5" <<'PY' && ok "retrieval dm: the lowest start level returns nearest's rows; from noise, finite rows in the box" || bad "retrieval sampling"
import json, sys, h5py, numpy as np
w = sys.argv[1]
b = h5py.File(sys.argv[2], "r")["bounds"]
lo, hi = b["lower"][:], b["upper"][:]
def x0(d):
    r = sorted((json.loads(l) for l in open(f"{w}/{d}/records.jsonl")),
               key=lambda r: (r["condition"], r["sample"]))
    return np.array([q["x0"] for q in r], dtype=float)
nb, low, noise = x0("g-nearest"), x0("g-rd"), x0("g-noise")
assert nb.shape == low.shape == noise.shape == (16, lo.size), (nb.shape, low.shape, noise.shape)
rms = lambda a: np.sqrt(np.mean(((a - nb) / (hi - lo)) ** 2))
# one denoising step at the lowest level moves a residual of 0 by about sqrt(1 - alpha_bar_1)
assert rms(low) < 0.01, rms(low)
assert rms(noise) > 3 * rms(low), (rms(low), rms(noise))  # from noise: the model's residual
assert np.isfinite(noise).all() and (noise >= lo - 1e-9).all() and (noise <= hi + 1e-9).all()
PY
# The parameterisations sample (guided, so the unconditional pass and retrieval's doubled x_nn
# run too: finite rows in the box), and their x0 is what the prediction stands for: at the lowest
# noise level an eps or v model's x0 is x_t corrected by sqrt(1 - alpha_bar) times its output,
# near the held-out optimum however little it was trained, an x0 model's is its raw output.
for m in p-x0 p-v rd; do
  "$dsrun" --task "$task" --generator dm --model "$work/$m.h5" --generator-opt "retrieval_data=$work/t.h5" \
    --generator-opt guidance=2 --generator-opt steps=5 --raw-only --samples 8 --conditions 2 --seed 3 \
    -q --out "$work/s-$m" 2> "$work/s-$m.err" || { bad "guided samples of $m"; cat "$work/s-$m.err"; }
done
# The U-Net denoiser (denoiser=unet, issue 40) trains over the task's sequence layout and records
# it, samples finite rows in the box, and a model whose layout is not the task's is refused, as
# are a task without a layout and malformed multipliers.
"$dsrun" train --task "$task" --generator dm --data "$work/t.h5" --out "$work/u.h5" --epochs 2 \
  --threads 1 --no-progress --generator-opt denoiser=unet --generator-opt unet_width=8 \
  --generator-opt unet_mults=1,2 --generator-opt prediction=v 2> "$work/u.log" \
  || { bad "dm denoiser=unet"; cat "$work/u.log"; }
"$dsrun" --task "$task" --generator dm --model "$work/u.h5" --generator-opt threads=1 \
  --generator-opt guidance=2 --generator-opt steps=5 --raw-only --samples 8 --conditions 2 --seed 3 \
  -q --out "$work/s-u" 2> "$work/s-u.err" || { bad "samples of the U-Net dm"; cat "$work/s-u.err"; }
"$py" - "$work" "$work/t.h5" <<'PY' && ok "U-Net dm: layout recorded, weights over 4 channels, samples in the box" || bad "U-Net model file or samples"
import json, sys, h5py, numpy as np
w = sys.argv[1]
b = h5py.File(sys.argv[2], "r")["bounds"]
lo, hi = b["lower"][:], b["upper"][:]
text = lambda v: v.decode() if isinstance(v, bytes) else v
f = h5py.File(f"{w}/u.h5", "r")
a = {k: text(v) for k, v in f.attrs.items()}
assert a["denoiser"] == "unet" and a["unet_width"] == "8" and a["unet_mults"] == "1,2", a
assert a["sequence_layout"].startswith("offset 1, steps 20, width 4,"), a["sequence_layout"]
assert json.loads(a["hyperparameters"])["denoiser"] == "unet"
assert f["params/net.unet.conv_in.weight"].shape == (8, 4, 3), f["params/net.unet.conv_in.weight"].shape
assert "params/net.in.weight" not in f
c = np.loadtxt(f"{w}/u.h5.loss.csv", delimiter=",", skiprows=1)
assert c.shape[0] == 2 and np.isfinite(c).all(), c
x = np.array([json.loads(l)["x0"] for l in open(f"{w}/s-u/records.jsonl")], dtype=float)
assert x.shape == (8, lo.size) and np.isfinite(x).all(), x.shape
assert (x >= lo - 1e-9).all() and (x <= hi + 1e-9).all()
g = h5py.File(f"{w}/ul.h5", "w")  # the same model over another layout (sealed below)
for k in f:
    f.copy(k, g)
for k, v in f.attrs.items():
    g.attrs[k] = v
g.attrs["sequence_layout"] = np.bytes_(b"offset 1, steps 10, width 8, x index of step 1 control 0 9, of step 0 control 1 2")
PY
"$dsrun" data seal "$work/ul.h5" > /dev/null || bad "sealing the rewritten U-Net model"
expect 2 "model .*ul.h5: a U-Net over the sequence layout \(offset 1, steps 10, .*\), this task's is \(offset 1, steps 20" -- "$dsrun" --task "$task" --generator dm --model "$work/ul.h5" --raw-only --samples 2 --conditions 1
expect 2 "denoiser=unet: task 'cartpole_collocation' declares no sequence layout" -- "$dsrun" train --task "$build/examples/libcartpole_collocation.so" --generator dm --data "$work/t.h5" --out "$work/x.h5" --epochs 1 --generator-opt denoiser=unet
expect 2 "generator-opt unet_mults '1,x': expected comma-separated channel multipliers" -- "$dsrun" train --task "$task" --generator dm --data "$work/t.h5" --out "$work/x.h5" --epochs 1 --generator-opt denoiser=unet --generator-opt unet_mults=1,x
# The precision part needs the benchmark program, which the sanitizer build does not build
# (DS_BUILD_BENCH=OFF there); any other build must have it.
prec=1
if [ ! -x "$build/bench/ds_denoiser_precision" ] && [ "${DS_TEST_SANITIZED:-0}" = 1 ]; then
  prec=0
  echo "SKIPPED: x0 at the lowest noise level per prediction (no bench/ds_denoiser_precision in the sanitizer build)"
else
  "$build/bench/ds_denoiser_precision" "$task" "$work/t.h5" "$work/p-v.h5" "$work/p-x0.h5" "$work/dm.h5" \
    --rows 0 > "$work/prec.txt" 2> "$work/prec.err" || { bad "ds_denoiser_precision"; cat "$work/prec.err"; }
fi
"$py" - "$work" "$work/t.h5" "$prec" <<'PY' && ok "x0 / v / retrieval models sample guided$([ $prec = 1 ] && echo '; x0 at the lowest noise level as each prediction defines it')" || bad "parameterisations"
import json, sys, h5py, numpy as np
w = sys.argv[1]
b = h5py.File(sys.argv[2], "r")["bounds"]
lo, hi = b["lower"][:], b["upper"][:]
for m in ("p-x0", "p-v", "rd"):
    x = np.array([json.loads(l)["x0"] for l in open(f"{w}/s-{m}/records.jsonl")], dtype=float)
    assert x.shape == (8, lo.size) and np.isfinite(x).all(), (m, x.shape)
    assert (x >= lo - 1e-9).all() and (x <= hi + 1e-9).all(), m
if sys.argv[3] == "0":
    sys.exit(0)
rows = {l.split()[0].rsplit("/", 1)[-1]: [float(v) for v in l.split()[4:11]]
        for l in open(f"{w}/prec.txt").read().strip().split("\n")[1:]}
v, x0, eps = rows["p-v.h5"], rows["p-x0.h5"], rows["dm.h5"]
# columns: t=0.01 ... t=1, lookup
assert v[0] < 0.1 and eps[0] < 0.1, (v, eps)
assert v[0] < 0.5 * x0[0], (v, x0)  # the x0 model's error is its untrained output's
PY
expect 2 "retrieval_data.*nosuch.h5" -- "$dsrun" --task "$task" --generator dm --model "$work/rd.h5" --generator-opt retrieval_data=/nonexistent/nosuch.h5 --raw-only --samples 2 --conditions 1
expect 2 "retrieval_data .*quadrotor/train.h5: dataset of task 'quadrotor', expected task 'two_car'" -- "$dsrun" --task "$task" --generator dm --model "$work/rd.h5" --generator-opt "retrieval_data=$(dirname "$0")/../../data/quadrotor/train.h5" --raw-only --samples 2 --conditions 1
# A model whose prediction is unknown (rewritten unsealed, then sealed: a consistent file).
"$py" - "$work/rd.h5" "$work/rd-bad.h5" <<'PY' || bad "rewriting a model"
import sys, h5py, numpy as np
src, dst = h5py.File(sys.argv[1], "r"), h5py.File(sys.argv[2], "w")
for k, v in src.attrs.items():
    dst.attrs[k] = v
for k in src:
    src.copy(k, dst)
assert isinstance(src.attrs["prediction"], bytes)  # fixed-length, as the writer stores them
dst.attrs["prediction"] = np.bytes_(b"z")
PY
"$dsrun" data seal "$work/rd-bad.h5" > /dev/null || bad "sealing the rewritten model"
expect 2 "rd-bad.h5: prediction 'z' is none of eps, x0, v" -- "$dsrun" --task "$task" --generator dm --model "$work/rd-bad.h5" --raw-only --samples 2 --conditions 1
expect 2 "option 'prediction': invalid value 'eps2'" -- "$dsrun" train --task "$task" --generator dm --data "$work/t.h5" --out "$work/x.h5" --epochs 1 --generator-opt prediction=eps2

# The shipped default models are found without --model (all nine); a task without one is told
# the command that trains it.
for t in two_car quadrotor cr3bp; do
  for g in dm cdm cvae-lstm; do
    "$dsrun" --task "$t" --generator "$g" --raw-only --samples 2 -q --json "$work/def.json" 2> "$work/def.err" \
      && "$py" -c "import json,sys; s=json.load(open(sys.argv[1])); p=s['provenance']['generator_provenance']; assert '$t/$g.h5' in p, p" "$work/def.json" \
      && ok "default model $t/$g.h5 found" || { bad "default model $t/$g"; cat "$work/def.err"; }
  done
done
expect 2 "no default model toy/dm.h5 for task 'toy'.*dsrun train --task toy --generator dm" -- "$dsrun" --task "$build/tests/plugins/libtoy.so" --solver "$build/tests/plugins/libsolver_toy.so" --generator dm --samples 2
echo garbage > "$work/bad.h5"
expect 2 "bad.h5: not a diffusolve file" -- "$dsrun" --task "$task" --generator dm --model "$work/bad.h5" --samples 2
expect 2 "trained for task 'two_car'" -- "$dsrun" --task "$build/plugins/libquadrotor.so" --generator dm --model "$work/dm.h5" --samples 2
expect 2 "'cdm' model, expected a 'dm' model" -- "$dsrun" --task "$task" --generator dm --model "$work/cdm.h5" --samples 2
expect 2 "has no model" -- "$dsrun" --task "$task" --generator uniform --model "$work/dm.h5" --samples 2
expect 2 "not trainable" -- "$dsrun" train --task "$task" --generator uniform --data "$work/t.h5" --out "$work/x.h5"
expect 2 "needs --data" -- "$dsrun" train --task "$task" --generator dm --out "$work/x.h5"
expect 2 "dataset of task 'two_car'" -- "$dsrun" train --task "$build/plugins/libquadrotor.so" --generator dm --data "$work/t.h5" --out "$work/x.h5"
expect 2 "--validation" -- "$dsrun" train --task "$task" --generator dm --data "$work/t.h5" --out "$work/x.h5" --validation 1.5
exit $fail

#!/usr/bin/env bash
# Benchmark: what a bank that covers cr3bp's thrust axis buys the guesses at the protocol's
# 0.15 N. The shipped bank (data/cr3bp/train.h5) holds the 12-thrust grid only, whose nearest
# thrust is 0.182 N; this collects a second one on sampled thrusts (`dsrun collect --conditions`,
# uniform over [0.1, 1] N: no thrust is aimed at 0.15), bootstrapped (guesses from
# uniform:0.3,dm:0.7, the shipped dm), filters it as the training sets are filtered, appends it
# to the shipped bank, and then runs, 3 seeds x 200 guesses at 0.15 N with the protocol solver:
# uniform, nearest and the cdm (from noise, and start=nearest at start_level 0.05) on the
# shipped bank and on the shipped bank + the new one; and uniform at SLSQP's warm profile too,
# the best-configured uniform on cr3bp (data/sweeps/default.toml), for the speedups against it. Every step resumes: the collection from
# its journal (the same command again), the runs from their JSON summaries.
#   BUILD_DIR (default build)  WORK (default /work/collections/cr3bp-thrusts: the collection,
#   the banks and the summaries; outside the tree)  CONDITIONS (default 240)  GUESSES (16)
#   SAMPLES (200)  SEEDS ("1 2 3")  JOBS (default: cores)
# Example:
#   BUILD_DIR=build bench/cr3bp_thrust_bank.sh > bench/results/cr3bp/thrust_bank.txt
set -euo pipefail
cd "$(dirname "$0")/.."
build=${BUILD_DIR:-build}
work=${WORK:-/work/collections/cr3bp-thrusts}
conditions=${CONDITIONS:-240} guesses=${GUESSES:-16} samples=${SAMPLES:-200}
seeds=${SEEDS:-"1 2 3"} jobs=${JOBS:-$(nproc)}
dsrun=$build/dsrun
mkdir -p "$work/runs"
source bench/lib.sh
machine_line
echo "dsrun: $("$dsrun" --version)"
shipped=$(readlink -f data/cr3bp/train.h5)
collection=$work/collection.h5
if [ ! -s "$work/thrusts.h5" ]; then
  "$dsrun" collect --task cr3bp --solver slsqp --conditions "$conditions" --guesses "$guesses" \
    --seed 11 --time-limit 60 --hard-timeout 7200 --interleave 4 -j "$jobs" \
    --generator uniform:0.3,dm:0.7 --out "$collection" --no-progress > "$work/collect.log" 2>&1 \
    || { echo "collection failed: $(tail -5 "$work/collect.log")" >&2; exit 1; }
  "$dsrun" data filter "$collection" --float32 --out "$work/thrusts.h5.tmp" > /dev/null
  mv "$work/thrusts.h5.tmp" "$work/thrusts.h5"
fi
[ -s "$work/bank.h5" ] || {
  "$dsrun" data merge --concat "$shipped" "$work/thrusts.h5" --float32 --out "$work/bank.h5.tmp" \
    > /dev/null
  mv "$work/bank.h5.tmp" "$work/bank.h5"
}
echo "collection: $("$dsrun" data info "$collection" | sed -n 3p | sed 's/^ *//')"
echo "  after the filter (thrusts.h5): $("$dsrun" data info "$work/thrusts.h5" | sed -n 3p | sed 's/^ *//')"
echo "  $(grep -m1 'time: wall' "$work/collect.log" | sed 's/^ *//')"
for f in "$shipped" "$work/bank.h5"; do
  /usr/bin/python3 - "$f" <<'PY'
import sys, h5py, numpy as np
f = h5py.File(sys.argv[1], "r")
y = f["conditions"][:, 0]; a = f["attempts"]
ok = a["verified"][:] == 1; used = np.unique(a["condition"][:][ok])
order = used[np.argsort(np.abs(y[used] - 0.15))]
count = np.array([(ok & (a["condition"][:] == c)).sum() for c in order])
print("bank %s: %d verified optima over %d thrusts; nearest to 0.15 N: %s" % (
    sys.argv[1], ok.sum(), len(used),
    ", ".join("%.4f N (%d optima)" % (y[c], k) for c, k in zip(order[:3], count[:3]))))
k = int(np.searchsorted(np.cumsum(count), 200)) + 1  # nearest's 200 guesses take these thrusts
print("  nearest's 200 guesses at 0.15 N come from its %d nearest thrusts, up to %.4f N away" % (
    k, abs(y[order[k - 1]] - 0.15)))
PY
done
run() {  # NAME GENERATOR [dsrun flags ...]
  local name=$1 gen=$2
  shift 2
  for s in $seeds; do
    local j="$work/runs/$name-$s.json"
    [ -s "$j" ] && continue
    "$dsrun" --task cr3bp --generator "$gen" "$@" --samples "$samples" --seed "$s" -j "$jobs" -q \
      --no-progress --json "$j.tmp" 2> "$work/runs/$name-$s.err" \
      || { echo "  $name seed $s failed: $(head -c 300 "$work/runs/$name-$s.err")" >&2; continue; }
    mv "$j.tmp" "$j"
  done
}
run uniform uniform
run uniform-warm uniform --solver-opt profile=warm
run cdm cdm
for b in shipped bank; do
  f=$shipped
  [ $b = bank ] && f=$work/bank.h5
  run "nearest-$b" nearest --data "$f"
  run "cdm-nearest-$b" cdm --generator-opt start=nearest --generator-opt start_level=0.05 \
    --generator-opt "start_data=$f"
done
/usr/bin/python3 - "$work/runs" "$seeds" <<'PY'
import json, os, statistics, sys
d, seeds = sys.argv[1], sys.argv[2].split()
rows = [("uniform", "uniform"), ("uniform-warm", "uniform, slsqp profile=warm"), ("cdm", "cdm (from noise)"),
        ("nearest-shipped", "nearest, shipped bank"), ("cdm-nearest-shipped", "cdm start=nearest, shipped bank"),
        ("nearest-bank", "nearest, shipped + sampled thrusts"), ("cdm-nearest-bank", "cdm start=nearest, shipped + sampled thrusts")]
def runs(n): return [json.load(open(p)) for s in seeds if os.path.exists(p := os.path.join(d, f"{n}-{s}.json"))]
q = lambda n, s: json.load(open(os.path.join(d, f"{n}-{s}.json")))["time_s"]["q25"]
u = {s: q("uniform", s) for s in seeds}
best = {s: min(q("uniform", s), q("uniform-warm", s)) for s in seeds}
revisions = set()
print("%-46s %12s %10s %10s %12s %10s %9s %8s" % ("method (cr3bp, 0.15 N, slsqp)", "ok/guesses", "q25 [s]", "median [s]", "median evals", "vs uniform", "vs best", "raw V"))
for n, label in rows:
    r = runs(n)
    if not r: print("%-46s %12s" % (label, "no run")); continue
    ok = sum(x["successes"] for x in r); tot = sum(x["samples"] for x in r)
    q25 = statistics.mean(x["time_s"]["q25"] for x in r); med = statistics.mean(x["time_s"]["median"] for x in r)
    ev = statistics.mean(x["iterations"]["median"] for x in r)
    sp = statistics.mean(u[str(x["seed"])] / x["time_s"]["q25"] for x in r)
    sb = statistics.mean(best[str(x["seed"])] / x["time_s"]["q25"] for x in r)
    v = statistics.mean(x["violation_raw"]["mean"] for x in r)
    revisions.update(x["provenance"]["git_revision"] for x in r)
    print("%-46s %12s %10.4f %10.4f %12.1f %9.2fx %8.2fx %8.3f" % (label, f"{ok}/{tot}", q25, med, ev, sp, sb, v))
print("(mean over seeds %s of the per-seed value; 'vs uniform': uniform's q25 of the same seed at the same (protocol) solver / the method's; 'vs best': the lower of uniform's q25 at the protocol and the warm profile, same seed / the method's; runs at revision %s; JSON in %s)" % (" ".join(seeds), ", ".join(sorted(revisions)), d))
PY

#!/usr/bin/env bash
# dsrun collect / dsrun data end to end: a reference collection; kill -9 at random moments and
# resume until complete, then the result equals the reference (no attempt lost or duplicated,
# the file readable after every kill); SIGINT saves and exits 130; shards merged equal the
# reference; data info/filter/merge; the optimal-uniform and nearest generators; bad input refused.
# Arguments: BUILD_DIR PYTHON (with h5py: Debian's python3-h5py).
set -uo pipefail
build=$1 py=$2
dsrun=$build/dsrun
here=$(cd "$(dirname "$0")" && pwd)
work=$(mktemp -d /tmp/ds_collect_XXXXXX)
trap 'rm -rf "$work"' EXIT
source "$(dirname "$0")/lib.sh"
same() { "$py" "$here/compare_datasets.py" "$1" "$2" && ok "$3" || bad "$3"; }

args=(collect --task "$build/plugins/libtwo_car.so" --solver slsqp --conditions 3 --guesses 8
      --seed 5 --jobs 2 --no-progress --checkpoint 0.5)
"$dsrun" "${args[@]}" --out "$work/ref.h5" 2> "$work/ref.log" || { bad "reference collection"; cat "$work/ref.log"; }
[ -f "$work/ref.h5" ] && [ ! -f "$work/ref.h5.journal" ] && ok "reference written, journal removed" \
  || bad "reference file / journal state"

# kill -9 at random moments, resume each time: the file is readable after every kill, and the
# attempts recorded (file + journal, as the next run's "resuming: N" reports) never go back.
# A run killed before it printed its header had not read the file yet: its count is unknown ("?").
kills=0 before=0 counts=""
recorded() {
  grep -q "^diffusolve collect:" "$1" || { echo "?"; return; }
  grep -oE "resuming: [0-9]+" "$1" | grep -oE "[0-9]+" || echo 0
}
for i in $(seq 1 12); do
  "$dsrun" "${args[@]}" --out "$work/k.h5" > /dev/null 2> "$work/k$i.log" &
  pid=$!
  t=$(((RANDOM % 9 + 1) * ${DS_TEST_SLOWDOWN:-1}))  # tenths of a second
  sleep "$((t / 10)).$((t % 10))"
  if kill -9 "$pid" 2> /dev/null; then kills=$((kills + 1)); fi
  wait "$pid" 2> /dev/null
  if [ -f "$work/k.h5" ] && ! "$dsrun" data info "$work/k.h5" -q; then bad "unreadable after kill $i"; fi
  now=$(recorded "$work/k$i.log")
  counts="$counts $now"
  [ "$now" = "?" ] && continue
  [ "$now" -ge "$before" ] || bad "run $i started with $now attempts, the one before with $before"
  before=$now
done
"$dsrun" "${args[@]}" --out "$work/k.h5" 2> "$work/k.log" || { bad "final resume"; cat "$work/k.log"; }
final=$(recorded "$work/k.log")
[ "$final" -ge "$before" ] || bad "the final run started with $final attempts, fewer than $before"
[ "$before" -gt 0 ] || bad "no attempt recorded across the $kills kills"
echo "collect: killed $kills times; attempts recorded at the start of each run:$counts, final run $final; $(grep -E 'complete' "$work/k.log")"
same "$work/ref.h5" "$work/k.h5" "after $kills kill -9 and resumes the dataset equals the uninterrupted one"
[ ! -f "$work/k.h5.journal" ] && ok "journal removed when complete" || bad "journal left behind"

# Running a complete collection again does nothing.
"$dsrun" "${args[@]}" --out "$work/k.h5" 2> "$work/again.log"
grep -q "complete: 0 new attempts" "$work/again.log" && ok "complete collection: nothing redone" \
  || { bad "rerun redid work"; cat "$work/again.log"; }
sum_before=$(sha256sum < "$work/k.h5")
"$dsrun" "${args[@]}" --out "$work/k.h5" 2> /dev/null
[ "$(sha256sum < "$work/k.h5")" = "$sum_before" ] && ok "a no-op rerun leaves the file byte for byte" \
  || bad "a no-op rerun rewrote the file"

# SIGINT while the collection runs (sent once it has recorded an attempt, with most of the 24
# still to do): it saves, says how to continue and exits 130, having recorded N of 24 attempts,
# 0 < N < 24; the resume starts from those N, records the other 24 - N, and equals the reference.
declare -A journal_header=()
some_recorded() { [ -f "$work/i.h5" ] || journal_grew "$work/i.h5.journal"; }
"$dsrun" "${args[@]}" --out "$work/i.h5" > /dev/null 2> "$work/int.log" &
pid=$!
wait_for "$pid" $((60 * ${DS_TEST_SLOWDOWN:-1})) some_recorded
kill -INT "$pid"
wait "$pid"
rc=$?
stopped=$(grep -oE "^interrupted: [0-9]+ new attempts" "$work/int.log" | grep -oE "[0-9]+" || echo 0)
if [ "$rc" -eq 130 ] && [ "$stopped" -gt 0 ] && [ "$stopped" -lt 24 ] &&
   grep -q "run the same command again" "$work/int.log"; then
  ok "SIGINT -> 130 with a resume hint, after $stopped of 24 attempts"
else
  bad "SIGINT did not stop the collection: exit $rc (wanted 130), $stopped of 24 attempts at the stop"
  cat "$work/int.log"
fi
"$dsrun" data info "$work/i.h5" -q && ok "readable after SIGINT" || bad "unreadable after SIGINT"
"$dsrun" "${args[@]}" --out "$work/i.h5" 2> "$work/int-resume.log"
grep -q "^resuming: $stopped attempts already recorded" "$work/int-resume.log" &&
  grep -q "^complete: $((24 - stopped)) new attempts" "$work/int-resume.log" &&
  ok "the resume starts from the $stopped saved attempts and records the other $((24 - stopped))" ||
  { bad "resume after SIGINT (expected $stopped recorded)"; cat "$work/int-resume.log"; }
same "$work/ref.h5" "$work/i.h5" "interrupted + resumed equals the reference"

# Another collection on the same file is refused, the file untouched.
other=(collect --task "$build/plugins/libtwo_car.so" --solver slsqp --conditions 1 --guesses 2
       --seed 6 --jobs 2 --no-progress)
expect 2 "holds a different collection" -- "$dsrun" "${other[@]}" --out "$work/k.h5"
same "$work/ref.h5" "$work/k.h5" "refused collection left the file untouched"

# Shards and merge.
"$dsrun" "${args[@]}" --shard 0/2 --out "$work/s0.h5" -q && "$dsrun" "${args[@]}" --shard 1/2 --out "$work/s1.h5" -q \
  && "$dsrun" data merge "$work/s1.h5" "$work/s0.h5" --out "$work/merged.h5" -q || bad "shards"
same "$work/ref.h5" "$work/merged.h5" "two shards merged equal the one-process collection"

# data info --json, filter, merge --concat.
"$dsrun" data info "$work/ref.h5" --json "$work/info.json" > "$work/info.txt" || bad "data info"
grep -q "histogram of J" "$work/info.txt" && ok "data info prints a histogram" || bad "no histogram"
"$dsrun" data filter "$work/ref.h5" --out "$work/train.h5" --float32 -q || bad "data filter"
"$py" - "$work/info.json" "$work/train.h5" <<'PY' && ok "info JSON and filtered training set" || bad "info / filter"
import json, sys
import h5py, numpy as np
i = json.load(open(sys.argv[1]))
assert i["task"] == "two_car" and i["attempts"] == 24 and i["conditions"] == 3, i
assert 0 <= i["verified"] <= 24 and i["objective_threshold"] == 12
t = h5py.File(sys.argv[2], "r")
assert t.attrs["kind"] in (b"training", "training")
assert t["attempts/x"].dtype == np.float32 and t["attempts/x"].shape[1] == 81
assert (t["attempts/verified"][:] == 1).all() and (t["attempts/objective"][:] <= 12).all()
assert len(t["attempts/x"]) == i["verified_under_threshold"], (len(t["attempts/x"]), i)
PY
# data export: the attempts in the record schema, the same that dsrun run writes.
expect 2 "export/records.jsonl" -- "$dsrun" data export "$work/ref.h5" --out "$work/export/records.jsonl"
expect 2 "needs --out" -- "$dsrun" data export "$work/ref.h5"
"$dsrun" data export "$work/ref.h5" --out "$work/records.jsonl" -q || bad "data export"
"$py" - "$work/ref.h5" "$work/records.jsonl" <<'PY' && ok "data export: one record per attempt, schema 1" || bad "data export records"
import json, sys
import h5py, numpy as np
a = h5py.File(sys.argv[1], "r")["attempts"]
c = h5py.File(sys.argv[1], "r")["conditions"][:]
recs = [json.loads(l) for l in open(sys.argv[2])]
assert len(recs) == len(a["job"]) == 24, len(recs)
for k, r in enumerate(recs):
    assert r["schema"] == 1 and r["index"] == a["job"][k] and r["sample"] == a["guess"][k], r["index"]
    assert r["success"] == bool(a["verified"][k]) and r["iterations"] == a["iterations"][k]
    assert np.allclose(r["y"], c[r["condition"]]), (r["y"], c[r["condition"]])
    x = np.array([np.nan if v is None else v for v in r["x"]])
    assert np.array_equal(x, a["x"][k], equal_nan=True), k
    if r["success"]:
        assert r["objective"] == a["objective"][k]
PY
"$dsrun" "${other[@]}" --out "$work/other.h5" -q || bad "second collection"
expect 2 "different collection.*--concat" -- "$dsrun" data merge "$work/ref.h5" "$work/other.h5" --out "$work/x.h5"
"$dsrun" data merge --concat "$work/ref.h5" "$work/other.h5" --out "$work/cat.h5" -q \
  && [ "$("$py" -c "import h5py; f = h5py.File('$work/cat.h5'); print(len(f['conditions']), len(f['attempts/job']))")" = "4 26" ] \
  && ok "merge --concat appends conditions" || bad "merge --concat"

# optimal-uniform from the filtered set.
"$dsrun" --task "$build/plugins/libtwo_car.so" --generator optimal-uniform --data "$work/train.h5" \
  --solver slsqp --samples 4 --conditions 2 -q --json "$work/ou.json" && ok "optimal-uniform runs with --data" \
  || bad "optimal-uniform"
expect 2 "dataset of task 'two_car'" -- "$dsrun" --task "$build/plugins/libquadrotor.so" \
  --generator optimal-uniform --data "$work/train.h5" --samples 2 -q

# nearest: at a condition near one of the set's, the guesses are exactly that condition's
# verified solutions (all of them, once each, in a seeded order); with more guesses than that
# condition holds, the next-nearest condition's solutions fill the pool.
"$py" - "$work/train.h5" "$work" <<'PY' > "$work/nearest.args" || bad "nearest: reading the training set"
import sys, h5py, numpy as np
f = h5py.File(sys.argv[1], "r"); a = f["attempts"]; c = f["conditions"][:]
lo, hi = f["bounds/condition_lower"][:], f["bounds/condition_upper"][:]
cond, ver = a["condition"][:], a["verified"][:].astype(bool)
for i in range(len(c)):
    own = int(np.sum(ver & (cond == i)))
    if own == 0: continue
    y = c[i] + 1e-3 * (hi - lo)  # near condition i, not equal to it
    d = np.linalg.norm((c - y) / (hi - lo), axis=1); d[i] = np.inf
    nxt = int(np.argmin(d))
    print(i, own, nxt, ",".join("%.17g" % v for v in y))
PY
nearest_ok=1 nearest_runs=0
while read -r ci own nxt y; do
  nearest_runs=$((nearest_runs + 1))
  for n in "$own" "$((own + 1))"; do
    "$dsrun" --task "$build/plugins/libtwo_car.so" --generator nearest --data "$work/train.h5" \
      --condition "$y" --samples "$n" --seed 3 --raw-only -q --out "$work/nearest-$ci-$n" \
      || { nearest_ok=0; continue; }
    "$py" - "$work/train.h5" "$work/nearest-$ci-$n/records.jsonl" "$ci" "$nxt" "$n" "$own" <<'PY' || nearest_ok=0
import sys, json, h5py, numpy as np
f = h5py.File(sys.argv[1], "r"); a = f["attempts"]
ci, nxt, n, own = (int(v) for v in sys.argv[3:7])
cond, ver, X = a["condition"][:], a["verified"][:].astype(bool), a["x"][:].astype(float)
mine = X[ver & (cond == ci)]; theirs = X[ver & (cond == nxt)]
g = np.array([json.loads(l)["x0"] for l in open(sys.argv[2])])
assert len(g) == n, (len(g), n)
def index_in(rows, x):
    hit = np.nonzero(np.all(np.abs(rows - x) <= 1e-6 * (1 + np.abs(rows)), axis=1))[0]
    return int(hit[0]) if len(hit) else -1
from_mine = [index_in(mine, x) for x in g]
got = sorted(i for i in from_mine if i >= 0)
assert got == list(range(own)), ("not each of condition %d's solutions once" % ci, got)
if n > own:
    extra = [x for x, i in zip(g, from_mine) if i < 0]
    assert len(extra) == 1 and index_in(theirs, extra[0]) >= 0, "the extra guess is not the next condition's"
PY
  done
done < "$work/nearest.args"
[ "$nearest_runs" -gt 0 ] && [ "$nearest_ok" = 1 ] \
  && ok "nearest: the nearest condition's solutions, then the next one's ($nearest_runs conditions)" \
  || bad "nearest generator (conditions checked: $nearest_runs)"
expect 2 "dataset of task 'two_car'" -- "$dsrun" --task "$build/plugins/libquadrotor.so" \
  --generator nearest --data "$work/train.h5" --samples 2 -q
expect 2 "does not read a dataset" -- "$dsrun" --task "$build/plugins/libtwo_car.so" --generator uniform \
  --data "$work/train.h5" --samples 2 -q

# Faulty tasks: hung solves are cut at the hard cut-off and crashed ones recorded; the
# collection completes, and rerunning it redoes nothing.
for f in hang segv; do
  "$dsrun" collect --task "$build/tests/plugins/libtoy.so" --task-opt fault=$f --solver slsqp \
    --conditions 2 --guesses 6 --seed 1 --jobs 2 --hard-timeout 1 --no-progress -q \
    --out "$work/fault-$f.h5" || bad "collect with fault=$f"
  "$dsrun" data info "$work/fault-$f.h5" -q --json "$work/fault-$f.json"
  "$py" - "$work/fault-$f.json" $f <<'PY' && ok "fault=$f: every attempt recorded with its cause" || bad "fault=$f records"
import json, sys
i = json.load(open(sys.argv[1]))
want = {"hang": "timed_out", "segv": "crashed"}[sys.argv[2]]
assert i["attempts"] == 12 and i["distinct_jobs"] == 12, i
assert i["status_counts"].get(want, 0) >= 1 and i["verified"] >= 1, i["status_counts"]
PY
done

# The shipped solution banks: optimal-uniform without --data finds data/<task>/train.h5.
for t in two_car quadrotor cr3bp; do
  if "$dsrun" --task "$build/plugins/lib$t.so" --generator optimal-uniform --solver slsqp \
       --solver-opt maxeval=1 --samples 2 --conditions 1 -q --json "$work/bank-$t.json" \
     && grep -q "data/$t/train.h5" "$work/bank-$t.json"; then
    ok "$t: optimal-uniform uses the shipped bank"
  else
    bad "$t: shipped bank"
  fi
done
expect 2 "no shipped solution bank" -- env DIFFUSOLVE_DATA_PATH=/nonexistent "$dsrun" \
  --task "$build/tests/plugins/libtoy.so" --generator optimal-uniform --samples 1

# A mixture of generators: each attempt records its proposer; the allocation is fixed per
# guess index (largest remainder: 5 of 8 guesses from uniform at 0.6, then 3 from dm); data info
# breaks the attempts down by proposer; data compare sees the same conditions in both files.
mix=(collect --task "$build/plugins/libtwo_car.so" --solver slsqp --conditions 3 --guesses 8 --seed 4
     --jobs 2 --time-limit 5 --no-progress)
"$dsrun" "${mix[@]}" --generator uniform:0.6,dm:0.4 --out "$work/mix.h5" 2> "$work/mix.log" ||
  { cat "$work/mix.log"; bad "mixture collect"; }
grep -q "proposed by dm: 9 attempts" "$work/mix.log" && grep -q "time: wall" "$work/mix.log" &&
  ok "mixture collect: 9 dm attempts reported, time breakdown printed" || { bad "mixture log"; cat "$work/mix.log"; }
"$py" - "$work/mix.h5" <<'PY' && ok "mixture: proposer = component of guess index (0 for g < 5)" || bad "mixture proposer"
import sys, h5py, numpy as np
f = h5py.File(sys.argv[1])
assert f.attrs["generator"] in ("uniform:0.6,dm:0.4", b"uniform:0.6,dm:0.4"), f.attrs["generator"]
g, p = f["attempts/guess"][:], f["attempts/proposer"][:]
assert len(g) == 24 and np.array_equal(p, (g >= 5).astype(p.dtype)), (g, p)
PY
"$dsrun" data info "$work/mix.h5" | grep -c "proposed by uniform: 15 attempts" > /dev/null &&
  ok "data info: by proposer" || bad "data info by proposer"
"$dsrun" "${mix[@]}" --generator uniform --out "$work/mixu.h5" 2> /dev/null
"$dsrun" data compare "$work/mixu.h5" "$work/mix.h5" --json "$work/cmp.json" > "$work/cmp.txt" &&
  "$py" -c "import json,sys; j=json.load(open(sys.argv[1])); assert j['conditions_compared'] == 3 and j['base']['attempts'] == j['other']['attempts'] == 24, j" "$work/cmp.json" &&
  grep -q "over 3 common conditions" "$work/cmp.txt" && ok "data compare: 3 common conditions" ||
  { bad "data compare"; cat "$work/cmp.txt"; }
expect 2 "weight 'x' of 'dm' is not a number" -- "$dsrun" "${mix[@]}" --generator uniform:1,dm:x --out "$work/bad.h5"
expect 2 "'dm' is named twice" -- "$dsrun" "${mix[@]}" --generator dm,dm --out "$work/bad.h5"
expect 2 "no condition in common" -- "$dsrun" data compare "$work/mix.h5" "$work/ref.h5"

# Bad input.
head -c 3000 "$work/ref.h5" > "$work/trunc.h5"
echo "not a dataset" > "$work/text.h5"
expect 2 "trunc.h5" -- "$dsrun" data info "$work/trunc.h5"
expect 2 "text.h5: not a diffusolve file" -- "$dsrun" data info "$work/text.h5"
expect 2 "text.h5: not a diffusolve file" -- "$dsrun" --task "$build/plugins/libtwo_car.so" --generator optimal-uniform --data "$work/text.h5" --samples 2 -q
expect 2 "--guesses 0" -- "$dsrun" collect --task "$build/plugins/libtwo_car.so" --conditions 2 --guesses 0 --out "$work/b.h5"
expect 2 "--shard 2/2" -- "$dsrun" collect --task "$build/plugins/libtwo_car.so" --conditions 2 --shard 2/2 --out "$work/b.h5"
expect 2 "--shard x" -- "$dsrun" collect --task "$build/plugins/libtwo_car.so" --conditions 2 --shard x --out "$work/b.h5"
expect 2 "needs --out" -- "$dsrun" collect --task "$build/plugins/libtwo_car.so" --conditions 2
expect 2 "exactly one of" -- "$dsrun" collect --task "$build/plugins/libtwo_car.so" --out "$work/b.h5"
expect 2 "no collection grid" -- "$dsrun" collect --task "$build/plugins/libtwo_car.so" --grid --out "$work/b.h5"
expect 2 "--condition" -- "$dsrun" collect --task "$build/plugins/libtwo_car.so" --condition 1,2 --out "$work/b.h5"
expect 2 "not a diffusolve journal" -- bash -c "echo junk > '$work/j.h5.journal'; '$dsrun' ${args[*]} --out '$work/j.h5'"
exit $fail

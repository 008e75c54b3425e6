#!/usr/bin/env bash
# Same optima before and after (issue 18): runs `dsrun --task T [--solver S] --seed 1 --samples N`
# with two builds' dsrun on the same guesses and compares every record: the same verified / not
# verified outcome and the same objective to 1e-8 (relative to 1 + |J|), plus the median solve time.
#   Usage: scripts/check_optima.sh BASE_BUILD NEW_BUILD [task[:solver] ...]
#   (default: two_car two_car:ipopt quadrotor cr3bp; no solver = the task's protocol solver)
#   SAMPLES (default 20)   REPEATS (default 3): each build runs that many times, alternating
#   base, new, base, new, ...; the optima are compared on every run, and a record's solve time is
#   its minimum over the repeats (this machine's run-to-run noise is about 20% on one run).
#   Prints one line per task and exits 1 when any record differs.
set -euo pipefail
base=$1 new=$2
shift 2
tasks=("$@")
[ ${#tasks[@]} -gt 0 ] || tasks=(two_car two_car:ipopt quadrotor cr3bp)
samples=${SAMPLES:-20}
repeats=${REPEATS:-3}
echo "base: $base (dsrun $("$base/dsrun" --version)), new: $new (dsrun $("$new/dsrun" --version))"
echo "command: scripts/check_optima.sh $base $new ${tasks[*]} (SAMPLES=$samples REPEATS=$repeats)"
work=$(mktemp -d /tmp/ds_optima_XXXXXX)
trap 'rm -rf "$work"' EXIT
status=0
for spec in "${tasks[@]}"; do
  t=${spec%%:*}
  solver=()
  [ "$spec" != "$t" ] && solver=(--solver "${spec#*:}")
  t_label=${spec/:/.}
  for rep in $(seq 1 "$repeats"); do
    for side in base new; do
      build=$base
      [ "$side" = new ] && build=$new
      run=$work/$t_label.$side.$rep
      (cd "$build" && ./dsrun --task "$t" "${solver[@]}" --seed 1 --samples "$samples" --jobs 1 \
        --no-progress -q --out "$run" > "$run.log" 2>&1) ||
        { echo "$spec: dsrun failed in $build"; cat "$run.log"; status=1; continue 3; }
    done
  done
  python3 - "$spec" "$work/$t_label" "$repeats" <<'PY' || status=1
import json, statistics, sys
task, prefix, repeats = sys.argv[1], sys.argv[2], int(sys.argv[3])
key = lambda r: (r["condition"], r["sample"])
def load(side, rep):
    rs = [json.loads(l) for l in open(f"{prefix}.{side}.{rep}/records.jsonl") if l.strip()]
    return sorted(rs, key=key)
runs = {side: [load(side, rep) for rep in range(1, repeats + 1)] for side in ("base", "new")}
ra, rb = runs["base"][0], runs["new"][0]
assert len(ra) == len(rb), (len(ra), len(rb))
for side in runs:
    for other in runs[side][1:]:
        for x, y in zip(runs[side][0], other):
            if x["success"] != y["success"] or (x["success"] and x["objective"] != y["objective"]):
                print(f"  {task}: {side} build not deterministic at condition {x['condition']} sample {x['sample']}")
                sys.exit(1)
def best_times(side):
    return [min(run[i]["solve_time_s"] for run in runs[side]) for i in range(len(ra))]
bad = 0
worst = 0.0
for x, y in zip(ra, rb):
    assert key(x) == key(y)
    if x["success"] != y["success"]:
        bad += 1
        print(f"  {task} condition {x['condition']} sample {x['sample']}: verified {x['success']} -> {y['success']}")
        continue
    if x["success"]:
        d = abs(x["objective"] - y["objective"]) / (1 + abs(x["objective"]))
        worst = max(worst, d)
        if d > 1e-8:
            bad += 1
            print(f"  {task} condition {x['condition']} sample {x['sample']}: J {x['objective']!r} -> {y['objective']!r}")
ta = statistics.median(best_times("base"))
tb = statistics.median(best_times("new"))
ok = sum(r["success"] for r in ra)
print(f"{task}: {len(ra)} records, {ok} verified in both, {bad} differing, worst relative J difference {worst:.1e}; "
      f"median solve time (best of {repeats}) {ta:.4f} s -> {tb:.4f} s ({tb / ta:.2f}x)")
sys.exit(1 if bad else 0)
PY
done
exit $status

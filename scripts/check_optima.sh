#!/usr/bin/env bash
# Same optima before and after (issue 18): runs `dsrun --task T [--solver S] --seed 1 --samples N`
# with two builds' dsrun on the same guesses and compares every record: the same verified / not
# verified outcome and the same objective to 1e-8 (relative to 1 + |J|), plus the median solve time.
#   Usage: scripts/check_optima.sh BASE_BUILD NEW_BUILD [task[:solver] ...]
#   (default: two_car two_car:ipopt quadrotor cr3bp; no solver = the task's protocol solver)
#   SAMPLES (default 20)
#   Prints one line per task and exits 1 when any record differs.
set -euo pipefail
base=$1 new=$2
shift 2
tasks=("$@")
[ ${#tasks[@]} -gt 0 ] || tasks=(two_car two_car:ipopt quadrotor cr3bp)
samples=${SAMPLES:-20}
echo "base: $base (dsrun $("$base/dsrun" --version)), new: $new (dsrun $("$new/dsrun" --version))"
echo "command: scripts/check_optima.sh $base $new ${tasks[*]} (SAMPLES=$samples)"
work=$(mktemp -d /tmp/ds_optima_XXXXXX)
trap 'rm -rf "$work"' EXIT
status=0
for spec in "${tasks[@]}"; do
  t=${spec%%:*}
  solver=()
  [ "$spec" != "$t" ] && solver=(--solver "${spec#*:}")
  t_label=${spec/:/.}
  for side in base new; do
    build=$base
    [ "$side" = new ] && build=$new
    (cd "$build" && ./dsrun --task "$t" "${solver[@]}" --seed 1 --samples "$samples" --jobs 1 \
      --no-progress -q --out "$work/$t_label.$side" > "$work/$t_label.$side.log" 2>&1) ||
      { echo "$spec: dsrun failed in $build"; cat "$work/$t_label.$side.log"; status=1; continue 2; }
  done
  python3 - "$spec" "$work/$t_label.base/records.jsonl" "$work/$t_label.new/records.jsonl" <<'PY' || status=1
import json, statistics, sys
task, a, b = sys.argv[1:4]
ra = [json.loads(l) for l in open(a) if l.strip()]
rb = [json.loads(l) for l in open(b) if l.strip()]
key = lambda r: (r["condition"], r["sample"])
ra.sort(key=key); rb.sort(key=key)
assert len(ra) == len(rb), (len(ra), len(rb))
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
ta = statistics.median(r["solve_time_s"] for r in ra)
tb = statistics.median(r["solve_time_s"] for r in rb)
ok = sum(r["success"] for r in ra)
print(f"{task}: {len(ra)} records, {ok} verified in both, {bad} differing, worst relative J difference {worst:.1e}; "
      f"median solve time {ta:.4f} s -> {tb:.4f} s ({tb / ta:.2f}x)")
sys.exit(1 if bad else 0)
PY
done
exit $status

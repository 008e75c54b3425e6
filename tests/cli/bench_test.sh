#!/usr/bin/env bash
# dsrun bench: a small sweep end to end (report, tables, figures), resume by cell, a changed
# sweep reruns only what changed, kill -9 and resume, TOML and JSON sweeps alike, bad input.
# Arguments: BUILD_DIR PYTHON [PART]: PART report (sections 1, 2, 4, 6: Cli.BenchReportResumeAndErrors),
# robust (1b and 3: baseline settings, cell keys of a changed plugin, --in-process, kill -9 and
# resume: Cli.BenchBaselinesKillResume) or all (the default). ctest runs the two parts side by side.
# The robust part says SKIPPED in the sanitizer suite (DS_TEST_SANITIZED=1): there its ~60 Ipopt
# solves take 8x longer (ASan's allocator page-faults on MUMPS's work arrays: 8 two_car solves,
# 1.7 s -> 16.4 s, 6.7 s of it system time), and it tests processes and cell keys; the bench code
# runs under the sanitizers in the report part, Cli.BenchQuickSweep, Cli.BenchMpi and the
# experiment library's unit tests.
set -uo pipefail
build=$1 py=$2
work=$(mktemp -d /tmp/ds_bench_XXXXXX)
trap 'rm -rf "$work"' EXIT
. "$(dirname "$0")/lib.sh"
ds=$build/dsrun
small=(bench --sweep quick --tasks two_car --generators uniform,dm --no-progress)

part=${3:-all}  # report (1, 2, 4, 6), robust (1b, 3) or all
want() { [ "$part" = all ] || [ "$part" = "$1" ]; }
case $part in report | robust | all) ;; *) echo "bench_test.sh: PART '$part': expected report, robust or all" >&2; exit 2 ;; esac
if [ "$part" = robust ] && [ "${DS_TEST_SANITIZED:-0}" = 1 ]; then
  echo "SKIPPED in the sanitizer suite: baselines, cell keys, --in-process, kill -9 (see the script's header)"
  exit 77
fi

if want report; then
# 1. The report: three tables, the paper side by side, figures, CSV and JSON.
"$ds" "${small[@]}" --samples 4 --jobs 2 --seeds 2 --out "$work/b" 2> "$work/b.log" || { cat "$work/b.log"; bad "bench failed"; }
grep -q "6 cells run, 0 resumed" "$work/b.log" && ok "6 cells (uniform, dm, oracle x 2 seeds)" ||
  { bad "cell count"; cat "$work/b.log"; }
for h in "## Table 1" "## Table 2" "## Table 3" "paper (SNOPT)" "## Cut-off time" \
         "## Against the paper" "## Provenance" "computed at revision"; do
  grep -q "$h" "$work/b/report.md" && ok "report has '$h'" || bad "report lacks '$h'"
done
for f in time-hist-two_car-ipopt cutoff-two_car-ipopt raw-refined-two_car diverse-two_car; do
  if [ -s "$work/b/figures/$f.svg" ] && grep -q "figures/$f.svg" "$work/b/report.md" &&
     grep -q "<polyline" "$work/b/figures/$f.svg"; then ok "figure $f drawn and embedded"
  else bad "figure $f"; fi
done
"$py" - "$work/b" <<'PY' && ok "report.json and CSVs agree with the cells" || bad "report.json / CSV check"
import csv, json, sys, glob, os
d = sys.argv[1]
rep = json.load(open(os.path.join(d, "report.json")))
rows = {(r["task"], r["solver"], r["method"]): r for r in rep["rows"]}
assert set(m for _, _, m in rows) == {"uniform", "dm", "oracle"}, rows.keys()
total = 0
for (t, s, m), r in rows.items():
    n = ok = 0
    for f in glob.glob(os.path.join(d, "cells", t, s, m, "seed-*", "records.jsonl")):
        for line in open(f):
            rec = json.loads(line); n += 1; ok += rec["success"]
    assert (n, ok) == (r["samples"], r["successes"]), (m, n, ok, r["samples"], r["successes"])
    total += n
    assert r["seeds"] == 2 and len(r["per_seed"]["feasible_optimal_ratio"]) == 2
assert rows[("two_car", "ipopt", "uniform")]["speedup_q25"] == 1.0
t1 = list(csv.DictReader(open(os.path.join(d, "table1.csv"))))
assert len(t1) == 3 and all(0 <= float(x["ratio"]) <= 1 for x in t1)
t1p = {x["method"]: x["paper_ratio"] for x in t1}
assert abs(float(t1p["dm"]) - 0.945) < 1e-9, t1p       # the paper's Table 1 beside ours
t2 = list(csv.DictReader(open(os.path.join(d, "table2.csv"))))
assert {"time_q25_s", "time_q25_ci95_s", "speedup_q25", "vendi_solutions"} <= set(t2[0])
t3 = list(csv.DictReader(open(os.path.join(d, "table3.csv"))))
orc = [x for x in t3 if x["method"] == "oracle"][0]
assert float(orc["raw_feasible_permille"]) > 900, orc  # the oracle starts at verified optima
assert len(rep["figures"]) == 4
PY

# 2. Resume: a rerun runs nothing; a lost cell is the only one run again.
"$ds" "${small[@]}" --samples 4 --jobs 2 --seeds 2 --out "$work/b" 2> "$work/r.log"
grep -q "0 cells run, 6 resumed" "$work/r.log" && ok "rerun resumes every cell" || { bad "resume"; cat "$work/r.log"; }
rm "$work/b/cells/two_car/ipopt/dm/seed-2/summary.json"
"$ds" "${small[@]}" --samples 4 --jobs 2 --seeds 2 --out "$work/b" 2> "$work/r.log"
grep -q "1 cells run, 5 resumed" "$work/r.log" && ok "only the lost cell reruns" || { bad "partial resume"; cat "$work/r.log"; }
# A changed axis reruns only the cells it changes (the seeds 1, 2 cells of --seeds 3 are kept).
"$ds" "${small[@]}" --samples 4 --jobs 2 --seeds 3 --out "$work/b" 2> "$work/r.log"
grep -q "5 cells run, 4 resumed" "$work/r.log" && ok "--seeds 3 adds the seed-3 cells and redoes the oracle" ||
  { bad "changed sweep"; cat "$work/r.log"; }

# 4. The same sweep as JSON is the same sweep (every cell resumes).
cat > "$work/s.json" <<'J'
{"tasks": ["two_car"], "generators": ["uniform", "dm"], "solvers": ["protocol"],
 "samples": 4, "seeds": 3, "oracle": true,
 "per_task": {"quadrotor": {"samples": 4}, "cr3bp": {"samples": 2, "time_limit": 20}},
 "solver_options": {"ipopt": {"hessian_approximation": "exact"}}}
J
"$ds" bench --sweep "$work/s.json" --jobs 2 --no-progress --out "$work/b" 2> "$work/j.log"
grep -q "0 cells run, 9 resumed" "$work/j.log" && ok "JSON sweep = TOML sweep" || { bad "JSON sweep"; cat "$work/j.log"; }

# 5. MPI: tests/cli/bench_mpi_test.sh (its own test, SKIPPED where mpirun is missing).

# 6. Bad input: one clear message naming the input, exit 2 (3 for plugins), no crash.
expect 2 "no such shipped sweep" -- "$ds" bench --sweep nosuch --out "$work/x"
expect 2 "expected a .toml or .json" -- "$ds" bench --sweep "$work/s.txt" --out "$work/x"
echo 'tasks = ["two_car"]' > "$work/bad.toml"; echo 'sampels = 3' >> "$work/bad.toml"
expect 2 "'sampels' is not a sweep key" -- "$ds" bench --sweep "$work/bad.toml" --out "$work/x"
printf 'tasks = ["two_car"\nsamples = 3\n' > "$work/syntax.toml"
expect 2 "syntax.toml: not valid TOML at line" -- "$ds" bench --sweep "$work/syntax.toml" --out "$work/x"
echo '{"samples": -3}' > "$work/neg.json"
expect 2 "'samples' is -3, expected 1" -- "$ds" bench --sweep "$work/neg.json" --out "$work/x"
echo '{"tasks": "two_car"}' > "$work/type.json"
expect 2 "'tasks' must be a non-empty list" -- "$ds" bench --sweep "$work/type.json" --out "$work/x"
echo '{"tasks": ["two_car"' > "$work/trunc.json"
expect 2 "trunc.json: not valid JSON" -- "$ds" bench --sweep "$work/trunc.json" --out "$work/x"
echo '{"solver_options": {"ipopt": {"no_such_option": 1}}}' > "$work/opt.json"
expect 2 "solver_options.ipopt.no_such_option" -- "$ds" bench --sweep "$work/opt.json" --tasks two_car --out "$work/x"
expect 2 "'oracle' is not a generator" -- "$ds" bench --generators uniform,oracle --out "$work/x"
expect 2 "--seeds 0: expected 1 .. 1000" -- "$ds" bench --seeds 0 --out "$work/x"
expect 2 "--samples 0: expected at least 1" -- "$ds" bench --samples 0 --out "$work/x"
expect 2 "'dm' is named twice" -- "$ds" bench --generators dm,dm --out "$work/x"
# "protocol" on two_car is Ipopt with the task's exact Hessian, "ipopt" Ipopt at its defaults:
# two settings that would share one label.
expect 2 '"protocol" is ipopt with the task.s options \(hessian_approximation=exact\) and "ipopt"' \
  -- "$ds" bench --tasks two_car --solvers protocol,ipopt --generators uniform --samples 1 --seeds 1 \
  --no-oracle --no-progress --out "$work/x"
expect 3 "nosuchtask" -- "$ds" bench --tasks nosuchtask --out "$work/x"
expect 2 "no plugin of the sweep has an option 'bogus'" -- "$ds" bench --tasks two_car --solver-opt bogus=1 --out "$work/x"
echo "not json" > "$work/b/cells/two_car/ipopt/uniform/seed-1/records.jsonl"
expect 2 "records.jsonl line 1 is not valid JSON" -- "$ds" "${small[@]}" --samples 4 --jobs 2 --seeds 3 --out "$work/b"
fi

if want robust; then
# The workers' solves that --in-process must reproduce (section 1b), in a directory of its own.
"$ds" "${small[@]}" --samples 4 --jobs 2 --seeds 2 --no-oracle --out "$work/w" 2> "$work/w.log" ||
  { cat "$work/w.log"; bad "bench (workers) failed"; }
# 1b. Baseline solver settings, the two speedups, the oracle as a bound, --in-process.
cat > "$work/base.json" <<'J'
{"tasks": ["two_car"], "generators": ["uniform", "dm"], "samples": 4, "seeds": 2,
 "solver_options": {"ipopt": {"hessian_approximation": "exact"}},
 "baseline_solvers": {"lbfgs": {"solver": "ipopt"}}}
J
"$ds" bench --sweep "$work/base.json" --jobs 2 --no-progress --out "$work/bs" 2> "$work/bs.log" ||
  { cat "$work/bs.log"; bad "baseline sweep failed"; }
grep -q "8 cells run" "$work/bs.log" && ok "baseline setting: uniform only (2 x 3 + 2 cells)" ||
  { bad "baseline cell count"; cat "$work/bs.log"; }
"$py" - "$work/bs" <<'PY' && ok "both speedups recomputed from the per-seed values; oracle reference without the baseline" || bad "baseline report"
import json, os, statistics, sys
d = sys.argv[1]
assert not os.path.exists(d + "/cells/two_car/lbfgs/dm"), "a baseline setting ran another generator"
rep = json.load(open(d + "/report.json"))
rows = {(r["solver"], r["method"]): r for r in rep["rows"]}
assert rows[("lbfgs", "uniform")]["baseline_setting"] and not rows[("ipopt", "uniform")]["baseline_setting"]
uni = [rows[(s, "uniform")] for s in ("ipopt", "lbfgs")]
best = min(uni, key=lambda r: statistics.mean(r["per_seed"]["time_q25_s"]))
for key, r in rows.items():
    q = r["per_seed"]["time_q25_s"]
    same = [u / m for u, m in zip(rows[("ipopt" if key[0] == "ipopt" else "lbfgs", "uniform")]["per_seed"]["time_q25_s"], q)]
    vs_best = [u / m for u, m in zip(best["per_seed"]["time_q25_s"], q)]
    assert r["best_uniform_solver"] == best["solver"], (key, r["best_uniform_solver"])
    assert abs(r["speedup_vs_best_uniform"] - statistics.mean(vs_best)) < 1e-9 * statistics.mean(vs_best), key
    assert abs(r["speedup_q25_mean"] - statistics.mean(same)) < 1e-9 * statistics.mean(same), key
    assert abs(r["time_q25_mean_s"] - statistics.mean(q)) < 1e-12, key
    assert r["is_bound"] == (key[1] == "oracle"), key
ref = sum(1 for _ in open(d + "/oracle/two_car.reference.jsonl"))
ipopt_ok = sum(json.loads(l)["success"] for s in (1, 2)
               for l in open(f"{d}/cells/two_car/ipopt/uniform/seed-{s}/records.jsonl"))
assert ref == ipopt_ok, (ref, ipopt_ok)
PY
for h in "## Headline" "oracle (bound)" "speedup vs best uniform" "lbfgs \\*baseline\\*" "Estimator"; do
  grep -q "$h" "$work/bs/report.md" && ok "report has '$h'" || bad "report lacks '$h'"
done
sed -n '/## Headline/,/## Table 1/p' "$work/bs/report.md" | grep -c "| oracle" > /dev/null && bad "the oracle is in the headline"
# A changed plugin binary changes every cell key of its task: the cells run again.
mkdir -p "$work/plug" && cp "$build/plugins/libtwo_car.so" "$work/plug/"
"$ds" bench --sweep "$work/base.json" --tasks "$work/plug/libtwo_car.so" --no-oracle --jobs 2 --no-progress --out "$work/bp" 2> /dev/null
"$ds" bench --sweep "$work/base.json" --tasks "$work/plug/libtwo_car.so" --no-oracle --jobs 2 --no-progress --out "$work/bp" 2> "$work/bp.log"
grep -q "0 cells run, 6 resumed" "$work/bp.log" && ok "same binary: resumed" || { bad "same binary"; cat "$work/bp.log"; }
printf 'x' >> "$work/plug/libtwo_car.so"
"$ds" bench --sweep "$work/base.json" --tasks "$work/plug/libtwo_car.so" --no-oracle --jobs 2 --no-progress --out "$work/bp" 2> "$work/bp.log"
grep -q "6 cells run, 0 resumed" "$work/bp.log" && ok "changed task binary: every cell reruns" || { bad "changed binary resumed"; cat "$work/bp.log"; }
# --in-process: no worker processes, the same solves.
"$ds" "${small[@]}" --samples 4 --seeds 2 --no-oracle --in-process --out "$work/ip" 2> "$work/ip.log" ||
  { cat "$work/ip.log"; bad "bench --in-process"; }
grep -q "in process (no worker processes)" "$work/ip.log" && ok "bench --in-process says so" || bad "in-process banner"
"$py" - "$work/w" "$work/ip" <<'PY' && ok "--in-process gives the same solves" || bad "--in-process differs"
import glob, json, sys
def cells(d):
    return {f[len(d):]: sorted((r["index"], r["status"], r["x"]) for r in map(json.loads, open(f)))
            for f in glob.glob(d + "/cells/*/*/[ud]*/seed-*/records.jsonl")}
a, b = cells(sys.argv[1]), cells(sys.argv[2])
assert a.keys() == b.keys() and len(a) == 4, (a.keys(), b.keys())
assert all(a[k] == b[k] for k in a)
PY

# 3. kill -9 at random moments (many times), resume each time: after every kill each file is
# readable (summary.json parses and carries its key, records.jsonl lines parse), the count of
# done cells never goes back, and the final sweep has every cell once with every index once.
# Odd kills land at a random moment of the first seconds (start-up, the first cell); even kills
# a random moment after the run has completed a cell, so the loop progresses at any speed.
slow=${DS_TEST_SLOWDOWN:-1}
done_cells() { find "$work/k/cells" -name summary.json 2> /dev/null | wc -l; }
cell_done_since() { [ "$(done_cells)" -gt "$1" ]; }
all_cells_done() { [ "$before" -ge 6 ]; }  # all 6 cells done: nothing left to interrupt
pause_before_kill() {  # ROUND PID
  local t
  if [ $(($1 % 2)) = 1 ]; then
    t=$(((RANDOM % 30 + 1) * slow))  # tenths of a second
  else
    wait_for "$2" $((120 * slow)) cell_done_since "$before"
    t=$(((RANDOM % 5) * slow))
  fi
  sleep "$((t / 10)).$((t % 10))"
}
count_done_cells() {  # fails when a file is unreadable
  "$py" - "$work/k" <<'PY'
import glob, json, sys
done = 0
for f in glob.glob(sys.argv[1] + "/cells/*/*/*/seed-*/summary.json"):
    s = json.load(open(f))
    assert s["cell_key"], f
    recs = [json.loads(l) for l in open(f.replace("summary.json", "records.jsonl"))]
    assert len(recs) == s["samples"], f
    done += 1
for f in glob.glob(sys.argv[1] + "/cells/*/*/*/seed-*/records.jsonl.part"):
    lines = open(f).read().split("\n")
    for l in lines[:-1]:
        json.loads(l)  # a torn last line is allowed (the cell is redone)
print(done)
PY
}
kill_resume_loop 10 all_cells_done pause_before_kill count_done_cells output "done cells" -- \
  "$ds" "${small[@]}" --seeds 2 --samples 4 --jobs 1 --out "$work/k"
echo "bench: killed $kills times; done cells before->after each kill:$counts"
[ "$kills" -ge 5 ] && [ "$before" -ge 3 ] || bad "too few kills landed ($kills) or too little progress ($before cells)"
"$ds" "${small[@]}" --seeds 2 --samples 4 --jobs 1 --out "$work/k" 2> "$work/k.log" || { bad "resume after kill -9"; cat "$work/k.log"; }
"$py" - "$work/k" <<'PY' && ok "after $kills kill -9: every cell complete once" || bad "records after kill -9"
import glob, json, sys
cells = glob.glob(sys.argv[1] + "/cells/*/*/*/seed-*/records.jsonl")
assert len(cells) == 6, cells
for f in cells:
    idx = [json.loads(l)["index"] for l in open(f)]
    want = 4 if "/oracle/" not in f else len(idx)
    assert sorted(idx) == list(range(want)), (f, idx)
assert not glob.glob(sys.argv[1] + "/cells/*/*/*/seed-*/*.part"), "a .part file left over"
PY
"$ds" "${small[@]}" --seeds 2 --samples 4 --jobs 1 --out "$work/k" 2> "$work/k2.log"
grep -q "0 cells run, 6 resumed" "$work/k2.log" && ok "the resumed sweep is complete: nothing redone" ||
  { bad "rerun after kills"; cat "$work/k2.log"; }

fi
exit $fail

#!/usr/bin/env bash
# dsrun end to end: a small real run with JSON checks, list/info, and every bad input giving one
# clear message and the documented non-zero exit code.
set -uo pipefail
build=$1 py=$2
dsrun=$build/dsrun
tp=$build/tests/plugins
work=$(mktemp -d /tmp/ds_cli_XXXXXX)
trap 'rm -rf "$work"' EXIT
source "$(dirname "$0")/lib.sh"

# A real run on two_car with ipopt: JSON keys the issue names.
if "$dsrun" --task "$build/plugins/libtwo_car.so" --generator uniform --solver ipopt --samples 4 \
     --conditions 2 --seed 1 --jobs 2 --no-progress --out "$work/run" --json "$work/s.json" > "$work/run.out"; then
  "$py" - "$work/s.json" "$work/run/records.jsonl" <<'PY' && ok "two_car run JSON" || bad "two_car run JSON"
import json, sys
s = json.load(open(sys.argv[1]))
for k in ["task", "generator", "solver", "samples", "seed", "feasible_optimal_ratio", "time_s",
          "best_objective", "vendi_samples", "vendi_solutions", "violation_raw",
          "feasible_ratio_raw", "provenance"]:
    assert k in s, k
for k in ["mean", "std", "q25", "median"]:
    assert k in s["time_s"] and k in s["violation_raw"], k
assert s["task"] == "two_car" and s["solver"] == "ipopt" and s["generator"] == "uniform"
assert s["samples"] == 4 and s["seed"] == 1 and 0 <= s["feasible_optimal_ratio"] <= 1
p = s["provenance"]
for k in ["seed", "git_revision", "machine", "plugins", "solver_options", "command"]:
    assert k in p, k
recs = [json.loads(l) for l in open(sys.argv[2])]
assert len(recs) == 4 and sorted(r["index"] for r in recs) == [0, 1, 2, 3]
assert all(len(r["x"]) == 81 for r in recs)
PY
else
  bad "two_car run failed"; cat "$work/run.out"
fi

# A solver named with --solver runs at its plugin's defaults: dsrun says which protocol options
# that drops, and says nothing when --solver is left out.
"$dsrun" --task "$build/plugins/libtwo_car.so" --solver ipopt --raw-only --samples 2 --conditions 1 \
  --no-progress > /dev/null 2> "$work/note.err" \
  && grep -q "protocol solver options (hessian_approximation=exact, for its protocol solver ipopt) are not applied" "$work/note.err" \
  && "$dsrun" --task "$build/plugins/libtwo_car.so" --raw-only --samples 2 --conditions 1 \
    --no-progress > /dev/null 2> "$work/nonote.err" && ! grep -q "protocol solver options" "$work/nonote.err" \
  && ok "--solver named: the dropped protocol options are noted, and only then" \
  || { bad "the note on dropped protocol options"; cat "$work/note.err" "$work/nonote.err"; }

# Without a time limit (two_car sets none) dsrun says so, and the progress line appears before
# the first solve ends (it is the first line after the header); with --time-limit, no note.
"$dsrun" --task "$build/plugins/libtwo_car.so" --samples 2 --conditions 1 --jobs 1 > /dev/null 2> "$work/tl.err" \
  && grep -q "no per-solve time limit (task 'two_car' sets none" "$work/tl.err" \
  && grep -A1 "no per-solve time limit" "$work/tl.err" | tail -1 | grep -q "solving .* 0% 0/2" \
  && "$dsrun" --task "$build/plugins/libtwo_car.so" --samples 2 --conditions 1 --jobs 1 --time-limit 30 \
    > /dev/null 2> "$work/tl2.err" && ! grep -q "time limit" "$work/tl2.err" \
  && ok "no time limit: noted, and the progress line comes first; --time-limit: no note" \
  || { bad "the time-limit note or the first progress line"; cat "$work/tl.err" "$work/tl2.err"; }

# Same seed, different worker counts: both runs succeed and write the same 9 records (every
# index once, the same guesses, outcomes and solutions).
"$dsrun" --task "$tp/libtoy.so" --solver "$tp/libsolver_toy.so" --samples 9 --jobs 1 -q --out "$work/j1" \
  || bad "toy run with --jobs 1 exited $?"
"$dsrun" --task "$tp/libtoy.so" --solver "$tp/libsolver_toy.so" --samples 9 --jobs 2 -q --out "$work/j2" \
  || bad "toy run with --jobs 2 exited $?"
"$py" - "$work/j1/records.jsonl" "$work/j2/records.jsonl" <<'PY' && ok "jobs 1 == jobs 2" || bad "jobs 1 != jobs 2"
import json, sys
a, b = (sorted((json.loads(l) for l in open(f)), key=lambda r: r["index"]) for f in sys.argv[1:3])
for recs in (a, b):
    assert [r["index"] for r in recs] == list(range(9)), [r["index"] for r in recs]
    assert all(len(r["x"]) == 2 and len(r["x0"]) == 2 for r in recs), recs[0]
assert any(r["success"] for r in a), [r["status"] for r in a]
key = lambda r: (r["condition"], r["y"], r["x0"], r["x"], r["status"], r["success"], r["objective"], r["iterations"])
assert [key(r) for r in a] == [key(r) for r in b], [(key(r), key(s)) for r, s in zip(a, b) if key(r) != key(s)]
PY

# --raw-only: the raw samples are verified, nothing is solved (Table 3); sampling time reported.
"$dsrun" --task "$build/plugins/libtwo_car.so" --generator uniform --raw-only --samples 6 --conditions 2 \
  -q --out "$work/raw" --json "$work/raw.json" \
  && "$py" - "$work/raw.json" "$work/raw/records.jsonl" <<'PY' && ok "raw-only run" || bad "raw-only run"
import json, sys
s = json.load(open(sys.argv[1]))
assert s["raw_only"] is True and s["successes"] == 0 and s["status_counts"] == {"not_solved": 6}, s
assert s["violation_raw"]["count"] == 6 and s["violation_raw"]["mean"] > 0 and s["sampling_time_s"] >= 0
recs = [json.loads(l) for l in open(sys.argv[2])]
assert all(r["status"] == "not_solved" and r["iterations"] == 0 for r in recs), recs[0]
PY
# The task's protocol solver and time limit stand in for missing flags (cr3bp: slsqp, 60 s).
"$dsrun" info --task cr3bp > "$work/info" && grep -q "solver slsqp, time limit 60 s" "$work/info" \
  && "$dsrun" --task cr3bp --raw-only --samples 1 -q --json "$work/cr.json" \
  && "$py" -c "import json,sys; s=json.load(open(sys.argv[1])); assert s['solver'] == 'slsqp' and s['provenance']['time_limit_s'] == 60, (s['solver'], s['provenance'].get('time_limit_s'))" "$work/cr.json" \
  && "$dsrun" --task cr3bp --solver ipopt --time-limit 5 --raw-only --samples 1 -q --json "$work/cr.json" \
  && "$py" -c "import json,sys; s=json.load(open(sys.argv[1])); assert s['solver'] == 'ipopt' and s['provenance']['time_limit_s'] == 5" "$work/cr.json" \
  && ok "protocol solver and time limit, flags take precedence" || bad "protocol solver defaults"
# The protocol solver's options come with it (two_car: Ipopt with the exact Hessian); a named
# --solver starts from its plugin's defaults, and --solver-opt overrides the protocol's.
hess() { "$py" -c "import json,sys; print(json.load(open(sys.argv[1]))['provenance']['solver_options']['hessian_approximation'])" "$1"; }
"$dsrun" info --task two_car > "$work/info" && grep -q "solver ipopt hessian_approximation=exact" "$work/info" \
  && "$dsrun" --task two_car --raw-only --samples 1 --conditions 1 -q --json "$work/h.json" && [ "$(hess "$work/h.json")" = exact ] \
  && "$dsrun" --task two_car --solver ipopt --raw-only --samples 1 --conditions 1 -q --json "$work/h.json" \
  && [ "$(hess "$work/h.json")" = limited-memory ] \
  && "$dsrun" --task two_car --solver-opt hessian_approximation=limited-memory --raw-only --samples 1 --conditions 1 -q \
       --json "$work/h.json" && [ "$(hess "$work/h.json")" = limited-memory ] \
  && ok "protocol solver options, a named solver at its defaults" || bad "protocol solver options"

"$dsrun" list > "$work/list" && grep -q two_car "$work/list" && grep -q ipopt "$work/list" && grep -q slsqp "$work/list" \
  && grep -q uniform "$work/list" && ok "list" || bad "list"
"$dsrun" info --task two_car > "$work/info" && grep -q "variables n = 81" "$work/info" && grep -q substeps "$work/info" \
  && ok "info --task" || bad "info --task"
"$dsrun" info --solver ipopt > "$work/info" && grep -q "tol" "$work/info" && ok "info --solver" || bad "info --solver"
"$dsrun" --task "$tp/libtoy.so" --solver "$tp/libsolver_toy.so" --samples 3 -q --records-format csv --out "$work/csv" \
  && [ "$(wc -l < "$work/csv/records.csv")" -eq 4 ] && ok "csv records" || bad "csv records"

# Trajectories and the SVG figure.
if "$dsrun" --task two_car --solver slsqp --samples 6 --conditions 1 -q --out "$work/traj" --save-trajectories \
   && "$dsrun" plot --trajectories "$work/traj/trajectories.jsonl" --svg "$work/fig.svg" -q \
   && grep -q "<svg" "$work/fig.svg" && grep -q "obstacle 1" "$work/fig.svg"; then
  ok "save-trajectories + plot"
else
  bad "save-trajectories + plot"
fi

T="$tp/libtoy.so"; S="$tp/libsolver_toy.so"
expect 2 "samples -5: expected at least 1" -- "$dsrun" --task "$T" --solver "$S" --samples -5
expect 2 "condition entry 0 of task 'toy' is not finite" -- "$dsrun" --task "$T" --solver "$S" --condition nan
expect 2 "has 2 values, expected 1" -- "$dsrun" --task "$T" --solver "$S" --condition 1,2
expect 2 "'abc' is not a number" -- "$dsrun" --task "$T" --solver "$S" --condition abc
expect 2 "expected a value in \[-1, 2\]" -- "$dsrun" --task "$T" --solver "$S" --condition 7
expect 3 "no task plugin named 'nosuch'" -- "$dsrun" --task nosuch
expect 3 "no solver plugin named 'nosuch'" -- "$dsrun" --task "$T" --solver nosuch
expect 3 "is a solver plugin .* but a task plugin was expected" -- "$dsrun" --task "$S"
expect 3 "ABI version" -- "$dsrun" --task "$tp/libbad_abi.so"
expect 3 "no entry symbol" -- "$dsrun" --task "$tp/libno_entry.so"
expect 3 "not a loadable shared library" -- "$dsrun" --task "$tp/libnot_a_library.so"
expect 3 "plugin file not found" -- "$dsrun" --task ./nope/libx.so
expect 2 "unknown option 'bogus'" -- "$dsrun" --task "$T" --solver "$S" --solver-opt bogus=1
expect 2 "option 'max_iter': invalid value 'x'" -- "$dsrun" --task "$T" --solver "$S" --solver-opt max_iter=x
expect 2 "expected NAME=VALUE" -- "$dsrun" --task "$T" --solver "$S" --task-opt fault
expect 2 "jsonl or csv" -- "$dsrun" --task "$T" --solver "$S" --records-format xml
expect 2 "task is required" -- "$dsrun"
expect 2 "needs --task, --solver or --generator" -- "$dsrun" info
expect 2 "Could not convert: --samples = abc" -- "$dsrun" --task "$T" --samples abc

expect 2 "save-trajectories needs --out" -- "$dsrun" --task "$T" --solver "$S" --save-trajectories
# A mixture's provenance hashes each component's plugin file (it hashed "a.so,b.so" as one file).
"$dsrun" --task "$build/plugins/libtwo_car.so" --generator uniform:0.5,perturbed:0.5 \
  --generator-opt "perturbed.reference=$work/run/records.jsonl" --raw-only --samples 4 --conditions 2 -q \
  --json "$work/mix.json" > /dev/null 2> "$work/mix.err" &&
  "$py" - "$work/mix.json" <<'PY' && ok "mixture provenance: a path and a SHA-256 per component" || { bad "mixture provenance"; cat "$work/mix.err"; }
import json, re, sys
g = json.load(open(sys.argv[1]))["provenance"]["plugins"]["generator"]
paths, hashes = g["path"].split(","), g["sha256"].split(",")
assert len(paths) == 2 and len(hashes) == 2, g
assert all(re.fullmatch("[0-9a-f]{64}", h) for h in hashes) and hashes[0] != hashes[1], g
PY
expect 2 "cannot read the file" -- "$dsrun" plot --trajectories "$work/none.jsonl" --svg "$work/x.svg"
echo "not json" > "$work/bad.jsonl"
expect 2 "line 1 is not valid JSON" -- "$dsrun" plot --trajectories "$work/bad.jsonl" --svg "$work/x.svg"

exit $fail

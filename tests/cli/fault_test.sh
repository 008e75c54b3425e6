#!/usr/bin/env bash
# Faulty plugins through dsrun run, collect and bench. Tasks that throw, return NaN or Inf,
# segfault or hang on the conditions y0 >= 1 (tests/plugins/toy_task.cpp), and a solver that returns
# garbage there: every affected solve is recorded with its cause, the run carries on and exits 0,
# the summary lists the failures, and every other solve gives exactly the clean plugin's result (so
# the count of good results is unchanged). Broken plugins (other ABI, wrong kind, no entry symbol,
# not a library, throwing constructor, world-writable, another owner) are refused at load by every
# command with a message naming the file and exit 3.
# Arguments: BUILD_DIR PYTHON (with h5py).
set -uo pipefail
build=$(cd "$1" && pwd) py=$2
work=$(mktemp -d /tmp/ds_fault_XXXXXX)
trap 'rm -rf "$work"' EXIT
. "$(dirname "$0")/lib.sh"
ds=$build/dsrun tp=$build/tests/plugins
injected=0 survived=0
# Ends a check of one faulty run. The checker prints "INJECTED SURVIVED": INJECTED counts the
# solves of the clean reference run on the faulty conditions (y0 >= 1: every one of them meets
# the fault), SURVIVED the solves of the faulty run recorded there with the expected status and
# cause. They are counted from different files, so a lost or misrecorded fault makes them differ.
tally() {
  local out i s
  out=$("$@") || { echo "$out"; return 1; }
  read -r i s <<< "$out"
  injected=$((injected + i)) survived=$((survived + s))
  [ "$i" -eq "$s" ] || { echo "injected $i, recorded with the expected status and cause $s"; return 1; }
}

# ---- dsrun run ----
run_base=(--generator uniform --samples 48 --conditions 16 --seed 5 --jobs 2 --no-progress)
run=("${run_base[@]}" --hard-timeout 1)
"$ds" --task "$tp/libtoy.so" --solver "$tp/libsolver_toy.so" "${run[@]}" -q --out "$work/ref" ||
  bad "clean run"
check_run() {  # DIR EXPECTED_STATUS CAUSE_PATTERN (against $ref, default the toy solver's run)
  "$py" - "${ref:-$work/ref}" "$@" <<'PY'
import json, re, sys
ref_dir, d, want, pattern = sys.argv[1:5]
load = lambda p: [json.loads(l) for l in open(p + "/records.jsonl")]
ref, got = load(ref_dir), load(d)
assert len(got) == len(ref) == 48, (len(got), len(ref))
ref = {r["index"]: r for r in ref}
injected = sum(1 for c in ref.values() if c["y"][0] >= 1)
recorded = good = 0
for r in got:
    c = ref[r["index"]]
    assert r["y"] == c["y"] and r["x0"] == c["x0"], r["index"]
    if r["y"][0] >= 1:
        recorded += (r["status"] == want and not r["success"] and
                     re.search(pattern, r["error"] + " " + r["solver_message"]) is not None)
    else:
        for k in ("status", "success", "x", "objective", "iterations"):
            assert r[k] == c[k], (r["index"], k, r[k], c[k])
        good += r["success"]
s = json.load(open(d + "/summary.json"))
ref_good = sum(c["success"] for c in ref.values() if c["y"][0] < 1)
assert s["successes"] == good == ref_good, (s["successes"], good, ref_good)
assert sum(f["count"] for f in s["failures"] if f["status"] == want) == recorded, s["failures"]
assert 0 < injected < 48, injected
print(injected, recorded)
PY
}
declare -A want=([throw]=error [nan]=numerical_error [inf]=numerical_error [segv]=crashed
                 [hang]=timed_out)
declare -A cause=([throw]="faulty_throw: evaluation failed on purpose" [nan]="NaN or Inf"
                  [inf]="NaN or Inf" [segv]="worker process killed by signal" [hang]="hard cut-off")
for f in throw nan inf segv hang; do
  if "$ds" --task "$tp/libfaulty_$f.so" --solver "$tp/libsolver_toy.so" "${run[@]}" \
       -q --out "$work/run-$f" > "$work/run-$f.log" 2>&1; then
    tally check_run "$work/run-$f" "${want[$f]}" "${cause[$f]}" &&
      ok "run, task $f: faulty solves recorded as ${want[$f]}, every other solve as clean" ||
      bad "run, task $f"
  else
    bad "run with faulty task $f exited non-zero"; cat "$work/run-$f.log"
  fi
done
"$ds" --task "$tp/libfaulty_segv.so" --solver "$tp/libsolver_toy.so" "${run[@]}" \
  --out "$work/run-print" 2>&1 | grep -cE "failures +[0-9]+ of 48 solves, by cause" > /dev/null &&
  ok "run prints the failures by cause" || bad "run failure summary"
"$ds" --task "$tp/libtoy.so" --solver "$tp/libsolver_garbage.so" "${run[@]}" -q --out "$work/run-garbage" ||
  bad "run with the garbage solver"
tally check_run "$work/run-garbage" error "invalid status \(42\)|point of size 0" &&
  ok "run, garbage solver: invalid statuses and empty points recorded as errors" ||
  bad "run, garbage solver"
grep -q "invalid status (42)" "$work/run-garbage/records.jsonl" &&
  grep -q "point of size 0" "$work/run-garbage/records.jsonl" && ok "both kinds of garbage seen" ||
  bad "garbage kinds"

# The real solvers, whose callbacks meet the faults too, and so does Ipopt's sparsity probe: it
# evaluates the task at the protocol's test conditions, some of which throw or crash; it tries
# each in a throw-away child first and skips those (core/include/diffusolve/isolate.hpp). Not
# Ipopt with hang: a hanging probe condition is skipped only after 10 s, past the 1 s cut-off.
declare -A real=([ipopt]="throw nan segv" [slsqp]="throw nan segv")
# A 10 s cut-off (none of these faults hangs): the sparsity probe's trials in child processes
# must not push a good solve past it at sanitizer speed.
run_real=("${run_base[@]}" --hard-timeout 10)
for s in ipopt slsqp; do
  "$ds" --task "$tp/libtoy.so" --solver $s "${run_real[@]}" -q --out "$work/ref-$s" || bad "clean $s run"
  for f in ${real[$s]}; do
    "$ds" --task "$tp/libfaulty_$f.so" --solver $s "${run_real[@]}" -q --out "$work/run-$s-$f" ||
      bad "$s run with faulty task $f exited non-zero"
    ref=$work/ref-$s tally check_run "$work/run-$s-$f" "${want[$f]}" "${cause[$f]}" &&
      ok "run, $s, task $f: faulty solves recorded as ${want[$f]}, every other solve as clean" ||
      bad "run, $s, task $f"
  done
done

# ---- dsrun collect ----
col=(--generator uniform --conditions 8 --guesses 4 --seed 2 --hard-timeout 1 --jobs 2
     --no-progress)
"$ds" collect --task "$tp/libtoy.so" --solver "$tp/libsolver_toy.so" "${col[@]}" -q --out "$work/ref.h5" ||
  bad "clean collect"
check_collect() {  # FILE EXPECTED_STATUS
  "$py" - "$work/ref.h5" "$@" <<'PY'
import sys, h5py, numpy as np
ref, got = h5py.File(sys.argv[1]), h5py.File(sys.argv[2])
want = sys.argv[3]
names = ref.attrs["status_names"].decode().split(",") if isinstance(ref.attrs["status_names"], bytes) else ref.attrs["status_names"].split(",")
a, b = ref["attempts"], got["attempts"]
assert list(a["job"][:]) == list(b["job"][:]) and len(a["job"]) == 32
y0 = ref["conditions"][:, 0][a["condition"][:]]
bad = y0 >= 1
assert 0 < bad.sum() < 32
recorded = sum(names[s] == want and not v
               for s, v in zip(b["status"][:][bad], b["verified"][:][bad]))
for k in ("status", "verified", "iterations", "objective"):
    assert np.array_equal(a[k][:][~bad], b[k][:][~bad]), k
assert np.array_equal(a["x"][:][~bad], b["x"][:][~bad])
print(int(bad.sum()), int(recorded))
PY
}
for f in throw nan segv hang; do
  if "$ds" collect --task "$tp/libfaulty_$f.so" --solver "$tp/libsolver_toy.so" "${col[@]}" \
       --out "$work/col-$f.h5" > "$work/col-$f.log" 2>&1; then
    grep -q "failed: [0-9]* ${want[$f]}" "$work/col-$f.log" || { bad "collect $f: no failure line"; cat "$work/col-$f.log"; }
    tally check_collect "$work/col-$f.h5" "${want[$f]}" &&
      ok "collect, task $f: faulty attempts recorded as ${want[$f]}, the rest as clean" ||
      bad "collect, task $f"
  else
    bad "collect with faulty task $f exited non-zero"; cat "$work/col-$f.log"
  fi
done
"$ds" collect --task "$tp/libtoy.so" --solver "$tp/libsolver_garbage.so" "${col[@]}" -q \
  --out "$work/col-garbage.h5" || bad "collect with the garbage solver"
tally check_collect "$work/col-garbage.h5" error && ok "collect, garbage solver: recorded as errors" ||
  bad "collect, garbage solver"

# ---- dsrun bench ----
export DIFFUSOLVE_PLUGIN_PATH=$tp
bench=(bench --solvers toy --generators uniform --samples 12 --seeds 2 --no-oracle --hard-timeout 1
       --jobs 2 --no-progress)
if "$ds" "${bench[@]}" --tasks toy,faulty_throw,faulty_nan,faulty_segv,faulty_hang \
     --out "$work/bench" > "$work/bench.log" 2>&1 &&
   "$ds" "${bench[@]}" --tasks toy --solvers garbage --out "$work/bench-g" > "$work/bench-g.log" 2>&1; then
  ok "bench with faulty tasks and solver completes"
else
  bad "bench with faulty plugins"; cat "$work/bench.log" "$work/bench-g.log"
fi
grep -q "failed: crashed" "$work/bench.log" && grep -q "failed: timed_out" "$work/bench.log" &&
  ok "bench names the failures per cell" || bad "bench failure lines"
grep -q "## Failures" "$work/bench/report.md" && grep -q "| faulty_segv | toy | uniform | 1 | crashed |" "$work/bench/report.md" &&
  ok "bench report lists the failures by cause" || bad "bench report failures"
check_bench() {  # CELLDIR REFCELL EXPECTED_STATUS
  "$py" - "$@" <<'PY'
import json, sys
load = lambda p: {r["index"]: r for r in map(json.loads, open(p + "/records.jsonl"))}
got, ref, want = load(sys.argv[1]), load(sys.argv[2]), sys.argv[3]
assert got.keys() == ref.keys() and len(got) == 12
injected = sum(1 for r in ref.values() if r["y"][0] >= 1)
recorded = 0
for i, r in got.items():
    if r["y"][0] >= 1:
        recorded += bool(r["status"] == want and not r["success"] and r["error"])
    else:
        assert (r["status"], r["x"], r["success"]) == (ref[i]["status"], ref[i]["x"], ref[i]["success"]), i
assert 0 < injected < 12, injected
print(injected, recorded)
PY
}
for seed in 1 2; do
  refc=$work/bench/cells/toy/toy/uniform/seed-$seed
  for f in throw nan segv hang; do
    tally check_bench "$work/bench/cells/faulty_$f/toy/uniform/seed-$seed" "$refc" "${want[$f]}" ||
      bad "bench cell faulty_$f seed $seed"
  done
  tally check_bench "$work/bench-g/cells/toy/garbage/uniform/seed-$seed" "$refc" error ||
    bad "bench cell garbage seed $seed"
done
[ $fail -eq 0 ] && ok "bench: faulty cells equal the clean cells outside the faulty conditions"
unset DIFFUSOLVE_PLUGIN_PATH

# ---- refused at load, by every command ----
cp "$tp/libtoy.so" "$work/libworld.so" && chmod 0777 "$work/libworld.so"
cp "$tp/libtoy.so" "$work/libnobody.so" && chown 65534:65534 "$work/libnobody.so" 2> /dev/null
refusals=0
refuse() {  # PATTERN PLUGIN AS(task|solver)
  local pattern=$1 p=$2 as=$3 t="$tp/libtoy.so" s="$tp/libsolver_toy.so"
  [ "$as" = task ] && t=$p || s=$p
  expect 3 "$pattern" -- "$ds" --task "$t" --solver "$s" --samples 2 -q
  expect 3 "$pattern" -- "$ds" collect --task "$t" --solver "$s" --conditions 1 --guesses 1 -q --out "$work/never.h5"
  expect 3 "$pattern" -- "$ds" bench --tasks "$t" --solvers "$s" --generators uniform --samples 1 --seeds 1 --no-oracle --no-progress --out "$work/never"
  refusals=$((refusals + 3))
}
# tests/plugins/bad_abi.cpp declares DS_PLUGIN_ABI_VERSION + 41 (the header sits beside this script).
abi=$(sed -n 's/^#define DS_PLUGIN_ABI_VERSION \([0-9]*\)u$/\1/p' \
  "$(dirname "$0")/../../core/include/diffusolve/plugin.hpp")
refuse "libbad_abi.so was built for diffusolve plugin ABI version $((abi + 41)), but this diffusolve uses ABI version $abi;" "$tp/libbad_abi.so" task
refuse "libsolver_toy.so is a solver plugin \('toy'\), but a task plugin was expected" "$tp/libsolver_toy.so" task
refuse "libtoy.so is a task plugin \('toy'\), but a solver plugin was expected" "$tp/libtoy.so" solver
refuse "libno_entry.so has no entry symbol 'diffusolve_plugin'" "$tp/libno_entry.so" task
refuse "libnot_a_library.so \(not a loadable shared library" "$tp/libnot_a_library.so" task
refuse "libthrowing_ctor.so.*failed to create its task: .*tables.bin" "$tp/libthrowing_ctor.so" task
refuse "refusing plugin .*libworld.so: the file is world-writable" "$work/libworld.so" task
[ "$(id -u)" -eq 0 ] && refuse "refusing plugin .*libnobody.so: it is owned by user id 65534" "$work/libnobody.so" task
DIFFUSOLVE_ALLOW_UNSAFE_PLUGINS=1 "$ds" --task "$work/libworld.so" --solver "$tp/libsolver_toy.so" --samples 2 -q > /dev/null &&
  ok "DIFFUSOLVE_ALLOW_UNSAFE_PLUGINS=1 loads it" || bad "explicit allow"
[ -e "$work/never.h5" ] || [ -e "$work/never/report.md" ] && bad "a refused run wrote output"
# Never from the current directory: a plugin there is not found by name or bare file name.
mkdir -p "$work/cwd" && cp "$tp/libtoy.so" "$work/cwd/libcwdtoy.so"
# (in this shell, not a subshell: a failing expect must reach $fail)
pushd "$work/cwd" > /dev/null
expect 3 "never the current directory: give ./libcwdtoy.so" -- "$ds" --task libcwdtoy.so --samples 2 -q
expect 3 "no task plugin named 'cwdtoy'" -- "$ds" --task cwdtoy --samples 2 -q
popd > /dev/null
(cd "$work/cwd" && "$ds" --task ./libcwdtoy.so --solver "$tp/libsolver_toy.so" --samples 2 -q > /dev/null) &&
  ok "./libcwdtoy.so (explicit) loads" || bad "explicit ./ path"

echo "faults injected: $injected faulty solves over 5 faulty tasks and 1 garbage solver in run, collect and bench; survived (recorded with their cause, run completed): $survived; load-time refusals checked: $refusals"
[ $injected -gt 0 ] && [ $injected -eq $survived ] || bad "faults survived"
exit $fail

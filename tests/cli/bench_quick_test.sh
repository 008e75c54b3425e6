#!/usr/bin/env bash
# The quick sweep end to end: `dsrun bench --sweep quick` over all three tasks, every generator
# and the oracle; the report has a row and figures for each task, and its success rates are above
# floors. Arguments: BUILD_DIR PYTHON.
set -uo pipefail
build=$1 py=$2
work=$(mktemp -d /tmp/ds_benchq_XXXXXX)
trap 'rm -rf "$work"' EXIT
start=$(date +%s)
# The sanitizer suite runs one seed of the two (the same code; its Ipopt solves are 8x slower
# under ASan, see bench_test.sh).
seeds=()
if [ "${DS_TEST_SANITIZED:-0}" = 1 ]; then
  seeds=(--seeds 1)
  echo "sanitizer suite: the quick sweep with --seeds 1"
fi
"$build/dsrun" bench --sweep quick "${seeds[@]}" --no-progress --out "$work/q" 2> "$work/q.log" ||
  { cat "$work/q.log"; echo "FAIL: quick sweep"; exit 1; }
tail -2 "$work/q.log"
echo "quick sweep: $(( $(date +%s) - start )) s"
"$py" - "$work/q" "${DS_TEST_SANITIZED:-0}" <<'PY' || exit 1
import json, os, sys
d, sanitized = sys.argv[1], sys.argv[2] == "1"
rep = json.load(open(os.path.join(d, "report.json")))
assert rep["cells_missing"] == 0, rep["cells_missing"]
methods = {"uniform", "optimal-uniform", "cvae-lstm", "dm", "cdm", "oracle"}
for task in ("two_car", "quadrotor", "cr3bp"):
    got = {r["method"] for r in rep["rows"] if r["task"] == task}
    assert got == methods, (task, got)
    for r in rep["rows"]:
        if r["task"] == task and r["method"] != "oracle":
            assert r["samples"] > 0, r
    for f in ("raw-refined-%s.svg" % task, "diverse-%s.svg" % task):
        assert os.path.getsize(os.path.join(d, "figures", f)) > 1000, f
assert len(rep["figures"]) == 12, [f["file"] for f in rep["figures"]]
# Success above a floor (the counts of this sweep: 100% on two_car and quadrotor, whose solves
# have no cut-off, for every method; on cr3bp, SLSQP cut at 20 s, 15 of 20 guesses and 4 of 4
# oracle starts): every method of two_car and quadrotor at 75% or more, cr3bp's methods together
# at 40% or more, every oracle at 50% or more. A sweep that verifies nothing fails here.
def ratio(rows):
    n = sum(r["samples"] for r in rows)
    assert n > 0, rows
    return sum(r["successes"] for r in rows) / n
floors = []
for task in ("two_car", "quadrotor", "cr3bp"):
    rows = [r for r in rep["rows"] if r["task"] == task and r["method"] != "oracle"]
    groups = [(r["method"], [r], 0.75) for r in rows] if task != "cr3bp" else [("all methods", rows, 0.4)]
    oracle = [r for r in rep["rows"] if r["task"] == task and r["method"] == "oracle"]
    # Under the sanitizers cr3bp's solves run 8x slower against the same 20 s cut-off: with one
    # seed its uniform cells may verify no reference optimum, and the oracle then has nothing to
    # start from. Only there a skipped oracle row is accepted, and only for that reason.
    if sanitized and task == "cr3bp" and all(r["samples"] == 0 for r in oracle):
        assert all("no verified reference optimum" in (r.get("skipped") or "") for r in oracle), oracle
        floors.append("cr3bp oracle SKIPPED (sanitizer suite: %s)" % oracle[0]["skipped"])
        oracle = []
    if oracle:
        groups.append(("oracle", oracle, 0.5))
    for name, g, floor in groups:
        got = ratio(g)
        floors.append("%s %s %.0f%%" % (task, name, 100 * got))
        assert got >= floor, "%s %s: %.0f%% verified, below the floor %.0f%%" % (task, name, 100 * got, 100 * floor)
print("success:", ", ".join(floors))
print("ok: quick sweep report with all tasks, methods and 12 figures")
PY

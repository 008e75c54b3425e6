#!/usr/bin/env bash
# Installs this build into a temporary prefix, builds examples/out_of_tree_task against the
# installed CMake package, and solves it through the installed dsrun with both solvers.
set -euo pipefail
build=$1 src=$2 py=$3
work=$(mktemp -d /tmp/ds_oot_XXXXXX)
trap 'rm -rf "$work"' EXIT
cmake --install "$build" --prefix "$work/prefix" > "$work/install.log"
test -x "$work/prefix/bin/dsrun"
test -f "$work/prefix/plugins/libtwo_car.so"
test -f "$work/prefix/include/diffusolve/autodiff_task.hpp"
cmake -S "$src/examples/out_of_tree_task" -B "$work/example" -G Ninja \
  -DCMAKE_PREFIX_PATH="$work/prefix" -DCMAKE_BUILD_TYPE=Release > "$work/configure.log"
cmake --build "$work/example" -j 1 > "$work/build.log"
# The documented invocation works from the prefix: plugins/ beside the directory we run from.
cd "$work/prefix"
bin/dsrun list | grep -c two_car > /dev/null
for solver in ipopt slsqp; do
  bin/dsrun --task "$work/example/libpoint_mass.so" --solver "$solver" --samples 8 --seed 3 \
    --jobs 2 --no-progress --json "$work/$solver.json" > "$work/$solver.out"
  "$py" - "$work/$solver.json" "$solver" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
assert s["task"] == "point_mass" and s["solver"] == sys.argv[2], s
assert s["feasible_optimal_ratio"] > 0, s["status_counts"]
print(sys.argv[2], "ratio", s["feasible_optimal_ratio"], "best", s["best_objective"])
PY
done
# The collocation example with thousands of variables (issue 18), built the same way: its
# structure reaches dsrun, ipopt solves a small instance, slsqp refuses the default n = 5,000.
cmake -S "$src/examples/cartpole_collocation" -B "$work/cartpole" -G Ninja \
  -DCMAKE_PREFIX_PATH="$work/prefix" -DCMAKE_BUILD_TYPE=Release > "$work/cp-configure.log"
cmake --build "$work/cartpole" -j 1 > "$work/cp-build.log"
cp_plugin="$work/cartpole/libcartpole_collocation.so"
bin/dsrun info --task "$cp_plugin" > "$work/cp-info.txt"
grep -q "variables n = 5000" "$work/cp-info.txt"
bin/dsrun info --solver slsqp | grep -c "max_variables" > /dev/null
bin/dsrun --task "$cp_plugin" --task-opt intervals=40 --solver ipopt \
  --solver-opt hessian_approximation=exact --samples 4 --conditions 1 --seed 2 --jobs 2 \
  --no-progress -q --json "$work/cp.json"
"$py" - "$work/cp.json" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
assert s["task"] == "cartpole_collocation", s
assert sum(s["status_counts"].values()) == 4, s["status_counts"]
print("cartpole_collocation (N = 40) ipopt exact:", s["status_counts"], "ratio", s["feasible_optimal_ratio"])
PY
bin/dsrun --task "$cp_plugin" --solver slsqp --samples 1 --conditions 1 --no-progress -q \
  --out "$work/cp-slsqp" > /dev/null
grep -q "max_variables = 1000" "$work/cp-slsqp/records.jsonl"
bin/dsrun --task plugins/libtwo_car.so --samples 2 --conditions 1 --no-progress -q --json "$work/tc.json"
# Issue 19: a program runs an experiment through the installed experiment library's public
# headers; its files are those of `dsrun run --out` (the same record schema and summary keys).
test -f "$work/prefix/include/diffusolve/experiment/run.hpp"
# A program (unlike a plugin, loaded into dsrun) links the libraries itself: against a sanitizer
# build (scripts/sanitize.sh) it must be built with the same sanitizers.
# (grep -c, not -q, in pipes here: -q exits at the first match, the writer then dies of SIGPIPE
# and pipefail turns the match into a failure, at random; CI once built this program without
# the sanitizers so.)
san_flags=""
if ldd "$work/prefix/lib/libds_core.so" | grep -c libasan > /dev/null; then
  san_flags="-fsanitize=address,undefined"
fi
cmake -S "$src/examples/experiment_library" -B "$work/explib" -G Ninja \
  -DCMAKE_PREFIX_PATH="$work/prefix" -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_CXX_FLAGS="$san_flags" > "$work/el-configure.log"
cmake --build "$work/explib" -j 1 > "$work/el-build.log"
DIFFUSOLVE_PLUGIN_PATH="$work/prefix/plugins" "$work/explib/experiment_library" two_car 8 \
  "$work/el-run" | tee "$work/el.out"
grep -q "^two_car: [1-8] of 8 verified" "$work/el.out"
grep -q "^condition 0: [1-9][0-9]* distinct optima" "$work/el.out"
bin/dsrun --task two_car --samples 8 --no-progress -q --out "$work/el-dsrun"
"$py" - "$work/el-run" "$work/el-dsrun" <<'PY'
import json, sys
lib, cli = (json.load(open(d + "/summary.json")) for d in sys.argv[1:3])
assert set(lib) == set(cli), set(lib) ^ set(cli)
assert set(lib["provenance"]) == set(cli["provenance"]), set(lib["provenance"]) ^ set(cli["provenance"])
recs = [json.loads(l) for l in open(sys.argv[1] + "/records.jsonl")]
assert len(recs) == 8 and all(r["schema"] == 1 for r in recs), recs[0]
# Same guesses, solver and verification: the same outcomes, record by record.
cli_recs = [json.loads(l) for l in open(sys.argv[2] + "/records.jsonl")]
key = lambda r: r["index"]
assert [(r["success"], r["x0"]) for r in sorted(recs, key=key)] == \
       [(r["success"], r["x0"]) for r in sorted(cli_recs, key=key)]
print("experiment library: the same summary keys and records as dsrun run")
PY
echo "out-of-tree plugins (point_mass, cartpole_collocation) and the experiment-library program built against the installed package and run"

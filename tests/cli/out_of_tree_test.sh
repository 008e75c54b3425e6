#!/usr/bin/env bash
# Installs this build into a temporary prefix, builds a task plugin from the README's own CMake
# snippet (which sets no C++ standard) against the installed CMake package, and solves it
# through the installed dsrun with both solvers; then the other examples.
set -euo pipefail
build=$1 src=$2 py=$3
work=$(mktemp -d /tmp/ds_oot_XXXXXX)
trap 'rm -rf "$work"' EXIT
cmake --install "$build" --prefix "$work/prefix" > "$work/install.log"
test -x "$work/prefix/bin/dsrun"
test -f "$work/prefix/plugins/libtwo_car.so"
test -f "$work/prefix/include/diffusolve/autodiff_task.hpp"
# The snippet of README.md's "Write your own task" (docs/writing-tasks.md shows the same), nothing
# added but the two lines every CMakeLists.txt starts with, over the example's point_mass.cpp. It
# sets no standard: the package carries C++20 (the ABI guard compares __cplusplus), or dsrun
# refuses the plugin.
"$py" - "$src/README.md" "$src/docs/writing-tasks.md" > "$work/snippet.cmake" <<'PY'
import re, sys
section = open(sys.argv[1]).read().split("\n## Write your own task\n", 1)[1].split("\n## ", 1)[0]
blocks = re.findall(r"```cmake\n(.*?)```", section, re.S)
assert len(blocks) == 1, "README.md, Write your own task: %d cmake blocks, expected 1" % len(blocks)
docs = re.findall(r"```cmake\n(.*?)```", open(sys.argv[2]).read(), re.S)
assert docs and docs[0] == blocks[0], "docs/writing-tasks.md shows another snippet than README.md"
print(blocks[0], end="")
PY
grep -c "add_library(point_mass MODULE point_mass.cpp)" "$work/snippet.cmake" > /dev/null
if grep -iE "CXX_STANDARD|cxx_std|std=" "$work/snippet.cmake"; then
  echo "FAIL: the README snippet sets a standard; this test is of one that does not"; exit 1
fi
# examples/out_of_tree_task, which the README builds, is that snippet (and sets no standard).
while IFS= read -r line; do
  grep -qxF -- "$line" "$src/examples/out_of_tree_task/CMakeLists.txt" ||
    { echo "FAIL: examples/out_of_tree_task/CMakeLists.txt lacks the README line: $line"; exit 1; }
done < "$work/snippet.cmake"
if grep -iE "CXX_STANDARD|cxx_std|std=" "$src/examples/out_of_tree_task/CMakeLists.txt"; then
  echo "FAIL: examples/out_of_tree_task sets a standard"; exit 1
fi
mkdir "$work/readme"
{ echo "cmake_minimum_required(VERSION 3.25)"; echo "project(point_mass LANGUAGES CXX)"
  cat "$work/snippet.cmake"; } > "$work/readme/CMakeLists.txt"
cp "$src/examples/out_of_tree_task/point_mass.cpp" "$work/readme/"
cmake -S "$work/readme" -B "$work/example" -G Ninja -DCMAKE_PREFIX_PATH="$work/prefix" \
  -DCMAKE_BUILD_TYPE=Release > "$work/configure.log"
cmake --build "$work/example" -j 1 > "$work/build.log"
# Without the package's standard the compiler's default applies (GCC 12: C++17, refused at load).
default_cxx=$(c++ -x c++ -dM -E /dev/null | sed -n 's/^#define __cplusplus //p')
if [ "${default_cxx%L}" -lt 202002 ]; then
  grep -cE -- "-std=(gnu|c)\+\+20" "$work/example/build.ninja" > /dev/null ||
    { echo "FAIL: the plugin is not compiled as C++20 (compiler default $default_cxx)"; exit 1; }
  echo "README snippet: compiled as C++20 from the package (the compiler's default: $default_cxx)"
else
  echo "note: the compiler's default is already $default_cxx: the load below does not show the package's standard"
fi
# Another compiler family: the package says at configure time that dsrun would refuse the plugin.
if command -v clang++ > /dev/null; then
  cmake -S "$work/readme" -B "$work/example-clang" -G Ninja -DCMAKE_CXX_COMPILER=clang++ \
    -DCMAKE_PREFIX_PATH="$work/prefix" > "$work/configure-clang.log" 2>&1
  grep -c "diffusolve was built with" "$work/configure-clang.log" > /dev/null ||
    { cat "$work/configure-clang.log"; echo "FAIL: no warning for another compiler"; exit 1; }
  if grep -c "diffusolve was built with" "$work/configure.log" > /dev/null; then
    echo "FAIL: the compiler warning with diffusolve's own compiler"; exit 1
  fi
fi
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
print("README snippet's point_mass,", sys.argv[2], "ratio", s["feasible_optimal_ratio"], "best", s["best_objective"])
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
echo "out-of-tree plugins (point_mass from the README snippet, cartpole_collocation) and the experiment-library program built against the installed package and run"

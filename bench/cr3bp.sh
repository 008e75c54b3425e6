#!/usr/bin/env bash
# Benchmark: the cr3bp figures of README.md and plugins/cr3bp/README.md, written to
# bench/results/cr3bp/ (OUT): evaluation costs (ds_task_eval), uniform starts at 0.15 N (60
# guesses, protocol solver), the main job (600 cdm guesses, shipped defaults), and collection
# throughput on the 12-thrust grid (GUESSES per thrust, uniform). Every file starts with the
# machine line and the git revision. Run it at a clean revision on a quiet machine.
#   BUILD_DIR (build)  OUT (bench/results/cr3bp)  GUESSES (10)  JOBS (every core)
# The tolerance study is separate (single core, ~15 min):
#   build/bench/ds_cr3bp_integrators > bench/results/cr3bp/integrators.txt
set -euo pipefail
cd "$(dirname "$0")/.."
build=${BUILD_DIR:-build}
out=${OUT:-bench/results/cr3bp}
guesses=${GUESSES:-10}
jobs=${JOBS:-$(nproc)}
source bench/lib.sh
mkdir -p "$out"
tmp=$(mktemp -d /tmp/ds_cr3bp_XXXXXX)
trap 'rm -rf "$tmp"' EXIT
rev=$(revision)
machine=$(machine_line)  # once: the revision must not move while the benchmark runs

{ echo "$machine"; echo "revision $rev"; "$build/bench/ds_task_eval" cr3bp --reps 100; } \
  | tee "$out/task_eval.txt"

# wall time of a command, into $tmp/wall
timed() {
  local t0 t1
  t0=$(date +%s.%N)
  "$@"
  t1=$(date +%s.%N)
  python3 -c "print(f'{$t1 - $t0:.1f}')" > "$tmp/wall"
}

for run in uniform60 main_job; do
  if [ "$run" = uniform60 ]; then
    args=(--task cr3bp --generator uniform --samples 60)
  else
    args=(--task "$build/plugins/libcr3bp.so" --generator cdm)  # the main job, as in README
  fi
  timed "$build/dsrun" "${args[@]}" --jobs "$jobs" --no-progress -q --out "$tmp/$run" \
    --json "$tmp/$run.json"
  python3 - "$tmp/$run.json" "$(cat "$tmp/wall")" "$run" "$rev" "$machine" "${args[*]}" \
    > "$out/$run.json" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
s["benchmark"] = {"run": sys.argv[3], "wall_s": float(sys.argv[2]), "revision": sys.argv[4],
                  "machine": sys.argv[5], "command": "dsrun " + sys.argv[6]}
json.dump(s, sys.stdout, indent=1)
PY
  python3 - "$out/$run.json" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
b, t = s["benchmark"], s["solve_time_s"]
print(f"{b['run']}: {b['command']}: {s['successes']}/{s['samples']} verified "
      f"({100 * s['feasible_optimal_ratio']:.1f}%), solve time median {t['median']:.3f} s, "
      f"q25 {t['q25']:.3f} s, mean {t['mean']:.3f} s; wall {b['wall_s']} s")
PY
done

# Collection throughput on the 12-thrust grid (uniform starts, protocol solver).
timed "$build/dsrun" collect --task cr3bp --grid --guesses "$guesses" --seed 1 --jobs "$jobs" \
  --no-progress -q --out "$tmp/grid.h5"
"$build/dsrun" data info "$tmp/grid.h5" -q --json "$tmp/grid.json"
python3 - "$tmp/grid.json" "$(cat "$tmp/wall")" "$jobs" "$guesses" <<'PY' | tee "$out/collect_throughput.txt"
import json, sys
i = json.load(open(sys.argv[1]))
wall, cores = float(sys.argv[2]), int(sys.argv[3])
print(f"collect: cr3bp, 12-thrust grid x {sys.argv[4]} uniform guesses, slsqp, {cores} workers")
print(f"attempts {i['attempts']}  verified {i['verified']}  wall {wall:.1f} s")
print(f"verified optima per core-hour: {i['verified'] / (wall * cores) * 3600:.0f}")
PY
sed -i "1i $machine\nrevision $rev" "$out/collect_throughput.txt"

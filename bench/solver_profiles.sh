#!/usr/bin/env bash
# Benchmark: one task's generators under several settings of one solver (or of the generators),
# side by side, with the protocol's statistics (docs/protocol.md): verified optima, q25 and
# median time to solution (the mean over seeds of the per-seed value, as the sweep reports them),
# the median number of solver iterations, the raw guesses' mean violation V and the Vendi score
# of the verified solutions (the protocol's kernel, per condition). What a solver profile (e.g. Ipopt's warm profile) buys each generator.
#   TASK (default two_car)  GENERATORS (default "cdm uniform")  SOLVER (default: the task's
#   protocol solver; its protocol options apply only then)  SAMPLES (per seed, default 200)
#   SEEDS (default "1 2 3")  BUILD_DIR (default build)  OUT (JSON summaries; a temporary directory)
#   VARIANTS: one setting per line, "NAME: OPT=VALUE OPT=VALUE ..." (options as --solver-opt
#   takes them; g:OPT=VALUE goes to --generator-opt instead; "NAME:" alone is the defaults).
#   Default: Ipopt's warm profile with the adaptive barrier update (the plugin's) against
#   monotone updates from mu_init 1e-3 and 1e-4.
# Examples:
#   TASK=quadrotor GENERATORS="dm uniform" bench/solver_profiles.sh
#   GENERATORS=cdm VARIANTS=$'noise:\nnearest: g:start=nearest g:start_level=0.05' bench/solver_profiles.sh
set -euo pipefail
cd "$(dirname "$0")/.."
build=${BUILD_DIR:-build}
task=${TASK:-two_car} gens=${GENERATORS:-"cdm uniform"} samples=${SAMPLES:-200}
seeds=${SEEDS:-"1 2 3"} solver=${SOLVER:-}
variants=${VARIANTS:-"plugin:
monotone-1e-3: mu_strategy=monotone mu_init=1e-3
monotone-1e-4: mu_strategy=monotone mu_init=1e-4"}
out=${OUT:-$(mktemp -d /tmp/ds_profiles_XXXXXX)}
mkdir -p "$out"
source bench/lib.sh
machine_line
echo "dsrun: $("$build/dsrun" --version)"
echo "task $task, solver ${solver:-(protocol)}, generators $gens, $samples guesses x seeds $seeds"
names=()
while IFS= read -r line; do
  [ -z "${line// /}" ] && continue
  name=${line%%:*} opts=${line#*:}
  [ "$name" = "$line" ] && { echo "VARIANTS: '$line' is not 'NAME: OPT=VALUE ...'" >&2; exit 2; }
  names+=("$name")
  flags=()
  for o in $opts; do
    case $o in
      g:*) flags+=(--generator-opt "${o#g:}") ;;
      *) flags+=(--solver-opt "$o") ;;
    esac
  done
  [ -n "$solver" ] && flags+=(--solver "$solver")
  echo "  $name:${opts:- (no options: the plugin's, after the task's protocol options)}"
  for g in $gens; do
    for s in $seeds; do
      j="$out/$name-$g-$s.json"
      [ -f "$j" ] && continue  # resumable
      "$build/dsrun" --task "$task" --generator "$g" "${flags[@]}" --samples "$samples" \
        --seed "$s" -q --no-progress --json "$j.tmp" 2> "$out/$name-$g-$s.err" \
        || { echo "    $g seed $s: failed ($(head -c 300 "$out/$name-$g-$s.err"))"; continue; }
      mv "$j.tmp" "$j"
    done
  done
done <<< "$variants"
/usr/bin/python3 - "$out" "$gens" "$seeds" "${names[@]}" <<'PY'
import json, os, statistics, sys
out, gens, seeds, names = sys.argv[1], sys.argv[2].split(), sys.argv[3].split(), sys.argv[4:]
print("%-16s %-16s %12s %10s %10s %12s %13s %9s %10s" % ("setting", "generator", "ok/guesses",
      "q25 [s]", "median [s]", "median iter", "q25 vs first", "raw V", "Vendi sol"))
revisions = set()
first = {}
for n in names:
    for g in gens:
        runs = [json.load(open(p)) for s in seeds
                if os.path.exists(p := os.path.join(out, f"{n}-{g}-{s}.json"))]
        if not runs:
            print("%-16s %-16s %12s" % (n, g, "no run")); continue
        ok = sum(r["successes"] for r in runs); tot = sum(r["samples"] for r in runs)
        have = [r for r in runs if r["time_s"].get("count")]
        q25 = statistics.mean(r["time_s"]["q25"] for r in have) if have else float("nan")
        med = statistics.mean(r["time_s"]["median"] for r in have) if have else float("nan")
        it = statistics.mean(r["iterations"]["median"] for r in have) if have else float("nan")
        v = statistics.mean(r["violation_raw"]["mean"] for r in runs)
        vendi = statistics.mean(r["vendi_solutions"] for r in runs)
        revisions.update(r["provenance"]["git_revision"] for r in runs)
        first.setdefault(g, q25)
        print("%-16s %-16s %12s %10.4f %10.4f %12.1f %12.2fx %9.3f %10.3f" % (n, g, f"{ok}/{tot}", q25,
              med, it, first[g] / q25, v, vendi))
print("(q25, median, iterations, raw V and Vendi of the verified solutions: mean over seeds of the "
      "per-seed value; runs at revision %s; JSON in %s)" % (", ".join(sorted(revisions)), out))
PY

#!/usr/bin/env bash
# The uniform-start collections at the data-at-scale targets (issue 17: two_car >= 100k verified
# optima in the training set, quadrotor >= 50k, cr3bp >= 20k over the 12-thrust grid): the
# training data, and the baseline a bootstrapped collection is compared with.
#
# Each collection is cut into 32 shards (`dsrun collect --shard i/32`: job j is shard i's when
# j % 32 == i, so every shard covers every condition; a shard is 0.3-1 core-hour on this machine). The shards run one after the other, the
# tasks taking turns. A finished shard leaves two small files in the repository, in
# data/<task>/collection/: shard-i-of-N.h5 (its verified optima below the task's threshold,
# de-duplicated, float32: `dsrun data filter --float32`) and shard-i-of-N.json (`dsrun data info
# --json` of the whole shard: attempts, verified, solver time). Commit them: a shard that is in
# the repository is never collected again, on this machine or any other. A shard in progress
# lives in $COLLECT_DIR (journal and checkpoints) and resumes where it stopped when the script
# runs again on the same machine; on a new machine it starts over.
#
#   Usage: scripts/collect-at-scale.sh [TASK...]          collect (default: two_car quadrotor cr3bp)
#          scripts/collect-at-scale.sh --status [TASK...] shards done, optima so far
#          scripts/collect-at-scale.sh --assemble TASK    data/TASK/train.h5 from the shards done
#   JOBS (default: cores)  DSRUN (default build/dsrun)  COLLECT_DIR (default /work/collections)
#   NICE (default 19)
#
# Sizes (all shards): two_car 2500 sampled conditions x 64 guesses (160k attempts; about 70%
# kept after the filter, ~110k optima), quadrotor 2400 x 25 (60k attempts; ~89% kept, ~53k),
# cr3bp the 12-thrust grid x 2500 (30k attempts; ~75% verified, about 1.8k per thrust after the
# filter). --assemble merges the shards done (the same collection, so attempts are matched by job
# number), filters again (optima found by two shards for one condition are de-duplicated) and
# writes data/TASK/train.h5; with only some shards done, it is that share of the collection.
set -euo pipefail
cd "$(dirname "$0")/.."
dsrun=${DSRUN:-build/dsrun}
dir=${COLLECT_DIR:-/work/collections}
jobs=${JOBS:-$(nproc)}
nice=${NICE:-19}

# The collection of TASK: its shard count and the dsrun collect flags (the same for every shard).
shards_of() {
  case $1 in
    two_car) echo 32 ;;
    quadrotor) echo 32 ;;
    cr3bp) echo 32 ;;
    *) echo "collect-at-scale: unknown task '$1' (expected two_car, quadrotor or cr3bp)" >&2
       exit 2 ;;
  esac
}
# The time limits count CPU time (docs/protocol.md), so a collection that waits for the CPU (nice
# 19 beside other work) loses no solve to them; the hard timeout, wall time, is set far above
# the limit for the same reason (it is there for a hung worker only: at nice 19 beside two busy
# processes a worker gets ~1.5% of a core, and 300 s still cut off two 5 s solves of 478).
flags_of() {
  case $1 in
    two_car) echo "--task two_car --solver slsqp --conditions 2500 --guesses 64 --seed 1 --time-limit 5 --hard-timeout 3600" ;;
    quadrotor) echo "--task quadrotor --solver ipopt --conditions 2400 --guesses 25 --seed 1 --time-limit 10 --hard-timeout 3600" ;;
    # Rounds of 25 guesses per thrust: every thrust has its share whenever a shard stops.
    cr3bp) echo "--task cr3bp --solver slsqp --grid --guesses 2500 --seed 1 --time-limit 60 --hard-timeout 7200 --interleave 25" ;;
  esac
}
done_file() { echo "data/$1/collection/shard-$2-of-$(shards_of "$1").h5"; }

status() {
  local task=$1 n i done=0 optima=0
  n=$(shards_of "$task")
  for ((i = 0; i < n; i++)); do
    local f
    f=$(done_file "$task" "$i")
    [ -s "$f" ] || continue
    done=$((done + 1))
    optima=$((optima + $(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["filtered"]["out"])' "${f%.h5}.json")))
  done
  echo "$task: $done of $n shards done, $optima optima in them (before the cross-shard de-duplication)"
}

# The shard's `data info --json` (stdin) with what the filter kept (arguments: file, its report).
annotate='
import json, re, sys
info = json.load(sys.stdin)
out, filt = sys.argv[1], sys.argv[2]
m = re.search(r"-> (\d+) after removing", filt)
info["filtered"] = {"file": out.split("/")[-1], "out": int(m.group(1)) if m else None,
                    "report": filt.strip()}
print(json.dumps(info, indent=1))
'
collect_shard() {
  local task=$1 i=$2 n raw out
  n=$(shards_of "$task")
  out=$(done_file "$task" "$i")
  raw=$dir/$task/shard-$i-of-$n.h5
  mkdir -p "$dir/$task" "$(dirname "$out")"
  echo "collect-at-scale: $task shard $i/$n -> $raw ($(date -u +%FT%TZ))"
  # shellcheck disable=SC2046
  nice -n "$nice" "$dsrun" collect $(flags_of "$task") --shard "$i/$n" --jobs "$jobs" \
    --no-progress --out "$raw"
  local filt
  "$dsrun" data info "$raw" --json "${out%.h5}.info.tmp" > /dev/null
  filt=$("$dsrun" data filter "$raw" --float32 --out "${out%.h5}.tmp.h5")
  mv "${out%.h5}.tmp.h5" "$out"
  python3 -c "$annotate" "$out" "$filt" < "${out%.h5}.info.tmp" > "${out%.h5}.json.tmp"
  rm -f "${out%.h5}.info.tmp"
  mv "${out%.h5}.json.tmp" "${out%.h5}.json"
  echo "collect-at-scale: $task shard $i/$n done: $filt"
}

assemble() {
  local task=$1 n i files=()
  n=$(shards_of "$task")
  for ((i = 0; i < n; i++)); do
    local f
    f=$(done_file "$task" "$i")
    [ -s "$f" ] && files+=("$f")
  done
  [ ${#files[@]} -gt 0 ] || { echo "collect-at-scale: no shard of $task is done" >&2; exit 1; }
  local tmp
  tmp=$(mktemp -d)
  "$dsrun" data merge "${files[@]}" --float32 --out "$tmp/merged.h5"
  "$dsrun" data filter "$tmp/merged.h5" --float32 --out "data/$task/train.h5"
  "$dsrun" data info "data/$task/train.h5" > "$tmp/info.txt"  # (not piped: pipefail, SIGPIPE)
  head -5 "$tmp/info.txt"
  rm -rf "$tmp"
}

# All in functions, and main called on the last line with its exit: the script can be edited
# while a collection runs (bash reads a script as it goes).
main() {
  case ${1:-} in
    --status) shift; for t in "${@:-two_car quadrotor cr3bp}"; do for u in $t; do status "$u"; done; done ;;
    --assemble) [ $# -eq 2 ] || { echo "usage: $0 --assemble TASK" >&2; exit 2; }
      shards_of "$2" > /dev/null; assemble "$2" ;;
    -*) echo "collect-at-scale: unknown option '$1' (expected --status or --assemble)" >&2; exit 2 ;;
    *)
      tasks=("$@")
      [ ${#tasks[@]} -gt 0 ] || tasks=(two_car quadrotor cr3bp)
      for t in "${tasks[@]}"; do shards_of "$t" > /dev/null; done
      # The tasks take turns, a shard each, so that all of them grow.
      max=0
      for t in "${tasks[@]}"; do n=$(shards_of "$t"); [ "$n" -gt "$max" ] && max=$n; done
      for ((i = 0; i < max; i++)); do
        for t in "${tasks[@]}"; do
          [ "$i" -lt "$(shards_of "$t")" ] || continue
          [ -s "$(done_file "$t" "$i")" ] && continue
          collect_shard "$t" "$i"
        done
      done
      echo "collect-at-scale: all shards of ${tasks[*]} done; now --assemble each task" ;;
  esac
}
main "$@"; exit $?

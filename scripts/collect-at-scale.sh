#!/usr/bin/env bash
# The collections at the data-at-scale targets (issue 17: two_car >= 100k verified optima in the
# training set, quadrotor >= 50k, cr3bp >= 20k over the 12-thrust grid): uniform-start ones, and
# bootstrapped families (below) that draw most guesses from a dm trained on what came before.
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
#   Usage: scripts/collect-at-scale.sh [TASK...]          collect (default: cr3bp:b1 two_car:b1 quadrotor:b1)
#          scripts/collect-at-scale.sh --status [TASK...] shards done, optima so far
#          scripts/collect-at-scale.sh --assemble TASK    data/TASK/train.h5 from the shards done
#          scripts/collect-at-scale.sh --proposer TASK:bR trains the dm of bootstrapped family R
#
# Bootstrapped families (bench/bootstrap.sh measures them against uniform): TASK:bR (e.g.
# two_car:b1) is a second collection of TASK on new conditions (seed R + 1), its guesses drawn
# from the mixture uniform:0.3,dm:0.7, the dm being data/TASK/collection/bR-dm.h5: a proposer
# trained by --proposer on the optima of the shards done before it (of every family before R),
# committed with the shards so that the family is reproducible. Its shards are
# bR-shard-i-of-N.h5/.json; --assemble merges every family of the task. The mix holds over all
# 32 shards, not per shard: a mixture gives each component a block of guess indices (two_car:
# guesses 0-18 of a condition uniform, 19-63 dm) and shard i holds guesses i and i + 32, so
# two_car:b1's shards 0-18 are half uniform and shards 19-31 all dm.
# Every shard of a collection must carry its collection key (a hash of the task, solver and
# generator with all their options, seed, conditions, limits), or `data merge` will not merge it
# with the others; a dsrun with other options, even an option added since at a neutral value,
# gives another key. A finished shard whose key differs from the collection's last shard done
# stays in $COLLECT_DIR and the script stops, naming the revision to build. two_car:b1 and
# quadrotor:b1 (shards 0-3 done) continue with DSRUN from a build of 454fb1f: later revisions
# add the dm options x_range and eta.
#   JOBS (default: cores)  DSRUN (default build/dsrun)  COLLECT_DIR (default /work/collections)
#   NICE (default 19)  PROPOSER_EPOCHS (default 300)
#
# Sizes (all shards): two_car 2500 sampled conditions x 64 guesses (160k attempts; about 70%
# kept after the filter, ~110k optima), quadrotor 2400 x 25 (60k attempts; ~89% kept, ~53k),
# cr3bp the 12-thrust grid x 2500 (30k attempts; ~75% verified, about 1.8k per thrust after the
# filter). --assemble merges the shards done (the same collection, so attempts are matched by job
# number), filters again (optima found by two shards for one condition are de-duplicated) and
# writes data/TASK/train.h5; with only some shards done, it is that share of the collection.
# A bootstrapped family has the sizes of its task (two_car:b1: 2500 new conditions x 64, about
# 78% kept in bench/bootstrap.sh's rounds); --assemble concatenates the families.
set -euo pipefail
cd "$(dirname "$0")/.."
dsrun=${DSRUN:-build/dsrun}
dir=${COLLECT_DIR:-/work/collections}
jobs=${JOBS:-$(nproc)}
nice=${NICE:-19}

# A collection is TASK (the uniform one) or TASK:bR (bootstrapped family R).
task_of() { echo "${1%%:*}"; }
family_of() { case $1 in *:*) echo "${1#*:}" ;; *) echo "" ;; esac; }
prefix_of() { local f; f=$(family_of "$1"); [ -n "$f" ] && echo "$f-" || echo ""; }
proposer_of() { echo "data/$(task_of "$1")/collection/$(family_of "$1")-dm.h5"; }
# The collection's shard count and dsrun collect flags (the same for every shard).
shards_of() {
  local fam
  fam=$(family_of "$1")
  case $fam in
    "") ;;
    b[1-9]*) [[ ${fam#b} =~ ^[0-9]+$ ]] || { echo "collect-at-scale: family '$fam' of '$1': expected bR (R = 1, 2, ...)" >&2; exit 2; } ;;
    *) echo "collect-at-scale: family '$fam' of '$1': expected bR (R = 1, 2, ...)" >&2; exit 2 ;;
  esac
  case $(task_of "$1") in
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
  local fam
  fam=$(family_of "$1")
  if [ -n "$fam" ]; then  # the task's flags on the conditions of seed R + 1, from the mixture
    flags_of "$(task_of "$1")" | sed "s/--seed 1 /--seed $((${fam#b} + 1)) /"
    echo "--generator uniform:0.3,dm:0.7 --generator-opt dm.model=$(proposer_of "$1")"
    return
  fi
  case $1 in
    two_car) echo "--task two_car --solver slsqp --conditions 2500 --guesses 64 --seed 1 --time-limit 5 --hard-timeout 3600" ;;
    quadrotor) echo "--task quadrotor --solver ipopt --conditions 2400 --guesses 25 --seed 1 --time-limit 10 --hard-timeout 3600" ;;
    # Rounds of 25 guesses per thrust: every thrust has its share whenever a shard stops.
    cr3bp) echo "--task cr3bp --solver slsqp --grid --guesses 2500 --seed 1 --time-limit 60 --hard-timeout 7200 --interleave 25" ;;
  esac
}
done_file() { echo "data/$(task_of "$1")/collection/$(prefix_of "$1")shard-$2-of-$(shards_of "$1").h5"; }
# A shard is done when its report (.json, written last) is in the tree. Its optima (.h5) are
# there too until the task's collection is complete and assembled: then data/TASK/train.h5 is
# what ships, and the shards' .h5 files leave the tree (data/README.md); git history keeps them.
is_done() { local f; f=$(done_file "$1" "$2"); [ -s "${f%.h5}.json" ]; }
# optima_of COLLECTION I DIR: the file of the optima of shard I (done): the one in the tree, or,
# once taken out of the tree, the version in git history, copied into DIR.
optima_of() {
  local f rev
  f=$(done_file "$1" "$2")
  [ -s "$f" ] && { echo "$f"; return 0; }
  rev=$(git rev-list -1 --abbrev-commit HEAD -- "$f" 2> /dev/null || true)  # its removal
  if [ -n "$rev" ] && git show "$rev^:$f" > "$3/$(basename "$f")" 2> /dev/null; then
    echo "collect-at-scale: $f from git history ($rev^)" >&2
    echo "$3/$(basename "$f")"
    return 0
  fi
  echo "collect-at-scale: shard $2 of $1 is done (${f%.h5}.json) but its optima $f are neither" \
    "in the tree nor in this clone's git history (a shallow clone?): fetch the history, or" \
    "git checkout a commit that has them -- $(dirname "$f")" >&2
  return 1
}
# The last shard done of collection $1 (empty if none).
last_done() {
  local n i
  n=$(shards_of "$1")
  for ((i = n - 1; i >= 0; i--)); do
    is_done "$1" "$i" && { done_file "$1" "$i"; return; }
  done
}

status() {
  local task=$1 n i done=0 optima=0
  n=$(shards_of "$task")
  for ((i = 0; i < n; i++)); do
    local f
    f=$(done_file "$task" "$i")
    is_done "$task" "$i" || continue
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
  raw=$dir/$(task_of "$task")/$(prefix_of "$task")shard-$i-of-$n.h5
  if [ -n "$(family_of "$task")" ] && [ ! -s "$(proposer_of "$task")" ]; then
    echo "collect-at-scale: $task needs its proposer $(proposer_of "$task"): run $0 --proposer $task" >&2
    exit 1
  fi
  mkdir -p "$(dirname "$raw")" "$(dirname "$out")"
  echo "collect-at-scale: $task shard $i/$n -> $raw ($(date -u +%FT%TZ))"
  # shellcheck disable=SC2046
  nice -n "$nice" "$dsrun" collect $(flags_of "$task") --shard "$i/$n" --jobs "$jobs" \
    --no-progress --out "$raw"
  local filt last
  "$dsrun" data info "$raw" --json "${out%.h5}.info.tmp" > /dev/null
  # Every shard of a collection must have its collection key (`data merge` merges only those): a
  # dsrun with other generator options (an option added since, even at a neutral value) gives
  # another key. Such a shard stays in $dir, out of data/.
  last=$(last_done "$task")
  if [ -n "$last" ] && ! python3 - "${last%.h5}.json" "${out%.h5}.info.tmp" <<'PY'
import json, sys
a, b = (json.load(open(f)) for f in sys.argv[1:])
if a["collection_key"] != b["collection_key"]:
    sys.exit("collect-at-scale: this shard's collection key differs from that of %s (collected "
             "at revision %s, this one at %s): its shards do not merge. Collect with DSRUN from a "
             "build of %s (git worktree add DIR %s; cmake; ninja dsrun and the plugins)."
             % (sys.argv[1], a.get("git_revision"), b.get("git_revision"),
                a.get("git_revision"), a.get("git_revision")))
PY
  then
    rm -f "${out%.h5}.info.tmp"
    echo "collect-at-scale: kept $raw out of data/" >&2
    exit 1
  fi
  filt=$("$dsrun" data filter "$raw" --float32 --out "${out%.h5}.tmp.h5")
  mv "${out%.h5}.tmp.h5" "$out"
  python3 -c "$annotate" "$out" "$filt" < "${out%.h5}.info.tmp" > "${out%.h5}.json.tmp"
  rm -f "${out%.h5}.info.tmp"
  mv "${out%.h5}.json.tmp" "${out%.h5}.json"
  echo "collect-at-scale: $task shard $i/$n done: $filt"
}

# The families of TASK with a shard done: TASK, then TASK:b1, TASK:b2, ... (as far as they go).
families_of() {
  local task=$1 r
  echo "$task"
  for ((r = 1; ; r++)); do
    compgen -G "data/$task/collection/b$r-shard-*.json" > /dev/null || break
    echo "$task:b$r"
  done
}
# merge_done COLLECTION OUT: the shards done of one collection, merged into OUT (1 if none).
merge_done() {
  local c=$1 n i files=()
  n=$(shards_of "$c")
  for ((i = 0; i < n; i++)); do
    local f
    is_done "$c" "$i" || continue
    f=$(optima_of "$c" "$i" "$(dirname "$2")") || exit 1
    files+=("$f")
  done
  [ ${#files[@]} -gt 0 ] || return 1
  # (called in an && list, where set -e does not apply: a failed merge must stop by itself)
  "$dsrun" data merge "${files[@]}" --float32 --out "$2" > /dev/null \
    || { echo "collect-at-scale: merging the shards of $c failed" >&2; exit 1; }
}
# collected TASK OUT [BEFORE]: the optima of every family's shards done (families before
# BEFORE only, e.g. b2), de-duplicated, into OUT.
collected() {
  local task=$1 out=$2 before=${3:-} parts=() tmp c k=0
  tmp=$(mktemp -d)
  for c in $(families_of "$task"); do
    [ -n "$before" ] && [ "$(family_of "$c")" = "$before" ] && break
    merge_done "$c" "$tmp/$k.h5" && parts+=("$tmp/$k.h5")
    k=$((k + 1))
  done
  [ ${#parts[@]} -gt 0 ] || { echo "collect-at-scale: no shard of $task is done" >&2; rm -rf "$tmp"; exit 1; }
  if [ ${#parts[@]} -gt 1 ]; then
    "$dsrun" data merge --concat "${parts[@]}" --float32 --out "$tmp/all.h5" > /dev/null
  else
    mv "${parts[0]}" "$tmp/all.h5"
  fi
  "$dsrun" data filter "$tmp/all.h5" --float32 --out "$out"
  rm -rf "$tmp"
}
assemble() {
  local task=$1 tmp
  collected "$task" "data/$task/train.h5"
  tmp=$(mktemp)
  "$dsrun" data info "data/$task/train.h5" > "$tmp"  # (not piped: pipefail, SIGPIPE)
  head -5 "$tmp"
  rm -f "$tmp"
}
# The proposer of family TASK:bR: a dm (300 epochs, seed 1) on the optima collected before it.
proposer() {
  local c=$1 task fam model tmp
  task=$(task_of "$c") fam=$(family_of "$c")
  [ -n "$fam" ] || { echo "usage: $0 --proposer TASK:bR (e.g. two_car:b1)" >&2; exit 2; }
  shards_of "$c" > /dev/null
  model=$(proposer_of "$c")
  [ -s "$model" ] && { echo "collect-at-scale: $model exists (delete it to train it again)"; return 0; }
  tmp=$(mktemp -d)
  collected "$task" "$tmp/data.h5" "$fam"
  "$dsrun" train --task "$task" --generator dm --data "$tmp/data.h5" --out "$model.tmp.h5" \
    --seed 1 --epochs "${PROPOSER_EPOCHS:-300}" --threads "$jobs"
  mv "$model.tmp.h5" "$model"
  mv "$model.tmp.h5.loss.csv" "$model.loss.csv"
  rm -f "$model.tmp.h5.loss.svg"
  rm -rf "$tmp"
  echo "collect-at-scale: wrote $model; commit it before collecting $c"
}

# All in functions, and main called on the last line with its exit: the script can be edited
# while a collection runs (bash reads a script as it goes).
main() {
  case ${1:-} in
    --status) shift
      for t in "${@:-two_car quadrotor cr3bp}"; do
        for u in $t; do
          if [ -n "$(family_of "$u")" ]; then status "$u"; else
            for c in $(families_of "$u"); do status "$c"; done
          fi
        done
      done ;;
    --assemble) [ $# -eq 2 ] || { echo "usage: $0 --assemble TASK" >&2; exit 2; }
      shards_of "$2" > /dev/null; assemble "$(task_of "$2")" ;;
    --proposer) [ $# -eq 2 ] || { echo "usage: $0 --proposer TASK:bR" >&2; exit 2; }
      proposer "$2" ;;
    -*) echo "collect-at-scale: unknown option '$1' (expected --status, --assemble or --proposer)" >&2; exit 2 ;;
    *)
      tasks=("$@")
      # cr3bp first: its shards are the cheapest (~0.25 core-hour) and its set the smallest.
      # Every task from its bootstrapped family: 1.3-1.7x (two_car), 1.3-1.5x (cr3bp) and 1.6x
      # (quadrotor) the verified optima per solver core-hour of uniform, best J and distinct
      # optima per condition no worse beyond chance (bench/results/<task>/bootstrap.md).
      [ ${#tasks[@]} -gt 0 ] || tasks=(cr3bp:b1 two_car:b1 quadrotor:b1)
      for t in "${tasks[@]}"; do shards_of "$t" > /dev/null; done
      # The tasks take turns, a shard each, so that all of them grow.
      max=0
      for t in "${tasks[@]}"; do n=$(shards_of "$t"); [ "$n" -gt "$max" ] && max=$n; done
      for ((i = 0; i < max; i++)); do
        for t in "${tasks[@]}"; do
          [ "$i" -lt "$(shards_of "$t")" ] || continue
          is_done "$t" "$i" && continue
          collect_shard "$t" "$i"
        done
      done
      echo "collect-at-scale: all shards of ${tasks[*]} done; now --assemble each task" ;;
  esac
}
main "$@"; exit $?

#!/usr/bin/env bash
# Bad input, systematically: damaged dataset, model and sweep files (corrupt, truncated, empty,
# unsealed, wrong kind, wrong task, wrong version, a directory) through every command that reads
# them, and malformed CLI values. Each must give one clear message naming the input and exit 2
# (bad input) or 3 (plugin), never a crash (lib.sh's expect checks all three).
# Arguments: BUILD_DIR PYTHON.
set -uo pipefail
build=$(cd "$1" && pwd) py=$2
work=$(mktemp -d /tmp/ds_badin_XXXXXX)
trap 'rm -rf "$work"' EXIT
. "$(dirname "$0")/lib.sh"
ds=$build/dsrun src=$(cd "$(dirname "$0")/../.." && pwd)
tc=$build/plugins/libtwo_car.so quad=$build/plugins/libquadrotor.so
cases=0
check() { expect "$@"; cases=$((cases + 1)); }

# ---- damaged files, made from the shipped ones ----
data=$src/data/two_car/train.h5 model=$src/data/two_car/dm.h5
damage() {  # SRC DST KIND: corrupt | truncated | empty | unsealed | version | appended
  "$py" - "$@" <<'PY'
import os, shutil, sys
src, dst, kind = sys.argv[1:4]
b = bytearray(open(src, "rb").read())
if kind == "corrupt":
    b[len(b) // 2] ^= 0x40
elif kind == "truncated":
    b = b[: len(b) * 2 // 3]
elif kind == "empty":
    b = b""
elif kind == "unsealed":
    b = b[512:]
elif kind == "version":
    i = b.find(b"schema_version 1\n")
    b[i + 15:i + 16] = b"9"
elif kind == "appended":
    b += b"garbage"
open(dst, "wb").write(bytes(b))
PY
}
declare -A msg=([corrupt]="is corrupt: its contents do not match the SHA-256 in its seal"
                [truncated]="is truncated: [0-9]+ bytes of data, its seal says [0-9]+"
                [empty]="is truncated: 0 bytes"
                [unsealed]="without diffusolve's integrity seal.*dsrun data seal"
                [version]="schema version 9, this diffusolve reads version 1"
                [appended]="7 bytes more than its seal says")
for kind in corrupt truncated empty unsealed version appended; do
  damage "$data" "$work/d-$kind.h5" $kind
  damage "$model" "$work/m-$kind.h5" $kind
  check 2 "dataset $work/d-$kind.h5.*${msg[$kind]}" -- "$ds" data info "$work/d-$kind.h5"
  check 2 "d-$kind.h5.*${msg[$kind]}" -- "$ds" --task "$tc" --generator optimal-uniform --data "$work/d-$kind.h5" --samples 2 -q
  check 2 "d-$kind.h5.*${msg[$kind]}" -- "$ds" data filter "$work/d-$kind.h5" --out "$work/never.h5"
  check 2 "d-$kind.h5.*${msg[$kind]}" -- "$ds" data merge "$work/d-$kind.h5" --out "$work/never.h5"
  check 2 "model file $work/m-$kind.h5.*${msg[$kind]}" -- "$ds" --task "$tc" --generator dm --model "$work/m-$kind.h5" --samples 2 -q
  if [ -f "$build/plugins/libgenerator_dm.so" ]; then
    check 2 "d-$kind.h5.*${msg[$kind]}" -- "$ds" train --task "$tc" --generator dm --data "$work/d-$kind.h5" --out "$work/never.h5" --epochs 1
    check 2 "m-$kind.h5.*${msg[$kind]}" -- "$ds" train --task "$tc" --generator dm --data "$data" --out "$work/never.h5" --epochs 1 --generator-opt "init=$work/m-$kind.h5"
  fi
done
# Wrong kind, wrong task, not a file.
check 2 "train.h5 is a diffusolve dataset file, not a model file" -- "$ds" --task "$tc" --generator dm --model "$data" --samples 2 -q
check 2 "dm.h5 is a diffusolve model file, not a dataset file" -- "$ds" --task "$tc" --generator optimal-uniform --data "$model" --samples 2 -q
check 2 "dm.h5 is a diffusolve model file, not a dataset file" -- "$ds" data info "$model"
check 2 "train.h5: dataset of task 'two_car', expected task 'quadrotor'" -- "$ds" --task "$quad" --generator optimal-uniform --data "$data" --samples 2 -q
check 2 "dm.h5 was trained for task 'two_car', not for task 'quadrotor'" -- "$ds" --task "$quad" --generator dm --model "$model" --samples 2 -q
check 2 "cdm.h5 is a 'cdm' model, expected a 'dm' model" -- "$ds" --task "$tc" --generator dm --model "$src/data/two_car/cdm.h5" --samples 2 -q
mkdir -p "$work/dir.h5"
check 2 "dataset $work/dir.h5: not a regular file" -- "$ds" data info "$work/dir.h5"
check 2 "model file $work/dir.h5: not a regular file" -- "$ds" --task "$tc" --generator dm --model "$work/dir.h5" --samples 2 -q
[ ! -e "$work/never.h5" ] && ok "no output written by a refused command" || bad "a refused command wrote output"
# An unsealed file is sealed on request, and is then read.
cp "$work/d-unsealed.h5" "$work/resealed.h5"
attempts=$("$ds" data info "$data" | sed -n 's/^ *\([0-9][0-9]*\) attempts over .*/\1/p')
"$ds" data seal --float32 "$work/resealed.h5" | grep -c "dataset sealed ($attempts attempts)" > /dev/null &&
  "$ds" data info "$work/resealed.h5" -q && ok "dsrun data seal seals a trusted unsealed dataset" || bad "data seal"
"$ds" data seal "$work/resealed.h5" | grep -c "already sealed" > /dev/null && ok "sealing twice is a no-op" || bad "seal twice"
check 2 "dataset .*d-corrupt.h5 is corrupt" -- "$ds" data seal "$work/d-corrupt.h5"

# ---- sweep files ----
sweep() { printf '%s\n' "$2" > "$work/$1"; }
sweep s-garbage.toml $'\x01\x02\xff\xfe not toml ['
printf 'samples = 4\ntasks = ["two_car", "quad' > "$work/s-truncated.toml"  # cut mid-value
sweep s-version.toml $'sweep_version = 2\ntasks = ["two_car"]'
sweep s-task.toml $'tasks = ["no_such_task"]\ngenerators = ["uniform"]\nsamples = 1\nseeds = 1\noracle = false'
sweep s-type.json '{"tasks": "two_car"}'
sweep s-nan.json '{"time_limit": NaN}'
sweep s-neg.toml 'samples = -4'
sweep s-empty.json ''
bsw() { echo bench --sweep "$work/$1" --no-progress --out "$work/never-bench"; }
check 2 "s-garbage.toml: not valid TOML at line 1" -- "$ds" $(bsw s-garbage.toml)
check 2 "s-truncated.toml: not valid TOML at line" -- "$ds" $(bsw s-truncated.toml)
check 2 "s-version.toml: 'sweep_version' is 2, this diffusolve reads sweep version 1" -- "$ds" $(bsw s-version.toml)
check 3 "no task plugin named 'no_such_task'" -- "$ds" $(bsw s-task.toml)
check 2 "s-type.json: 'tasks' must be a non-empty list" -- "$ds" $(bsw s-type.json)
check 2 "s-nan.json: not valid JSON" -- "$ds" $(bsw s-nan.json)
check 2 "s-neg.toml: 'samples' is -4, expected 1" -- "$ds" $(bsw s-neg.toml)
check 2 "s-empty.json: not valid JSON" -- "$ds" $(bsw s-empty.json)
check 2 "cannot read" -- "$ds" bench --sweep "$work/none.toml" --no-progress --out "$work/never-bench"
[ ! -e "$work/never-bench" ] && ok "no bench output for a refused sweep" ||
  { bad "bench wrote output"; find "$work/never-bench" | head; }

# ---- malformed command-line values ----
check 2 "--samples -5: expected at least 1" -- "$ds" --task "$tc" --samples -5
check 2 "--guesses 0" -- "$ds" collect --task "$tc" --guesses 0 --conditions 1 --out "$work/never.h5"
check 2 "--guesses -3" -- "$ds" collect --task "$tc" --guesses -3 --conditions 1 --out "$work/never.h5"
check 2 "--seed -1: expected a non-negative integer" -- "$ds" --task "$tc" --seed -1 --samples 2
check 2 "--seed 1x: expected a non-negative integer" -- "$ds" --task "$tc" --seed 1x --samples 2
check 2 "--condition nan,1,2,3,4,5: condition entry ox1 of task 'two_car' is not finite" -- "$ds" --task "$tc" --condition nan,1,2,3,4,5 --samples 2
check 2 "--condition inf,0,0,0,0,0: .* is not finite" -- "$ds" --task "$tc" --condition inf,0,0,0,0,0 --samples 2
check 2 "has 2 values, expected 6" -- "$ds" --task "$tc" --condition 1,2 --samples 2
check 2 "has 7 values, expected 6" -- "$ds" --task "$tc" --condition 1,2,3,4,5,6,7 --samples 2
check 2 "'abc' is not a number" -- "$ds" --task "$tc" --condition abc,0,0,0,0,0 --samples 2
check 2 "--conditions -3: expected >= 1" -- "$ds" --task "$tc" --conditions -3 --samples 2
check 2 "--jobs -2: expected >= 1" -- "$ds" --task "$tc" --jobs -2 --samples 2
check 2 "--time-limit: expected a non-negative number" -- "$ds" --task "$tc" --time-limit -1 --samples 2
check 2 "--time-limit: expected a non-negative number" -- "$ds" --task "$tc" --time-limit nan --samples 2
check 2 "--hard-timeout: expected a number of seconds >= 0" -- "$ds" --task "$tc" --hard-timeout nan --samples 2
check 2 "--hard-timeout: expected a number of seconds >= 0" -- "$ds" --task "$tc" --hard-timeout -5 --samples 2
check 2 "--feas-tol: expected a positive number" -- "$ds" --task "$tc" --feas-tol nan --samples 2
check 2 "--feas-tol: expected a positive number" -- "$ds" --task "$tc" --feas-tol -1 --samples 2
check 3 "no generator plugin named 'nosuch'" -- "$ds" --task "$tc" --generator nosuch --samples 2
check 3 "no solver plugin named 'nosuch'" -- "$ds" --task "$tc" --solver nosuch --samples 2
check 3 "no task plugin named 'nosuch'" -- "$ds" --task nosuch --samples 2
check 2 "option 'sampler': invalid value 'bogus' \(expected one of: ddpm, ddim\)" -- "$ds" --task "$tc" --generator dm --generator-opt sampler=bogus --samples 2
check 2 "option 'steps': invalid value '-4'" -- "$ds" --task "$tc" --generator dm --generator-opt steps=-4 --samples 2
check 2 "unknown option 'bogus'" -- "$ds" --task "$tc" --solver-opt bogus=1 --samples 2
check 2 "Could not convert: --samples = 1e99" -- "$ds" --task "$tc" --samples 1e99
check 2 "--seeds 0: expected 1 .. 1000" -- "$ds" bench --tasks two_car --seeds 0 --out "$work/never-bench"
check 2 "--samples 0: expected at least 1" -- "$ds" bench --tasks two_car --samples 0 --out "$work/never-bench"
check 3 "no generator plugin named 'nosuch'" -- "$ds" bench --tasks two_car --generators nosuch --out "$work/never-bench"
echo "bad input: $cases cases, each refused with its message and exit code, no crash"
exit $fail

#!/usr/bin/env bash
# mpirun -np 2 dsrun bench: two ranks give the same solves as one process, and the report names
# the ranks. Arguments: BUILD_DIR PYTHON. Skips (exit 77, SKIPPED in ctest) without mpirun.
set -uo pipefail
build=$1 py=$2
command -v mpirun > /dev/null || { echo "mpirun not installed: skipped"; exit 77; }
work=$(mktemp -d /tmp/ds_bench_mpi_XXXXXX)
trap 'rm -rf "$work"' EXIT
. "$(dirname "$0")/lib.sh"
ds=$build/dsrun
small=(bench --sweep quick --tasks two_car --generators uniform,dm --no-progress)
"$ds" "${small[@]}" --samples 4 --jobs 2 --seeds 2 --out "$work/b" 2> "$work/b.log" || { cat "$work/b.log"; bad "bench failed"; }
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_btl=self,vader,tcp \
  OMPI_MCA_rmaps_base_oversubscribe=1 OMPI_MCA_btl_vader_single_copy_mechanism=none
mpirun -np 2 "$ds" "${small[@]}" --samples 4 --seeds 2 --jobs 1 --out "$work/m" 2> "$work/m.log" || { bad "mpirun bench"; cat "$work/m.log"; }
"$py" - "$work/b" "$work/m" <<'PY' && ok "2 MPI ranks = 1 process (statuses of every solve)" || bad "MPI bench differs"
import glob, json, sys
def cells(d):
    out = {}
    for f in glob.glob(d + "/cells/*/*/*/seed-[12]/records.jsonl"):
        key = f[len(d):]
        out[key] = sorted((r["index"], r["success"], r["status"]) for r in map(json.loads, open(f)))
    return out
a, b = cells(sys.argv[1]), cells(sys.argv[2])
assert a.keys() == b.keys() and len(a) == 6, (a.keys(), b.keys())
for k in a:
    assert a[k] == b[k], k
PY
grep -q "2 MPI ranks" "$work/m/report.md" && ok "report names the MPI ranks" || bad "MPI ranks in the report"
exit $fail

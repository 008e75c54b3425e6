#!/usr/bin/env bash
# mpirun -np 2 dsrun collect on loopback: the merged dataset equals a one-process collection.
# Arguments: BUILD_DIR PYTHON. Skips (exit 77) when mpirun is not installed.
set -uo pipefail
build=$1 py=$2
here=$(cd "$(dirname "$0")" && pwd)
command -v mpirun > /dev/null || { echo "mpirun not installed: skipped"; exit 77; }
work=$(mktemp -d /tmp/ds_mpi_XXXXXX)
trap 'rm -rf "$work"' EXIT
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_btl=self,vader,tcp \
  OMPI_MCA_rmaps_base_oversubscribe=1 OMPI_MCA_btl_vader_single_copy_mechanism=none
args=(collect --task "$build/plugins/libtwo_car.so" --solver ipopt --conditions 3 --guesses 3
      --seed 11 --jobs 1 --no-progress)
"$build/dsrun" "${args[@]}" --out "$work/one.h5" || exit 1
mpirun -np 2 "$build/dsrun" "${args[@]}" --out "$work/mpi.h5" 2> "$work/mpi.log" || { cat "$work/mpi.log"; exit 1; }
cat "$work/mpi.log"
grep -q "merged 2 rank files" "$work/mpi.log" || { echo "FAIL: no merge"; exit 1; }
ls "$work" | grep -c rank > /dev/null && { echo "FAIL: rank files left behind"; exit 1; }
"$py" "$here/compare_datasets.py" "$work/one.h5" "$work/mpi.h5" || exit 1
# Resuming a finished MPI collection does nothing and keeps the file.
mpirun -np 2 "$build/dsrun" "${args[@]}" --out "$work/mpi.h5" 2> "$work/again.log" || exit 1
"$py" "$here/compare_datasets.py" "$work/one.h5" "$work/mpi.h5" || exit 1
echo "ok: 2-rank MPI collection equals the one-process collection"
# An MPI collection interrupted (SIGTERM to mpirun) and resumed without MPI completes and equals
# the one-process collection (rank files adopted, then removed).
mpirun -np 2 "$build/dsrun" "${args[@]}" --out "$work/r.h5" 2> "$work/r.log" &
pid=$!
sleep 2.5
kill -TERM "$pid" 2> /dev/null
wait "$pid"
"$build/dsrun" "${args[@]}" --out "$work/r.h5" 2> "$work/r2.log" || { cat "$work/r2.log"; exit 1; }
"$py" "$here/compare_datasets.py" "$work/one.h5" "$work/r.h5" || exit 1
ls "$work" | grep -c "r.h5.rank" > /dev/null && { echo "FAIL: rank files left after the resume"; ls "$work"; exit 1; }
echo "ok: interrupted MPI collection resumed without MPI equals the one-process collection"

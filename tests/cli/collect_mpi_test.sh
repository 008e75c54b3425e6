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
# An MPI collection interrupted (SIGTERM to mpirun, once a rank has recorded an attempt) and
# resumed without MPI completes and equals the one-process collection (rank files adopted, then
# removed). The interruption must have landed: the ranks report it and nothing was merged, the
# resume starts from N saved attempts, 0 < N < 9, and records the other 9 - N.
source "$here/lib.sh"
declare -A journal_header=()
rank_recorded() { journal_grew "$work"/r.h5.rank*-of-2.journal; }
mpirun -np 2 "$build/dsrun" "${args[@]}" --out "$work/r.h5" 2> "$work/r.log" &
pid=$!
wait_for "$pid" $((60 * ${DS_TEST_SLOWDOWN:-1})) rank_recorded
kill -TERM "$pid" 2> /dev/null
wait "$pid"
rc=$?
if grep -q "merged 2 rank files" "$work/r.log" || ! grep -qE "^rank [01] interrupted: " "$work/r.log"; then
  cat "$work/r.log"; echo "FAIL: SIGTERM did not interrupt the MPI collection (mpirun exit $rc)"; exit 1
fi
ls "$work" | grep -c "^r.h5.rank[01]-of-2$" > /dev/null ||
  { ls "$work"; echo "FAIL: no rank file saved at the interruption"; exit 1; }
"$build/dsrun" "${args[@]}" --out "$work/r.h5" 2> "$work/r2.log" || { cat "$work/r2.log"; exit 1; }
saved=$(grep -oE "^resuming: [0-9]+ attempts" "$work/r2.log" | grep -oE "[0-9]+" || echo 0)
if [ "$saved" -le 0 ] || [ "$saved" -ge 9 ] || ! grep -q "^complete: $((9 - saved)) new attempts" "$work/r2.log"; then
  cat "$work/r.log" "$work/r2.log"; echo "FAIL: the resume did not start from the interrupted run's attempts ($saved of 9)"; exit 1
fi
"$py" "$here/compare_datasets.py" "$work/one.h5" "$work/r.h5" || exit 1
ls "$work" | grep -c "r.h5.rank" > /dev/null && { echo "FAIL: rank files left after the resume"; ls "$work"; exit 1; }
echo "ok: MPI collection interrupted after $saved of 9 attempts (mpirun exit $rc), resumed without MPI, equals the one-process collection"

// MPI for dsrun: active only when dsrun was started by mpirun/mpiexec (OpenMPI, MPICH or PMIx
// environment variables); a plain `dsrun` never initialises MPI. Without MPI support compiled
// in, a run under mpirun is refused with a clear message instead of every rank doing all work.
#pragma once

namespace dsrun {

struct Mpi {
  int rank = 0;
  int size = 1;
  bool active = false;
};

/// True when the environment says we were launched as one of several MPI ranks.
bool launched_by_mpirun();
/// Initialises MPI when launched_by_mpirun(); returns {0, 1, false} otherwise.
Mpi mpi_start();
/// Collective: true when every rank passes ok = true. No-op (returns ok) when inactive.
bool mpi_all(const Mpi& m, bool ok);
void mpi_barrier(const Mpi& m);
void mpi_stop(const Mpi& m);

}  // namespace dsrun

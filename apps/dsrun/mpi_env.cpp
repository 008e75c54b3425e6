#include "mpi_env.hpp"

#include <cstdlib>
#include <stdexcept>

#ifdef DS_HAVE_MPI
#define OMPI_SKIP_MPICXX 1
#define MPICH_SKIP_MPICXX 1
#include <mpi.h>
#endif

namespace dsrun {

bool launched_by_mpirun() {
  for (const char* var : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_SIZE", "MPI_LOCALNRANKS"}) {
    const char* v = std::getenv(var);
    if (v != nullptr && std::atoi(v) > 1) return true;
  }
  return false;
}

#ifdef DS_HAVE_MPI
Mpi mpi_start() {
  Mpi m;
  if (!launched_by_mpirun()) return m;
  int init = 0;
  MPI_Initialized(&init);
  if (!init) MPI_Init(nullptr, nullptr);
  MPI_Comm_rank(MPI_COMM_WORLD, &m.rank);
  MPI_Comm_size(MPI_COMM_WORLD, &m.size);
  m.active = m.size > 1;
  return m;
}

bool mpi_all(const Mpi& m, bool ok) {
  if (!m.active) return ok;
  int mine = ok ? 1 : 0, all = 0;
  MPI_Allreduce(&mine, &all, 1, MPI_INT, MPI_MIN, MPI_COMM_WORLD);
  return all == 1;
}

void mpi_barrier(const Mpi& m) {
  if (m.active) MPI_Barrier(MPI_COMM_WORLD);
}

void mpi_stop(const Mpi& m) {
  int init = 0, fin = 0;
  MPI_Initialized(&init);
  MPI_Finalized(&fin);
  if (m.active && init && !fin) MPI_Finalize();
}
#else
Mpi mpi_start() {
  if (launched_by_mpirun())
    throw std::runtime_error(
        "started by mpirun, but this dsrun was built without MPI (install libopenmpi-dev and "
        "rebuild); use --shard i/N instead");
  return {};
}
bool mpi_all(const Mpi&, bool ok) {
  return ok;
}
void mpi_barrier(const Mpi&) {}
void mpi_stop(const Mpi&) {}
#endif

}  // namespace dsrun

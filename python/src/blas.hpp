// OpenBLAS threads during solves, as dsrun has them. dsrun sets OPENBLAS_NUM_THREADS=1 (unless the
// user set it) before anything loads OpenBLAS: parallelism is across worker processes, and MUMPS
// (Ipopt's linear solver) calls BLAS, whose multi-threaded kernels round differently, so the
// iterates of a solve depend on the thread count. In Python numpy has loaded OpenBLAS with its
// own thread count long before; these set the thread count of the loaded OpenBLAS at run time
// (openblas_set_num_threads), so that solves from Python follow dsrun's iterates exactly.
#pragma once

namespace dspy {

/// Records the user's OPENBLAS_NUM_THREADS (at module import), the count solves use (1 if unset).
void init_blas_threads();
/// In a forked worker: sets its OpenBLAS to the solves' count, once per process.
void blas_threads_in_worker();

/// While it lives, the process's OpenBLAS uses the solves' thread count (restored after; nested
/// and concurrent guards share one setting).
class SolveBlasThreads {
 public:
  SolveBlasThreads();
  ~SolveBlasThreads();
  SolveBlasThreads(const SolveBlasThreads&) = delete;
  SolveBlasThreads& operator=(const SolveBlasThreads&) = delete;
};

}  // namespace dspy

// diffusolve/pipeline.hpp — solves in parallel worker processes.
//
// Ipopt 3.11 + MUMPS crashes when two solves run in threads of one process, and a plugin may
// crash or hang. So every solve runs in a forked worker process: a crash (signal) or a solve that
// exceeds the hard cut-off is recorded for that job only (kCrashed / kTimedOut), the worker is
// replaced, and the other jobs carry on. Results come back in job order, so for a given seed they
// are identical whatever the number of workers (only timings differ).
//
// Example:
//   ds::WorkerPool pool([&](const ds::Job& j) { return ds::solve_job(task, solver, j, ctx, vo); },
//                       {.workers = 2, .hard_timeout_s = 30});
//   std::vector<ds::JobResult> out = pool.run(jobs, [](const ds::JobResult&, std::size_t) {});
#pragma once

#include <atomic>
#include <cstddef>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "diffusolve/solver.hpp"
#include "diffusolve/task.hpp"
#include "diffusolve/verify.hpp"

namespace ds {

/// One initial guess to refine.
struct Job {
  int index = 0;      ///< position in the run (results are returned in this order)
  int condition = 0;  ///< index of the condition y
  Vec y;
  Vec x0;
};

struct JobResult {
  int index = 0;
  SolveResult result;
  Verification raw;    ///< verification of the initial guess x0 (raw-sample violation)
  Verification final;  ///< verification of the solver's final point
  std::map<std::string, double> diagnostics;  ///< task diagnostics of the final point
  std::string error;  ///< what went wrong outside the solver (exception text, signal, ...)
};

/// Refines one job in the calling process: verify x0, solve, verify x*, diagnostics. Exceptions
/// from the task or solver become status kError with the message kept.
JobResult solve_job(const Task& task, const Solver& solver, const Job& job, const SolveContext& ctx,
                    const VerifyOptions& verify_options);

struct PoolOptions {
  int workers = 0;              ///< number of worker processes; <= 0: number of cores
  double hard_timeout_s = 0.0;  ///< kill a worker whose solve runs longer; 0 = no cut-off
  bool in_process = false;      ///< run in the calling process (debugging; no crash isolation)
  /// When set and it becomes true (e.g. from a SIGINT handler), run() kills the workers and
  /// returns early: jobs in flight are dropped (on_result is not called for them) and the
  /// results of jobs not done have index -1.
  const std::atomic<bool>* cancel = nullptr;
};

class WorkerPool {
 public:
  using SolveFn = std::function<JobResult(const Job&)>;
  using ResultFn = std::function<void(const JobResult&, std::size_t done)>;

  WorkerPool(SolveFn fn, PoolOptions options);
  /// Runs every job and returns the results in job order. on_result is called in the calling
  /// process as each result arrives (completion order), with the number done so far. Workers
  /// ignore SIGINT/SIGTERM (the caller decides, via PoolOptions::cancel) and die with the caller.
  std::vector<JobResult> run(const std::vector<Job>& jobs, const ResultFn& on_result);

  int workers() const { return workers_; }

 private:
  SolveFn fn_;
  PoolOptions options_;
  int workers_;
};

/// Number of cores available to this process.
int available_cores();

}  // namespace ds

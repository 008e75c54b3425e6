// diffusolve/experiment.hpp — generate -> solve -> verify over a set of conditions, and the
// protocol's summary (docs/protocol.md). This is what `dsrun` runs; benchmarks reuse it.
//
// Samples are spread over the conditions round-robin: with C conditions and N samples, condition
// c gets N / C samples (the first N % C conditions one more). The guesses of condition c are
// generator.generate(task, y_c, count_c, derive_seed(seed, c)): independent of the worker count.
//
// Example:
//   ds::ExperimentRequest req;
//   req.conditions = task.test_conditions();
//   req.samples = 600;
//   ds::ExperimentResult res = ds::run_experiment(task, generator, solver, req, nullptr);
//   std::cout << res.summary.feasible_optimal_ratio << "\n";
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "diffusolve/generator.hpp"
#include "diffusolve/metrics.hpp"
#include "diffusolve/pipeline.hpp"

namespace ds {

struct ExperimentRequest {
  std::vector<Vec> conditions;
  int samples = 60;  ///< total initial guesses over all conditions
  std::uint64_t seed = 1;
  SolveContext context;  ///< per-solve time limit and hint (hint filled from generator)
  VerifyOptions verify;
  PoolOptions pool;
  /// Distinct solutions: "the same solution" (SolutionMetric over the task's variable box) at
  /// this fraction of each variable's range.
  double distinct_tol = kSameSolutionTol;
  /// false: the raw samples are only verified (raw violation and feasible ratio, the paper's
  /// Table 3), nothing is solved; records get status kNotSolved.
  bool solve = true;
};

struct ExperimentRecord;
/// Called in the calling process as each record completes (completion order), e.g. to stream
/// records to disk so that nothing computed is lost if the run is interrupted.
using RecordFn = std::function<void(const ExperimentRecord&)>;

/// One solve's record (one line of records.jsonl).
struct ExperimentRecord {
  int index = 0;
  int condition = 0;
  int sample = 0;              ///< index within its condition
  double sample_time_s = 0.0;  ///< generator time per guess of its condition
  bool success = false;        ///< converged AND verified feasible
  Vec y;                       ///< the condition
  Vec x0;
  JobResult job;
};

struct ConditionSummary {
  int condition = 0;
  Vec y;
  int samples = 0;
  int successes = 0;
  int distinct_solutions = 0;
  double best_objective = 0.0;  ///< NaN when no success
  double vendi_samples = 0.0;
  double vendi_solutions = 0.0;
};

/// One kind of failure: the unsuccessful solves with the same status and cause.
struct FailureCause {
  std::string status;  ///< status name ("crashed", "timed_out", "numerical_error", ...)
  std::string cause;   ///< the framework's error text, else the solver's message (<= 160 chars)
  int count = 0;
  int first_index = 0;  ///< index of the first such record
};

struct ExperimentSummary {
  int samples = 0;
  int successes = 0;
  double feasible_optimal_ratio = 0.0;  ///< successes / samples
  Stats time_s;                         ///< sampling + solving, over successful solves
  Stats solve_time_s;                   ///< solving only, over successful solves
  Stats iterations;                     ///< over successful solves
  double best_objective = 0.0;          ///< NaN when no success
  double vendi_samples = 0.0;    ///< mean over conditions of the Vendi score of the raw samples
  double vendi_solutions = 0.0;  ///< mean over conditions with a success, distinct solutions
  Stats violation_raw;           ///< V of the raw samples
  double feasible_ratio_raw = 0.0;
  std::map<std::string, int> status_counts;  ///< solver status name -> count
  int converged_infeasible = 0;              ///< solver claimed convergence but verification failed
  std::vector<FailureCause> failures;        ///< unsuccessful solves by cause, most frequent first
  double wall_time_s = 0.0;                  ///< whole run
  double sampling_time_s = 0.0;  ///< the generator's wall time for all samples (all conditions)
  std::vector<ConditionSummary> conditions;
};

struct ExperimentResult {
  std::vector<ExperimentRecord> records;
  ExperimentSummary summary;
};

using ProgressFn = std::function<void(std::size_t done, std::size_t total, int successes)>;

ExperimentResult run_experiment(const Task& task, Generator& generator, const Solver& solver,
                                const ExperimentRequest& request, const ProgressFn& progress,
                                const RecordFn& on_record = nullptr);

/// The first half of run_experiment: the guesses, generated in the calling process (the
/// generator is prepared first), as one Job and one record (not solved yet) per guess, in job
/// order. `dsrun bench` plans many cells and runs their jobs in one WorkerPool, so that no core
/// idles while a cell's last solves finish.
struct ExperimentPlan {
  std::vector<Job> jobs;
  std::vector<ExperimentRecord> records;
  SolveContext context;          ///< request.context with the generator's start hint
  std::vector<StartHint> hints;  ///< per job (by index): its guess's Generator::hint_of_row
  /// `context` with job j's own start hint: a mixture's dm guesses get the dm's.
  SolveContext context_of(const Job& j) const {
    SolveContext c = context;
    if (j.index >= 0 && static_cast<std::size_t>(j.index) < hints.size())
      c.hint = hints[static_cast<std::size_t>(j.index)];
    return c;
  }
};
ExperimentPlan plan_experiment(const Task& task, Generator& generator,
                               const ExperimentRequest& request);

/// What run_experiment's workers do with one job: solve and verify it, or (request.solve false)
/// only verify the guess.
JobResult run_job(const Task& task, const Solver& solver, const Job& job, const SolveContext& ctx,
                  const ExperimentRequest& request);

/// Summary statistics from records (also used to re-summarise saved records). Distinct
/// solutions are counted with `same` -- pass solution_metric(task's lower, upper), the one
/// definition. The Vendi scores use `kernel` -- pass vendi_kernel(task's lower, upper), the
/// protocol's; nullptr: the unit kernel exp(-||x - x'||) on raw x.
ExperimentSummary summarise(const std::vector<ExperimentRecord>& records,
                            const std::vector<Vec>& conditions, const SolutionMetric& same,
                            const VendiKernel* kernel = nullptr);

}  // namespace ds

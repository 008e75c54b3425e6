// diffusolve/experiment/run_sweep.hpp — a whole benchmark sweep, as `dsrun bench` runs it: every
// plugin and model loaded and checked once, the cells planned, done cells read back (resume),
// the rest run in one pool of worker processes per task, the oracle row from the uniform cells'
// verified optima, and the report (report.json, then report.md, tables and figures).
//
// A distributed sweep deals the cells round robin to ranks (SweepRanks, e.g. MPI); rank 0
// writes the oracle references and the report. What a command line prints is up to its
// SweepEvents; nothing is printed here.
//
// Example (a sweep of two generators on two_car, 3 seeds, written to "out"):
//   ds::Sweep sweep = ds::load_sweep("quick");
//   sweep.tasks = {"two_car"};
//   sweep.generators = {"uniform", "dm"};
//   ds::SweepRunSettings s;
//   s.out = "out";
//   ds::SweepOutcome o = ds::run_sweep(sweep, s);   // out/report.md, out/report.json, ...
#pragma once

#include <cstddef>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "diffusolve/experiment/bench.hpp"
#include "diffusolve/experiment/sweep.hpp"
#include "diffusolve/verify.hpp"

namespace ds {

/// How a sweep runs, beyond what the sweep itself says.
struct SweepRunSettings {
  std::string out = "bench-report";  ///< DIR: cells, oracle references, report
  /// NAME=VALUE for every task of the sweep (after the sweep's task_options).
  std::vector<std::string> task_options;
  /// NAME=VALUE applied to every solver (generator) of the sweep that has an option NAME; one
  /// that no plugin has is refused.
  std::vector<std::string> solver_options, generator_options;
  double feas_tol = kDefaultFeasTol;  ///< verification: the largest constraint violation accepted
  bool in_process = false;  ///< solve in this process (debugging; one worker, no isolation)
  /// A worker whose solve runs longer is killed (s; 0: never); unset: default_hard_timeout of
  /// the cell's time limit.
  std::optional<double> hard_timeout_s;
  bool report_only = false;  ///< run no cell: report the cells already in DIR
  std::string command_line;  ///< recorded in the report's provenance
};

/// The ranks of a distributed sweep. The defaults are one process.
struct SweepRanks {
  int rank = 0, size = 1;
  std::function<void()> barrier;     ///< collective: every rank waits for all (size > 1)
  std::function<bool(bool ok)> all;  ///< collective: true when every rank passes true
};

/// Guesses of this rank's cells: done (resumed ones included), in all, successes, and how many
/// of the done ones were found done on disk (not run now: excluded from a rate).
struct SweepProgress {
  std::size_t done = 0, total = 0, resumed = 0;
  int successes = 0;
};

/// What a command line may show while a sweep runs; every callback is optional.
struct SweepEvents {
  /// Once, when the plugins are loaded and the cells planned (before any cell runs).
  std::function<void(const std::vector<BenchCell>& cells, const std::vector<BenchTask>& tasks,
                     int workers)>
      planned;
  /// Before one task's cells of a phase (the oracle cells are the second phase) run.
  std::function<void(const std::string& task, std::size_t cells, std::size_t guesses,
                     double hard_timeout_s)>
      group;
  std::function<void(const PendingCell& cell)> cell_done;
  std::function<void(const SweepProgress& progress)> progress;
};

struct SweepOutcome {
  int cells = 0, cells_run = 0, cells_resumed = 0, cells_missing = 0;
  int workers = 1;        ///< worker processes per cell
  double wall_s = 0.0;    ///< this call
  bool reported = false;  ///< this rank wrote DIR/report.*
};

/// Runs (or resumes) the sweep into settings.out. Throws InvalidInput naming the plugin, option
/// or sweep key when anything is refused; that happens before DIR is created or any cell runs.
/// On several ranks a failure on one stops all of them.
SweepOutcome run_sweep(const Sweep& sweep, const SweepRunSettings& settings,
                       const SweepEvents& events = {}, const SweepRanks& ranks = {});

}  // namespace ds

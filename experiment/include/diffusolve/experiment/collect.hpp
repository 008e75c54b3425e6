// diffusolve/experiment/collect.hpp — multi-start data collection (the paper's first stage) into
// an HDF5 dataset, resumable, sharded and MPI-ready (`dsrun collect`).
//
// Work: C conditions x M guesses; attempt `job` = c * M + g solves guess g of condition c, where
// the guesses of condition c are generator.generate(task, y_c, M, derive_seed(seed, c)) and the
// sampled conditions come from sampled_conditions(task, seed, C). Everything is a function of
// the settings, so any subset of the jobs can run anywhere (shards, MPI ranks, resumed runs) and
// the union equals a one-process run.
//
// Nothing is lost: each completed attempt is appended to FILE.journal (one framed write, CRC)
// before anything else happens; every checkpoint_s seconds the journal is folded into FILE
// (atomic rename) and reset. Running the same collection again reads FILE and the journal, skips
// every recorded job and continues. Another collection on the same FILE is refused.
//
// Example:
//   ds::CollectSettings s;
//   s.conditions = ds::sampled_conditions(*plugins.task, 1, 100);
//   s.guesses = 20;
//   s.out = "two_car.h5";
//   ds::CollectReport r = ds::collect(plugins, s);   // rerun to continue after a stop
//   std::cout << r.verified << " verified optima in " << r.out_file << "\n";
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "diffusolve/dataset.hpp"
#include "diffusolve/experiment/run.hpp"
#include "diffusolve/verify.hpp"

namespace ds {

/// One share of a collection's jobs: job j is this shard's when j % count == index.
struct Shard {
  int index = 0, count = 1;
};
/// "i/N" with 0 <= i < N (e.g. "3/16"); "" is the whole collection. InvalidInput names --shard.
Shard parse_shard(const std::string& text);

/// `count` conditions drawn with task.sample_condition from the collection stream of `seed`.
std::vector<Vec> sampled_conditions(const Task& task, std::uint64_t seed, int count);

struct CollectSettings {
  std::vector<Vec> conditions;  ///< the conditions (sampled, explicit or the task's grid)
  int guesses = 100;            ///< guesses per condition (>= 1)
  std::uint64_t seed = 1;
  double time_limit_s = 0.0;          ///< per solve (0: none)
  double hard_timeout_s = 0.0;        ///< a worker whose solve runs longer is killed (0: never)
  double feas_tol = kDefaultFeasTol;  ///< verification: the largest constraint violation accepted
  int workers = 0;                    ///< worker processes per rank; 0: every core
  bool in_process = false;            ///< solve in this process (debugging)
  std::string out;                    ///< FILE, the dataset
  Shard shard;                        ///< the user's share (--shard i/N)
  int rank = 0, ranks = 1;            ///< MPI: this rank's share of the shard, in its own rank file
  double checkpoint_s = 60.0;         ///< fold the journal into the file this often (s; > 0)
  /// The order the jobs run in (not what they are: the same attempts in the end, and a stopped
  /// collection may resume in another order). 0: condition by condition; k > 0: rounds of k
  /// guesses of every condition, so that a partial collection covers every condition evenly
  /// (e.g. cr3bp's 12 thrusts over many sessions). The guesses of the conditions in flight stay
  /// in memory (conditions x guesses x n doubles).
  int interleave = 0;
  std::string command_line;  ///< provenance (DatasetInfo::command)
  /// Set (e.g. by a signal handler) to stop: the running solves are abandoned, what is done is
  /// saved, and the report says interrupted.
  const std::atomic<bool>* stop = nullptr;
};

/// Checks out, guesses, checkpoint_s, shard and ranks (InvalidInput naming the dsrun flag).
void check(const CollectSettings& settings);

/// What a collection did, and where its time went.
struct CollectReport {
  std::string key;               ///< the collection key (SHA-256 of everything that determines it)
  std::string out_file;          ///< the file this process wrote (FILE, or FILE.rank<r>-of-<R>)
  DatasetInfo info;              ///< the dataset's header as written
  std::size_t recovered = 0;     ///< attempts found recorded by earlier runs
  std::size_t new_attempts = 0;  ///< attempts run now
  std::uint64_t share_jobs = 0, share_done = 0;  ///< this process's jobs, and those recorded
  std::size_t attempts = 0, verified = 0;        ///< in the file now
  bool complete = false, interrupted = false;
  int workers = 1;
  /// This run's failures by status name: (count, first cause).
  std::map<std::string, std::pair<int, std::string>> failures;
  /// Per mixture component (one entry for a single generator): (attempts, verified) in the file.
  std::vector<std::pair<std::size_t, std::size_t>> by_proposer;
  double wall_s = 0, sampling_s = 0, pool_s = 0, journal_s = 0, checkpoint_s = 0;
  double solve_s = 0;               ///< the solvers' own wall times, summed
  double checkpoint_in_pool_s = 0;  ///< checkpoints taken inside the pool's result callback
};

/// Called once the earlier attempts are recovered, before anything is solved (a header line).
using CollectStartFn = std::function<void(const CollectReport&)>;

/// Runs (or continues) the collection of `plugins` (its generator prepared here). Throws
/// InvalidInput for bad settings or a FILE of another collection before anything runs; a failure
/// during the run is thrown after what was done is saved, with the file named.
CollectReport collect(const Plugins& plugins, const CollectSettings& settings,
                      const ProgressFn& progress = nullptr,
                      const CollectStartFn& on_start = nullptr);

/// MPI: rank 0 merges the rank files of a collection whose ranks all completed into FILE and
/// removes the rank files of earlier runs it adopted. Returns the merged dataset.
Dataset merge_rank_files(const CollectReport& report, const CollectSettings& settings,
                         const std::vector<Vec>& conditions);
/// MPI: each rank removes its journal and rank file once the merge is done.
void remove_rank_file(const CollectReport& report);

}  // namespace ds

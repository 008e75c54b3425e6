// diffusolve/experiment/datasets.hpp — transforming collections into training sets and
// comparing them (`dsrun data merge | filter | compare`).
//
// Example:
//   ds::Dataset d = ds::read_dataset("two_car.h5");
//   ds::FilterOptions f;
//   f.max_objective = task.spec().objective_threshold;   // the training filter J <= threshold
//   ds::FilterCounts counts;
//   ds::Dataset train = ds::filter_dataset(std::move(d), f, &counts);
//   ds::write_dataset("train.h5", train, {.float32 = true});
//   nlohmann::json c = ds::compare_collections(base, other, ds::kSameSolutionTol);
#pragma once

#include <cstddef>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "diffusolve/dataset.hpp"
#include "diffusolve/metrics.hpp"

namespace ds {

/// Merges dataset files: shards of one collection (the same collection key; attempts of a job
/// kept once, sorted by job) or, with `concat`, different collections of one task (conditions
/// appended, jobs renumbered). Throws InvalidInput naming the file that does not fit.
Dataset merge_datasets(const std::vector<std::string>& inputs, bool concat);

/// Removes the optima of a condition that are the same solution as a better one (lower J) of
/// that condition ("the same solution": SolutionMetric). `attempts` ends sorted by job; returns
/// how many were removed.
std::size_t dedupe_optima(std::vector<Attempt>& attempts, const SolutionMetric& same);

struct FilterOptions {
  double max_objective = 0.0;  ///< keep J <= this (the task's objective_threshold)
  bool all_attempts = false;   ///< keep unverified attempts too
  bool dedupe = true;          ///< remove the same solution found twice in a condition
  double dedupe_tol = kSameSolutionTol;
};
struct FilterCounts {
  std::size_t in = 0, verified = 0, below_threshold = 0, duplicates = 0;
};
/// A training set from a collection: kind "training", the filter described in info.filter.
Dataset filter_dataset(Dataset d, const FilterOptions& options, FilterCounts* counts = nullptr);

/// Two collections of one task, per common condition: distinct verified optima (de-duplicated
/// at dedupe_tol), their Vendi score (the protocol's kernel), the best J; then where OTHER lost
/// a mode (best J worse, fewer distinct optima, no optimum at all) or gained one. The JSON is
/// what `dsrun data compare --json` writes ("base", "other", "conditions_compared",
/// "other_best_j_worse", ...). Throws InvalidInput when they share no condition or n differs.
nlohmann::json compare_collections(const Dataset& base, const Dataset& other, double dedupe_tol,
                                   const std::string& base_name = "base",
                                   const std::string& other_name = "other");

/// What `dsrun data info` says of a collection or training set: attempts and verified optima,
/// by status, by condition and by the generator that proposed them, the verified objectives,
/// solver time and throughput.
struct DatasetDescription {
  std::size_t attempts = 0, verified = 0, distinct_jobs = 0;
  std::map<int, int> status;                ///< SolveStatus -> attempts
  std::vector<double> verified_objectives;  ///< J of every verified attempt
  std::vector<int> attempts_per_condition, verified_per_condition;
  std::vector<double> success_ratios;  ///< verified / attempts of each condition with attempts
  int conditions_without_success = 0;
  double objective_threshold = 0.0;  ///< NaN: unknown (the task could not be loaded)
  std::size_t under_threshold = 0;
  double solver_time_s = 0.0;  ///< sum of the solves' wall times (core-seconds)
  /// The proposing generators (a mixture's components, else the one generator) and per each:
  /// attempts, verified, solver time.
  std::vector<std::string> proposers;
  std::vector<std::size_t> proposer_attempts, proposer_verified;
  std::vector<double> proposer_time_s;
  /// Verified optima per hour of solver time (NaN without solver time).
  double verified_per_solver_core_hour() const;
};
/// threshold: the task's objective_threshold (NaN when unknown).
DatasetDescription describe_dataset(const Dataset& d, double threshold);
/// The JSON of `dsrun data info --json`: the description with the file's provenance.
nlohmann::json dataset_info_json(const Dataset& d, const DatasetDescription& desc,
                                 const std::string& path);

}  // namespace ds

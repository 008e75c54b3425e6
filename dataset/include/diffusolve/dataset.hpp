// diffusolve/dataset.hpp — solution datasets: what `dsrun collect` writes, what the optimal-uniform
// generator samples and what `dsrun train` learns from.
//
// A dataset is one HDF5 file (schema "diffusolve-dataset", version 1, documented in
// dataset/README.md). It holds the collection's conditions y (C x k), and one row per solve
// attempt: which condition and which guess, the solver's final point x (n values), objective J,
// maximum constraint violation, solver status, iterations, wall time, and whether core's own
// verification accepted it (a "verified local optimum"). Attributes carry the task, dimensions,
// bounds, seed, git revision, solver, generator and all options: everything needed to reproduce
// it. Readers check the schema, the dimensions and (optionally) the task, and every problem is an
// InvalidInput that names the file and what was expected.
//
// Every file carries an integrity seal in its HDF5 user block (seal.hpp): readers verify it before
// HDF5 parses anything, so a truncated or damaged file is refused, never parsed.
//
// Writes are atomic: write_dataset writes FILE.tmp-PID, flushes it to disk and renames it over
// FILE, so FILE is always either the old or the new complete dataset, never a torn one.
//
// Example:
//   ds::Dataset d = ds::read_dataset("data/two_car.h5", "two_car");
//   for (const ds::Attempt& a : d.attempts)
//     if (a.verified) use(a.x, d.conditions[a.condition]);
//
// From Python (Debian's python3-h5py):
//   f = h5py.File("data/two_car.h5"); x = f["attempts/x"][:]; ok = f["attempts/verified"][:] == 1
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "diffusolve/types.hpp"

namespace ds {

inline constexpr int kDatasetSchemaVersion = 1;

/// File-level attributes. Strings holding options are JSON objects as text.
struct DatasetInfo {
  std::string task;                      ///< task name (spec().name)
  int num_variables = 0;                 ///< n
  int num_conditions = 0;                ///< k (dimension of y)
  Vec lower, upper;                      ///< box of x (size n)
  Vec condition_lower, condition_upper;  ///< box of y (size k)
  std::string kind = "collection";       ///< "collection" (every attempt) or "training" (filtered)
  std::uint64_t seed = 0;                ///< collection seed (guesses and sampled conditions)
  int guesses_per_condition = 0;         ///< M: attempt job = condition * M + guess
  std::string solver, generator;
  std::string solver_options = "{}", task_options = "{}", generator_options = "{}";
  std::string collection_key;  ///< hash of everything that determines the attempts (resume, merge)
  std::string git_revision, created_utc, command, machine;
  std::string filter;                    ///< description of the filter that made a training set
  std::string source_sha256;             ///< training sets: hash of the collection they came from
  int shard_index = 0, shard_count = 1;  ///< which share of the jobs this file holds
  double time_limit_s = 0.0, feas_tol = 0.0;
};

/// One solve attempt.
struct Attempt {
  std::uint64_t job = 0;         ///< condition * guesses_per_condition + guess (unique per file)
  std::int32_t condition = 0;    ///< row of Dataset::conditions
  std::int32_t guess = 0;        ///< index of the guess within its condition
  std::uint64_t guess_seed = 0;  ///< generator seed of the condition (the guess is row `guess`)
  double objective = 0.0;        ///< J at x (NaN when not evaluated)
  double max_violation = 0.0;    ///< max constraint / bound violation at x
  std::int8_t status = 0;        ///< ds::SolveStatus
  std::int32_t iterations = 0;
  double time_s = 0.0;    ///< solver wall time
  bool verified = false;  ///< converged AND core's verification accepted x
  Vec x;                  ///< final point (size n)
  /// Which component of a mixture generator proposed the guess (DatasetInfo::generator
  /// "uniform:0.3,dm:0.7": 0 = uniform, 1 = dm); 0 for a single generator. Dataset
  /// "attempts/proposer"; files without it read as 0.
  std::int8_t proposer = 0;
};

struct Dataset {
  DatasetInfo info;
  std::vector<Vec> conditions;
  std::vector<Attempt> attempts;  ///< sorted by job when written by dsrun

  std::size_t verified_count() const;
};

struct WriteOptions {
  bool float32 = false;  ///< store x as float32 (shipped banks and training sets); else float64
  int compression = 4;   ///< deflate level 0..9 (0 = none); chunked with shuffle filter
};

/// Reads a dataset. expected_task (if not empty) must equal the file's task. Throws InvalidInput
/// naming `path` for a missing, corrupt, truncated or foreign file, an unknown schema version,
/// or inconsistent dimensions.
Dataset read_dataset(const std::string& path, const std::string& expected_task = {});
/// Reads a dataset that has no integrity seal (seal.hpp), trusting it: only for `dsrun data seal`,
/// which rewrites such a file sealed. Every other reader refuses unsealed files.
Dataset read_dataset_unsealed(const std::string& path);
/// Reads only the attributes (fast; same checks on the attributes).
DatasetInfo read_dataset_info(const std::string& path);
/// Writes atomically (temporary file + fsync + rename). Throws InvalidInput when it cannot.
void write_dataset(const std::string& path, const Dataset& d, const WriteOptions& options = {});

/// Throws InvalidInput unless `d` fits the task's name and dimensions (what: the file's name).
void check_dataset_dims(const DatasetInfo& d, const std::string& task, int n, int k,
                        const std::string& what);

}  // namespace ds

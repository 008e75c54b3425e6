// diffusolve/experiment/records.hpp — the record schema: one reader and one writer for what an
// experiment leaves on disk, used by `dsrun run`, `dsrun bench`, `dsrun collect` (its attempts,
// attempt_from_record), the library's programs and the `perturbed` generator.
//
// A records file (records.jsonl) holds one JSON object per line, one per solve:
//   {"schema": 1, "index": 0, "condition": 0, "sample": 0, "y": [...], "status": "converged",
//    "success": true, "feasible": true, "objective": 1.23, "max_violation": 0, "violation": 0,
//    "raw_violation": 4.5, "raw_feasible": false, "iterations": 31, "evaluations": 40,
//    "jacobian_evaluations": 32, "solve_time_s": 0.12, "sample_time_s": 0.001,
//    "solver_code": 0, "solver_message": "...", "error": "", "diagnostics": {...},
//    "x0": [...], "x": [...]}
// Units: times in seconds; violations are the task's constraint violation (docs/protocol.md);
// NaN is written as null. "schema" is kRecordSchemaVersion; a record without it is read as
// schema 1 (files written before the key existed), a newer schema is refused by name. Keys are
// what users script against: later schemas add keys, they never rename or drop one.
// summary.json (summary_json) and trajectories.jsonl (write_trajectories) are written here too.
//
// Example:
//   ds::RecordWriter out("run/records.jsonl");           // truncates; RecordFormat::kCsv too
//   ds::ExperimentResult res = ds::run_experiment(task, gen, solver, req, nullptr,
//                                                 [&](const ds::ExperimentRecord& r) {
//                                                 out.write(r); });
//   for (const ds::ExperimentRecord& r : ds::read_records("run/records.jsonl"))
//     if (r.success) use(r.y, r.job.result.x);
#pragma once

#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "diffusolve/dataset.hpp"
#include "diffusolve/experiment.hpp"
#include "diffusolve/loader.hpp"
#include "diffusolve/metrics.hpp"
#include "diffusolve/options.hpp"
#include "diffusolve/task.hpp"

namespace ds {

/// The record schema this diffusolve writes (the "schema" key of every record).
inline constexpr int kRecordSchemaVersion = 1;

/// One record as its JSON object (the line of records.jsonl, without the newline).
nlohmann::json record_json(const ExperimentRecord& r);
/// Inverse of record_json. Throws InvalidInput naming `where` (e.g. "FILE line 3") when the
/// object is not a record, a key is missing or has the wrong type, or the schema is newer.
ExperimentRecord record_from_json(const nlohmann::json& j, const std::string& where);
/// Every record of a records.jsonl file, in file order (empty lines skipped). Throws
/// InvalidInput naming the file and line.
std::vector<ExperimentRecord> read_records(const std::string& path);

/// Creates `dir` and its parents when missing; throws InvalidInput ("--out DIR: cannot create the
/// directory") when it is not a directory afterwards.
void make_output_dir(const std::string& dir);

/// records.jsonl (one JSON record per line) or records.csv (one row per solve: index, condition,
/// sample, status, success, feasible, objective, max_violation, violation, raw_violation,
/// iterations, solve_time_s, sample_time_s, solver_code, x as ';'-separated numbers).
enum class RecordFormat { kJsonl, kCsv };
/// "jsonl" or "csv"; anything else throws InvalidInput naming `flag`.
RecordFormat record_format_from_string(const std::string& text, const std::string& flag);

/// Streams records to a file as they complete, each flushed at once, so that an interrupted run
/// keeps every record it computed.
class RecordWriter {
 public:
  /// Opens `path` (truncated; `append` keeps what is there). Throws InvalidInput when the file
  /// cannot be written.
  explicit RecordWriter(std::string path, RecordFormat format = RecordFormat::kJsonl,
                        bool append = false);
  void write(const ExperimentRecord& r);
  /// Closes the file; throws InvalidInput when a write failed.
  void close();
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  RecordFormat format_;
  std::ofstream out_;
};

// ---- JSON of the core types (the keys of summary.json and the cells' keys)
nlohmann::json stats_json(const Stats& s);  ///< count, mean, std, q25, median, q75, min, max
nlohmann::json vec_json(const Vec& v);      ///< an array of numbers (NaN as null)
/// Inverse of vec_json for j[key]: empty when the key is missing or null. Throws InvalidInput
/// naming `where` and the key when it is not an array of numbers (null entries read as NaN).
Vec vec_from_json(const nlohmann::json& j, const char* key, const std::string& where);
nlohmann::json options_json(const OptionSet& o);  ///< NAME -> VALUE of every option
nlohmann::json machine_json();  ///< hostname, cpu, cores, memory_gib, os of this machine

/// The keys of summary.json that come from the experiment itself (no provenance).
nlohmann::json summary_json(const ExperimentSummary& s);
/// The failures of a run by cause (status, message, count), for a printed summary.
void print_failures(const ExperimentSummary& s, std::FILE* out = stdout);

/// Provenance of the loaded plugins: their paths and SHA-256 (a mixture's components each, comma-
/// separated as its path is; none for a path that is no file, e.g. a Python callable's), every
/// option's value, and the generator's own provenance (model or dataset hash).
nlohmann::json plugins_provenance(const Task& task, const Solver& solver,
                                  const Generator& generator, const PluginDescription& td,
                                  const PluginDescription& sd, const PluginDescription& gd);

// ---- A collection's attempts (diffusolve/dataset.hpp) in the record schema. `dsrun collect`
// makes each solve's record as `dsrun run` does and keeps its Attempt; `dsrun data export`
// writes a dataset's attempts back as records.

/// What a collection keeps of a record: its condition, guess (sample), status, objective, max
/// violation, iterations, solve time, success (as `verified`) and x (NaN of size n when the
/// record has no point of size n). job, guess_seed and proposer are the collection's own
/// bookkeeping (diffusolve/dataset.hpp), not record keys.
Attempt attempt_from_record(const ExperimentRecord& r, std::uint64_t job, std::uint64_t guess_seed,
                            int proposer, Eigen::Index n);
/// The record of an attempt of condition `y`: index = its job, condition, sample = its guess,
/// and what attempt_from_record keeps; feasible = max_violation <= feas_tol (the collection's
/// DatasetInfo::feas_tol). What a dataset does not store (x0, raw violation, evaluations,
/// sample time, messages, diagnostics) stays empty, NaN or 0.
ExperimentRecord record_from_attempt(const Attempt& a, const Vec& y, double feas_tol);

/// trajectories.jsonl: the header line (task, state names, paths, one scene per condition, the
/// variable box as lower / upper) and one line per solve with its x and the rollouts of its raw
/// sample and of the solver's point.
nlohmann::json trajectories_header(const Task& task, const std::vector<Vec>& conditions,
                                   const std::vector<ExperimentRecord>& records);
nlohmann::json trajectory_line(const Task& task, const std::vector<Vec>& conditions,
                               const ExperimentRecord& r);
void write_trajectories(const std::string& path, const Task& task,
                        const std::vector<Vec>& conditions,
                        const std::vector<ExperimentRecord>& records);

/// A trajectories.jsonl file in memory: the header line and the solve lines, in file order.
struct Trajectories {
  nlohmann::json header;
  std::vector<nlohmann::json> solves;
};
/// Writes the header and solve lines, one compact JSON per line (atomically).
void write_trajectories(const std::string& path, const Trajectories& t);
/// Reads a trajectories.jsonl file; throws InvalidInput naming the file (and the line) when it
/// cannot be read, a line is not JSON or there is no header line.
Trajectories read_trajectories(const std::string& path);

}  // namespace ds

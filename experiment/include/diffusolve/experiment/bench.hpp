// diffusolve/experiment/bench.hpp — the cells of a benchmark sweep: planning, keys, resume, and
// running many cells in one pool of worker processes (`dsrun bench`).
//
// A cell is one task x solver setting x generator x seed, run with the protocol of `dsrun run`.
// It lives in DIR/cells/<task>/<solver>/<generator>/seed-<seed>/: records.jsonl (streamed to
// records.jsonl.part while it runs) and summary.json. The cell is done when its summary.json
// carries the cell's key, the SHA-256 of everything its records depend on (coordinates, every
// option, the plugin binaries' hashes, the generator's model or data hash). An interrupted sweep
// therefore resumes where it stopped, and a changed sweep reruns only the cells it changed.
//
// Example:
//   std::vector<ds::BenchCell> cells = ds::plan_cells(sweep, tasks, "out", key_of);
//   for (ds::BenchCell& c : cells)
//     if (!ds::load_done_cell(c)) pending.push_back(c);   // resume: done cells are read back
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "diffusolve/experiment.hpp"
#include "diffusolve/experiment/records.hpp"
#include "diffusolve/experiment/sweep.hpp"
#include "diffusolve/generator.hpp"
#include "diffusolve/loader.hpp"
#include "diffusolve/solver.hpp"
#include "diffusolve/task.hpp"

namespace ds {

/// One cell of the sweep: a task x solver x generator x seed, run with the paper's protocol.
struct BenchCell {
  std::string task, solver, generator;  ///< generator == kOracle for the oracle row
  std::uint64_t seed = 1;
  int samples = 0;          ///< guesses asked for (the oracle: those of the covered conditions)
  double time_limit = 0.0;  ///< per-solve limit (s), 0 = none
  std::string dir;          ///< DIR/cells/<task>/<solver>/<generator>/seed-<seed>
  std::string key;          ///< SHA-256 of everything that determines the cell's result
  // Filled when the cell is done (run now or found on disk):
  bool done = false;
  std::string skipped;  ///< why the cell has no result (e.g. no reference optimum), else empty
  nlohmann::json summary;
  std::vector<ExperimentRecord> records;  ///< condition = index into the task's conditions
};

/// A task of the sweep, loaded once.
struct BenchTask {
  std::string name;
  std::shared_ptr<Task> task;
  PluginDescription info;
  std::vector<Vec> conditions;       ///< the task's protocol test conditions
  std::vector<std::string> solvers;  ///< resolved ("protocol" -> the task's solver)
  /// Labels of the sweep's baseline_solvers for this task (run with the uniform generator only).
  std::vector<std::string> baseline_solvers;
};

/// DIR/cells/<task>/<solver>/<generator>/seed-<seed>.
std::string cell_dir(const std::string& out, const BenchCell& c);

/// Every cell of a sweep, in run order: per task, each solver x (generators, then the oracle
/// when the sweep has one) x seed, then each baseline setting x uniform x seed (only when the
/// sweep runs uniform). Sets samples, time limit (the sweep's, else the task's protocol limit),
/// dir, and key = key_of(cell) for every cell but the oracle's (its key needs the reference).
std::vector<BenchCell> plan_cells(const Sweep& sweep, const std::vector<BenchTask>& tasks,
                                  const std::string& out,
                                  const std::function<std::string(const BenchCell&)>& key_of);

/// The key material of a cell: its coordinates, conditions, every plugin option, the generator's
/// provenance, the verification tolerance and the SHA-256 of the task, solver and generator
/// binaries (hashed once per path and process).
nlohmann::json cell_key_json(const BenchCell& c, const BenchTask& t, const Solver& solver,
                             const PluginDescription& solver_info, const Generator& generator,
                             const PluginDescription& generator_info, double feas_tol);
/// SHA-256 (hex) of the key material.
std::string cell_key(const nlohmann::json& key_json);

/// Resume: true when DIR/.../summary.json holds the cell's key (and, unless the cell was
/// skipped, records.jsonl is there); the summary and records are then read back and the cell is
/// done. An unreadable or stale summary means the cell runs again (false).
bool load_done_cell(BenchCell& c);

/// Marks a cell done without a result (its summary.json says why).
void write_skipped_cell(BenchCell& c, const std::string& why);

/// The oracle's reference optima of a task: the verified records of its uniform cells on the
/// task's own solvers (every cell of the task when the sweep has no uniform row), one JSON line
/// each, cell by cell in record-index order. Written by the one record writer, so cells read
/// back give the same text as cells run now (and the oracle cells' keys do not depend on which).
std::string oracle_reference_text(const BenchTask& t, const std::vector<BenchCell>& cells);

/// Guesses of an oracle cell: as many per covered condition as the other cells gave it when
/// `per_cell` guesses are spread round-robin over `conditions` conditions.
int oracle_cell_samples(int per_cell, int conditions, const std::vector<int>& covered);

/// A generator prepared once (its model loaded) and shared by many cells: prepare() is free.
class PreparedGenerator final : public Generator {
 public:
  explicit PreparedGenerator(Generator& g) : g_(g) { options_ = g.options(); }
  std::string name() const override { return g_.name(); }
  void prepare(const Task&) override {}
  Mat generate(const Task& t, const Vec& y, int count, std::uint64_t seed) override {
    return g_.generate(t, y, count, seed);
  }
  StartHint hint() const override { return g_.hint(); }
  StartHint hint_of_row(int count, int row) const override { return g_.hint_of_row(count, row); }

 protected:
  std::vector<Mat> compute_rows(const Task& t, const std::vector<GuessRequest>& r) override {
    return g_.generate_many(t, r);
  }

  std::string provenance() const override { return g_.provenance(); }

 private:
  Generator& g_;
};

/// A cell about to run: its guesses (planned in this process) and where its results go.
struct PendingCell {
  BenchCell* cell = nullptr;
  const BenchTask* task = nullptr;
  const Solver* solver = nullptr;
  const PluginDescription *solver_info = nullptr, *generator_info = nullptr;
  Generator* generator = nullptr;
  std::vector<int> condition_map;  ///< the request's condition index -> the task's
  ExperimentRequest req;
  ExperimentPlan plan;
  // Filled while it runs:
  std::size_t offset = 0;  ///< index of its first job in the pool
  std::size_t done = 0;
  int successes = 0;
  std::optional<RecordWriter> part;  ///< DIR/.../records.jsonl.part, opened at the first result
};

/// Runs cells in one pool of `workers` worker processes (in_process: none, for debugging): the
/// next cell's solves start while the last ones of the previous cell still run, so no core idles
/// between cells. Each record streams to the cell's records.jsonl.part as it arrives; when a
/// cell's last result is in, records.jsonl.part becomes records.jsonl and summary.json (with the
/// key and the provenance) is written atomically: the marker that the cell is done. on_result is
/// called per record (1 for a success), on_done per finished cell.
void run_cells(std::vector<std::unique_ptr<PendingCell>>& cells, int workers, bool in_process,
               double hard_timeout_s, const std::function<void(const PendingCell&)>& on_done,
               const std::function<void(int)>& on_result);

}  // namespace ds

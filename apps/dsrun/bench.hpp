// `dsrun bench` internals shared by the sweep runner (bench.cpp) and the report (bench_report.cpp).
#pragma once

#include <cstdint>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "common.hpp"
#include "diffusolve/experiment.hpp"
#include "diffusolve/loader.hpp"
#include "diffusolve/task.hpp"
#include "diffusolve/experiment/sweep.hpp"

namespace dsrun {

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
  std::vector<ds::ExperimentRecord> records;  ///< condition = index into the task's conditions
};

struct BenchTask {
  std::string name;
  std::shared_ptr<ds::Task> task;
  ds::PluginDescription info;
  std::vector<ds::Vec> conditions;   ///< the task's protocol test conditions
  std::vector<std::string> solvers;  ///< resolved ("protocol" -> the task's solver)
  /// Labels of the sweep's baseline_solvers for this task (run with the uniform generator only).
  std::vector<std::string> baseline_solvers;
};

struct ReportInput {
  Sweep sweep;
  std::string out;  ///< DIR
  std::vector<BenchTask> tasks;
  std::vector<BenchCell> cells;
  nlohmann::json provenance;  ///< machine, git revision, command, timestamp, hashes
  int workers = 1;
  double invocation_wall_s = 0.0;
  int cells_run = 0, cells_resumed = 0;
};

/// Writes DIR/report.md, DIR/report.json, DIR/table{1,2,3}.csv and DIR/figures/*.svg.
void write_report(const ReportInput& in);

}  // namespace dsrun

// `dsrun bench` internals shared by the sweep runner (bench.cpp) and the report (bench_report.cpp).
#pragma once

#include <cstdint>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "common.hpp"
#include "diffusolve/experiment.hpp"
#include "diffusolve/experiment/bench.hpp"
#include "diffusolve/loader.hpp"
#include "diffusolve/task.hpp"
#include "diffusolve/experiment/sweep.hpp"

namespace dsrun {

using ds::BenchCell;
using ds::BenchTask;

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

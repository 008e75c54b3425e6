// diffusolve/experiment/report.hpp — the report of a benchmark sweep (`dsrun bench`): the
// paper's Tables 1-3 on the sweep's cells, 95% confidence intervals over seeds, the paper's
// numbers side by side, and the figures (SVG).
//
// Writes DIR/report.json (every figure of the tables, with the per-seed values behind each
// interval), DIR/report.md, DIR/table{1,2,3}.csv and DIR/figures/*.svg, from cells that are done
// (run now or read back with load_done_cell). The statistics are those of statistics.hpp.
//
// Example:
//   ds::ReportInput in;
//   in.sweep = sweep;  in.out = "bench-report";  in.tasks = tasks;  in.cells = cells;
//   in.provenance = {{"git_revision", ds::git_revision()}, {"machine", ds::machine_json()}};
//   ds::write_report(in);   // bench-report/report.md, report.json, ...
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "diffusolve/experiment/bench.hpp"
#include "diffusolve/experiment/sweep.hpp"

namespace ds {

struct ReportInput {
  Sweep sweep;
  std::string out;  ///< DIR
  std::vector<BenchTask> tasks;
  std::vector<BenchCell> cells;
  nlohmann::json provenance;  ///< machine, git revision, command, timestamp, hashes
  int workers = 1;            ///< worker processes per cell (the cut-off curve's rate)
  double invocation_wall_s = 0.0;
  int cells_run = 0, cells_resumed = 0;
};

/// Writes DIR/report.md, DIR/report.json, DIR/table{1,2,3}.csv and DIR/figures/*.svg.
void write_report(const ReportInput& in);

}  // namespace ds

// diffusolve/experiment/report.hpp — the report of a benchmark sweep (`dsrun bench`): the
// paper's Tables 1-3 on the sweep's cells, 95% confidence intervals over seeds, the paper's
// numbers side by side, and the figures (SVG).
//
// Two steps, as OMPL's benchmark log, database and plots are three:
//   1. report_json: the statistics (statistics.hpp) of cells that are done (run now or read back
//      with load_done_cell), as one JSON document: every figure of the tables with the per-seed
//      values behind each interval, the cut-off curves, the failures and the data of every
//      figure (chart series, trajectory rollouts). Needs the loaded tasks (rollouts, bounds).
//   2. render_report: report.md, table{1,2,3}.csv and figures/*.svg from that document alone;
//      no plugin, cell or model is read. `dsrun bench --render-only` does this step again.
//
// Example:
//   ds::ReportInput in;
//   in.sweep = sweep;  in.out = "bench-report";  in.tasks = tasks;  in.cells = cells;
//   in.provenance = {{"git_revision", ds::git_revision()}, {"machine", ds::machine_json()}};
//   ds::write_report(in);   // bench-report/report.json, then report.md, tables, figures
//   ds::render_report(ds::read_report("bench-report/report.json"), "copy");  // the same files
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

/// The statistics of the sweep's done cells as one document. Its keys: provenance, sweep,
/// workers, cells_{run,resumed,missing}, cells_wall_time_s, invocation_wall_time_s, methods,
/// seeds, revisions, tasks (conditions, guesses, solver settings, wall and busy time), rows (one
/// per task x solver setting x method: pooled figures, mean and 95% half-width over seeds, the
/// per-seed values, the paper's), failures, cutoff, figures (file, caption, and the chart's
/// series or the plot's trajectories and options), figure_notes and paper.
nlohmann::json report_json(const ReportInput& in);

/// Writes DIR/report.md, DIR/table{1,2,3}.csv and DIR/figures/*.svg from a report document (in
/// memory or read back: the same files). A trajectory figure whose rollouts are in a file
/// (write_report puts them there) is read from data_dir (empty: DIR); one that cannot be drawn
/// gets a line in report.md saying why. Throws InvalidInput naming a missing key.
void render_report(const nlohmann::json& report, const std::string& out,
                   const std::string& data_dir = "");

/// Writes DIR/report.json (report_json(in)), the rollouts of its trajectory figures as
/// DIR/figures/<figure>.trajectories.jsonl (`dsrun plot` reads them too), then renders it into
/// DIR (render_report).
void write_report(const ReportInput& in);

/// Reads DIR/report.json; throws InvalidInput naming the file when it is not a report.
nlohmann::json read_report(const std::string& path);

}  // namespace ds

// dsrun bench: the paper's tables and figures for every task x solver x generator x seed.
//
// Every cell runs the same protocol as `dsrun run` (the task's test conditions, the cell's seed,
// the same per-solve time limit and the same verification) and leaves DIR/cells/.../records.jsonl
// and summary.json. A cell is done when its summary.json carries the cell's key (a hash of all
// that determines its result), so an interrupted sweep resumes where it stopped and a changed
// sweep reruns only the cells it changed. Plugins and models are loaded once and reused by every
// cell; each cell keeps every core busy with worker processes. Under mpirun the cells are dealt
// to the ranks; rank 0 writes the oracle references and the report.
#include <cstdio>
#include <map>
#include <set>

#include "commands.hpp"
#include "diffusolve/experiment/report.hpp"
#include "diffusolve/experiment/run_sweep.hpp"
#include "mpi_env.hpp"
#include "progress.hpp"

using nlohmann::json;

namespace dsrun {

namespace {

/// Flags override the sweep file (or the shipped default sweep).
Sweep resolve_sweep(const BenchArgs& a) {
  Sweep s = load_sweep(a.sweep.empty() ? "default" : a.sweep);
  if (!a.tasks.empty()) s.tasks = a.tasks;
  if (!a.generators.empty()) s.generators = a.generators;
  if (!a.solvers.empty()) s.solvers = a.solvers;
  if (a.has_samples) {
    if (a.samples < 1)
      throw ds::InvalidInput("--samples " + std::to_string(a.samples) +
                             ": expected at least 1 guess per cell");
    s.samples = a.samples;
    s.task_samples.clear();
  }
  if (a.has_seeds) {
    if (a.seeds < 1 || a.seeds > 1000)
      throw ds::InvalidInput("--seeds " + std::to_string(a.seeds) + ": expected 1 .. 1000");
    s.seeds = a.seeds;
  }
  if (a.has_seed) s.first_seed = a.seed;
  if (a.has_time_limit) {
    s.time_limit = a.time_limit;
    s.task_time_limit.clear();
  }
  if (a.jobs > 0) s.jobs = a.jobs;
  if (a.no_oracle) s.oracle = false;
  for (const auto* list : {&s.tasks, &s.generators, &s.solvers}) {
    std::set<std::string> seen;
    for (const auto& n : *list) {
      if (n.empty())
        throw ds::InvalidInput("bench: an empty name in --tasks/--generators/--solvers");
      if (!seen.insert(n).second) throw ds::InvalidInput("bench: '" + n + "' is named twice");
    }
  }
  for (const auto& g : s.generators)
    if (g == kOracle)
      throw ds::InvalidInput(
          "--generators: 'oracle' is not a generator; the oracle row is on by default (--no-oracle "
          "turns it off)");
  return s;
}

std::string fmt_seconds(double s) {
  char b[32];
  std::snprintf(b, sizeof b, "%.3g s", s);
  return b;
}

ds::SweepRunSettings run_settings(const BenchArgs& a, const std::string& command_line) {
  ds::SweepRunSettings s;
  s.out = a.out.empty() ? "bench-report" : a.out;
  s.task_options = a.task_opts;
  s.solver_options = a.solver_opts;
  s.generator_options = a.generator_opts;
  s.feas_tol = a.feas_tol;
  s.in_process = a.in_process;
  if (a.hard_timeout >= 0) s.hard_timeout_s = a.hard_timeout;
  s.report_only = a.report_only;
  s.command_line = command_line;
  return s;
}

/// "done two_car ipopt dm seed 1: 9 / 10 verified, q25 0.1 s; failed: crashed 1"
void print_cell_done(const ds::PendingCell& p, ProgressBar& bar) {
  const ds::BenchCell& c = *p.cell;
  const json& ts = c.summary["time_s"];
  std::map<std::string, int> failed;  // by status: crashed, timed_out, error, ...
  for (const auto& f : c.summary.value("failures", json::array()))
    failed[f.value("status", std::string())] += f.value("count", 0);
  std::string failures;
  for (const auto& [status, n] : failed)
    failures += (failures.empty() ? "; failed: " : ", ") + status + " " + std::to_string(n);
  std::fprintf(stderr, "%s  done %s %s %s seed %llu: %d / %zu verified, q25 %s%s\n",
               bar.break_line() ? "\n" : "", c.task.c_str(), c.solver.c_str(), c.generator.c_str(),
               static_cast<unsigned long long>(c.seed), p.successes, p.plan.jobs.size(),
               ts.value("count", 0) > 0 ? fmt_seconds(ts.value("q25", 0.0)).c_str() : "-",
               failures.c_str());
}

}  // namespace

int cmd_bench(const BenchArgs& a, const std::string& command_line) {
  const std::string out = a.out.empty() ? "bench-report" : a.out;
  if (a.render_only) {  // the report again from DIR/report.json: no plugin, cell or model
    ds::render_report(ds::read_report(out + "/report.json"), out);  // rollouts: DIR/figures
    if (!a.quiet) std::printf("report: %s/report.md\n", out.c_str());
    return 0;
  }
  check_run_flags(a);
  const Sweep sweep = resolve_sweep(a);
  struct MpiGuard {
    Mpi m;
    ~MpiGuard() { mpi_stop(m); }
  } mg;
  mg.m = mpi_start();
  const Mpi& mpi = mg.m;
  const bool show = mpi.rank == 0 && !a.quiet;
  ds::SweepRanks ranks;
  ranks.rank = mpi.rank;
  ranks.size = mpi.size;
  ranks.barrier = [&] { mpi_barrier(mpi); };
  ranks.all = [&](bool ok) { return mpi_all(mpi, ok); };

  ProgressBar bar(mpi.active ? "rank 0 bench" : "bench", show && !a.no_progress);
  ds::SweepEvents ev;
  if (show) {
    ev.planned = [&](const std::vector<ds::BenchCell>& cells,
                     const std::vector<ds::BenchTask>& tasks, int workers) {
      std::fprintf(
          stderr,
          "dsrun bench: %zu cells (%zu tasks, %zu generators%s, seeds %llu..%llu), sweep "
          "%s, %s%s, out %s\n",
          cells.size(), tasks.size(), sweep.generators.size(), sweep.oracle ? " + oracle" : "",
          static_cast<unsigned long long>(sweep.first_seed),
          static_cast<unsigned long long>(sweep.first_seed + sweep.seeds - 1), sweep.source.c_str(),
          a.in_process ? "in process (no worker processes)"
                       : (std::to_string(workers) + " worker(s)").c_str(),
          mpi.active ? (" per rank, " + std::to_string(mpi.size) + " MPI ranks").c_str() : "",
          out.c_str());
    };
    ev.group = [&](const std::string& task, std::size_t cells, std::size_t guesses, double hard) {
      std::fprintf(stderr, "%s%s: %zu cells, %zu guesses%s\n", bar.break_line() ? "\n" : "",
                   task.c_str(), cells, guesses,
                   hard > 0 ? (", hard cut-off " + fmt_seconds(hard)).c_str() : "");
    };
    ev.cell_done = [&](const ds::PendingCell& p) { print_cell_done(p, bar); };
  }
  ev.progress = [&](const ds::SweepProgress& p) {
    bar.set_base(p.resumed);  // cells found done are not part of this run's rate
    bar.update(p.done, p.total, p.successes);
  };
  const ds::SweepOutcome o = ds::run_sweep(sweep, run_settings(a, command_line), ev, ranks);
  if (show && o.reported) {
    std::fprintf(stderr, "bench: %d cells run, %d resumed, %d missing; %.1f s\n", o.cells_run,
                 o.cells_resumed, o.cells_missing, o.wall_s);
    std::printf("report: %s/report.md\n", out.c_str());
  }
  return 0;
}

}  // namespace dsrun

// dsrun — the diffusolve command line: generate -> solve -> verify, and plugin inspection.
//
//   dsrun --task plugins/libtwo_car.so --generator uniform --solver ipopt --samples 60 --seed 1
//   dsrun list
//   dsrun info --task two_car | --solver ipopt | --generator uniform
//
// Exit codes: 0 success, 2 bad input (flags, values, files), 3 plugin could not be loaded,
// 1 anything else.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "commands.hpp"
#include "common.hpp"
#include "diffusolve/experiment.hpp"
#include "diffusolve/experiment/svg_plot.hpp"
#include "diffusolve/files.hpp"
#include "diffusolve/loader.hpp"
#include "diffusolve/provenance.hpp"
#include "progress.hpp"

using dsrun::CommonArgs;
using nlohmann::json;

namespace {

int cmd_plot(const dsrun::PlotArgs& a) {
  if (a.trajectories.empty()) throw ds::InvalidInput("dsrun plot needs --trajectories FILE");
  if (a.svg.empty()) throw ds::InvalidInput("dsrun plot needs --svg OUT.svg");
  ds::Trajectories t;
  try {
    t = ds::read_trajectories(a.trajectories);
  } catch (const ds::InvalidInput& e) {
    throw ds::InvalidInput("--trajectories " + std::string(e.what()));
  }
  ds::PlotOptions po;
  po.condition = a.plot_condition;
  po.max_paths = a.max_paths;
  po.raw = !a.no_raw;
  po.title = "from " + a.trajectories + ", diffusolve " + ds::git_revision();
  std::string svg;
  try {
    svg = ds::render_svg(t.header, t.solves, po);
  } catch (const std::exception& e) {
    throw ds::InvalidInput("--trajectories " + a.trajectories + ": " + e.what());
  }
  std::ofstream out(a.svg, std::ios::trunc);
  if (!out) throw ds::InvalidInput("--svg " + a.svg + ": cannot write");
  out << svg;
  if (!a.quiet) std::printf("wrote %s\n", a.svg.c_str());
  return 0;
}

void print_options(const ds::OptionSet& o) {
  if (o.specs().empty()) {
    std::cout << "  (no options)\n";
    return;
  }
  for (const auto& s : o.specs()) {
    std::cout << "  " << s.name << " (" << ds::to_string(s.type) << ", default " << s.default_value
              << ")";
    if (!s.choices.empty()) {
      std::cout << " {";
      for (std::size_t i = 0; i < s.choices.size(); ++i)
        std::cout << (i ? "|" : "") << s.choices[i];
      std::cout << "}";
    }
    std::cout << "\n      " << s.doc << "\n";
  }
}

void print_bounds(const ds::Vec& lo, const ds::Vec& hi, const std::vector<std::string>& names) {
  // Group consecutive entries with identical bounds.
  const int n = static_cast<int>(lo.size());
  for (int i = 0; i < n;) {
    int j = i;
    while (j + 1 < n && lo[j + 1] == lo[i] && hi[j + 1] == hi[i]) ++j;
    const auto label = [&](int k) {
      return k < static_cast<int>(names.size()) ? names[k] : "x" + std::to_string(k);
    };
    std::cout << "  [" << i;
    if (j > i) std::cout << ".." << j;
    std::cout << "] " << label(i);
    if (j > i) std::cout << " .. " << label(j);
    std::cout << "  in [" << lo[i] << ", " << hi[i] << "]\n";
    i = j + 1;
  }
}

int cmd_list() {
  std::vector<std::string> errors;
  const auto plugins = ds::discover_plugins(&errors);
  std::cout << "plugin search path:\n";
  for (const auto& d : ds::plugin_search_path()) std::cout << "  " << d << "\n";
  for (auto kind : {DS_PLUGIN_TASK, DS_PLUGIN_SOLVER, DS_PLUGIN_GENERATOR}) {
    std::cout << ds::to_string(kind) << "s:\n";
    int count = 0;
    for (const auto& p : plugins) {
      if (p.kind != kind) continue;
      ++count;
      std::printf("  %-16s %s\n  %-16s   %s\n", p.name.c_str(), p.description.c_str(), "",
                  p.path.c_str());
    }
    if (count == 0) std::cout << "  (none)\n";
  }
  for (const auto& e : errors) std::cerr << "warning: " << e << "\n";
  return 0;
}

int cmd_info(const CommonArgs& a, bool task_given, bool solver_given, bool generator_given) {
  if (!task_given && !solver_given && !generator_given)
    throw ds::InvalidInput("dsrun info needs --task, --solver or --generator");
  if (task_given) {
    ds::PluginDescription d;
    auto task = ds::load_task(a.task, &d);
    ds::apply_options(*task, a.task_opts, "--task-opt");
    const ds::TaskSpec& s = task->spec();
    std::cout << "task " << s.name << " — " << s.description << "\n  plugin: " << d.path
              << "\n  variables n = " << s.num_variables << ", conditions k = " << s.num_conditions
              << ", inequalities = " << s.num_inequalities << ", equalities = " << s.num_equalities
              << "\n  protocol: " << s.protocol_conditions << " test conditions (seed "
              << s.protocol_seed << ")";
    if (s.objective_threshold < 1e299)
      std::cout << ", training filter J <= " << s.objective_threshold;
    if (!s.protocol_solver.empty()) std::cout << ", solver " << s.protocol_solver;
    for (const auto& o : s.protocol_solver_options) std::cout << " " << o;
    if (!s.protocol_solver_options.empty())
      std::cout << " (these options apply only when --solver is not given)";
    if (s.protocol_time_limit > 0) std::cout << ", time limit " << s.protocol_time_limit << " s";
    std::string caps;
    for (const auto& c : task->capabilities().names()) caps += (caps.empty() ? "" : ", ") + c;
    std::cout << "\n  capabilities: " << (caps.empty() ? "none" : caps);
    std::cout << "\nvariable bounds:\n";
    print_bounds(s.lower, s.upper, s.variable_names);
    std::cout << "condition box:\n";
    print_bounds(s.condition_lower, s.condition_upper, s.condition_names);
    std::cout << "options:\n";
    print_options(task->options());
  }
  if (solver_given) {
    ds::PluginDescription d;
    auto solver = ds::load_solver(a.solver, &d);
    std::cout << "solver " << d.name << " — " << d.description << "\n  plugin: " << d.path
              << "\n  thread safe: " << (solver->thread_safe() ? "yes" : "no") << "\noptions:\n";
    print_options(solver->options());
  }
  if (generator_given) {
    ds::PluginDescription d;
    auto gen = ds::load_generator(a.generator, &d);
    std::cout << "generator " << d.name << " — " << d.description << "\n  plugin: " << d.path
              << "\noptions:\n";
    print_options(gen->options());
  }
  return 0;
}

void print_summary(const ds::ExperimentSummary& s, const std::string& header) {
  std::printf("\n%s\n", header.c_str());
  std::printf("  %-24s %d / %d  (%.1f%%)\n", "feasible-optimal", s.successes, s.samples,
              100.0 * s.feasible_optimal_ratio);
  const auto row = [](const char* name, const ds::Stats& t, const char* unit) {
    if (t.count == 0) {
      std::printf("  %-24s (no successful solve)\n", name);
      return;
    }
    std::printf("  %-24s mean %.4g ± %.3g  q25 %.4g  median %.4g  %s\n", name, t.mean, t.std, t.q25,
                t.median, unit);
  };
  row("time to solution", s.time_s, "s (sampling + solving)");
  row("solve time", s.solve_time_s, "s");
  std::printf("  %-24s %.4g s for %d samples\n", "sampling", s.sampling_time_s, s.samples);
  row("iterations", s.iterations, "");
  std::printf("  %-24s %.6g\n", "best objective", s.best_objective);
  std::printf("  %-24s samples %.3f, solutions %.3f\n", "Vendi score", s.vendi_samples,
              s.vendi_solutions);
  std::printf("  %-24s mean %.4g ± %.3g  q25 %.4g  median %.4g\n", "raw violation V",
              s.violation_raw.mean, s.violation_raw.std, s.violation_raw.q25,
              s.violation_raw.median);
  std::printf("  %-24s %.1f permille\n", "raw feasible", 1000.0 * s.feasible_ratio_raw);
  std::string statuses;
  for (const auto& [k, v] : s.status_counts)
    statuses += (statuses.empty() ? "" : ", ") + k + " " + std::to_string(v);
  std::printf("  %-24s %s\n", "solver status", statuses.c_str());
  if (s.converged_infeasible > 0)
    std::printf("  %-24s %d (solver claimed convergence, core's check failed)\n",
                "rejected by verification", s.converged_infeasible);
  dsrun::print_failures(s);
  std::printf("  %-24s %.2f s (%.2f solves/s)\n", "wall time", s.wall_time_s,
              s.wall_time_s > 0 ? s.samples / s.wall_time_s : 0.0);
  std::printf("\n  %4s %7s %7s %8s %12s\n", "cond", "samples", "success", "distinct", "best J");
  for (const auto& c : s.conditions)
    std::printf("  %4d %7d %7d %8d %12.6g\n", c.condition, c.samples, c.successes,
                c.distinct_solutions, c.best_objective);
}

int cmd_run(const dsrun::RunArgs& a, const std::string& command_line) {
  if (a.task.empty())
    throw ds::InvalidInput("--task is required (a path or a name; see dsrun list)");
  ds::RunSettings settings = dsrun::run_settings(a);
  settings.records_format = ds::record_format_from_string(a.records_format, "--records-format");
  settings.command_line = command_line;
  ds::check(settings);
  const dsrun::Loaded loaded = dsrun::load_plugins(a);
  if (!a.condition.empty()) {
    if (a.conditions > 0) throw ds::InvalidInput("--conditions and --condition exclude each other");
    settings.conditions = ds::parse_conditions(a.condition, *loaded.task);
  } else {
    settings.conditions = loaded.task->test_conditions(a.conditions);
  }
  const int workers = a.in_process ? 1 : (a.jobs > 0 ? a.jobs : ds::available_cores());
  const std::string header = "diffusolve: task " + loaded.task->name() + ", generator " +
                             loaded.generator_info.name + ", solver " + loaded.solver_info.name +
                             ", " + std::to_string(a.samples) + " samples over " +
                             std::to_string(settings.conditions.size()) + " conditions, seed " +
                             std::to_string(a.seed) + ", " + std::to_string(workers) + " worker(s)";
  if (!a.quiet) std::fprintf(stderr, "%s\n", header.c_str());
  if (!a.quiet && !a.raw_only && loaded.time_limit <= 0)
    std::fprintf(stderr,
                 "dsrun: note: no per-solve time limit (task '%s' sets none and --time-limit is "
                 "not given): each solve runs until its solver stops\n",
                 loaded.task->name().c_str());
  dsrun::ProgressBar bar("solving", !a.no_progress && !a.quiet);
  // A line before the first solve ends (a slow task's first solves can take minutes).
  bar.update(0, static_cast<std::size_t>(std::max(a.samples, 0)), 0);
  const ds::RunOutcome out =
      ds::run(loaded, settings,
              [&](std::size_t done, std::size_t total, int ok) { bar.update(done, total, ok); });
  if (!a.json_file.empty()) ds::write_text_atomic(a.json_file, out.summary.dump(2) + "\n");
  if (a.quiet) return 0;
  print_summary(out.result.summary, header);
  if (!out.records_path.empty()) std::printf("  records: %s\n", out.records_path.c_str());
  if (!a.out.empty()) std::printf("  summary: %s/summary.json\n", a.out.c_str());
  if (a.save_trajectories)
    std::printf("  trajectories: %s/trajectories.jsonl (dsrun plot --trajectories ... --svg F)\n",
                a.out.c_str());
  if (!a.json_file.empty()) std::printf("  json: %s\n", a.json_file.c_str());
  return 0;
}

/// The flags every command takes (CommonArgs): on the top-level app, which hands unknown
/// arguments on to its subcommands (fallthrough).
struct CommonOptions {
  CLI::Option *task, *solver, *generator, *samples, *seed, *time_limit;
};
CommonOptions add_common_options(CLI::App& app, CommonArgs& a) {
  CommonOptions o;
  o.task = app.add_option("--task", a.task,
                          "Task plugin: a path (plugins/libtwo_car.so) or a name (two_car)");
  o.solver = app.add_option("--solver", a.solver,
                            "Solver plugin: ipopt or slsqp, or a path (default: the task's "
                            "protocol solver, else ipopt)");
  o.generator =
      app.add_option("--generator", a.generator, "Generator plugin: uniform, ..., or a path")
          ->capture_default_str();
  o.samples = app.add_option("--samples", a.samples,
                             "Total number of initial guesses over all conditions (bench: per "
                             "cell)")
                  ->capture_default_str();
  o.seed = app.add_option("--seed", a.seed,
                          "Seed of the generator (per condition: derived from it; bench: the "
                          "first)")
               ->check(
                   [](const std::string& v) {
                     return v.find_first_not_of("0123456789") == std::string::npos && !v.empty()
                                ? std::string()
                                : "--seed " + v + ": expected a non-negative integer";
                   },
                   "SEED")
               ->capture_default_str();
  app.add_option("--conditions", a.conditions,
                 "Number of the task's protocol test conditions (default: the task's protocol)");
  app.add_option("--condition", a.condition,
                 "An explicit condition y, comma-separated (repeatable)");
  app.add_option("--jobs,-j", a.jobs, "Worker processes (default: number of cores)");
  app.add_flag("--in-process", a.in_process,
               "Solve in the dsrun process (debugging; no crash isolation)");
  app.add_flag("--raw-only", a.raw_only,
               "Only sample and verify the raw guesses (raw violation, raw feasible ratio); no "
               "solver runs");
  app.add_option(
      "--out", a.out,
      "run: directory for records and summary.json; bench: the report directory (default "
      "bench-report); collect, data: the output dataset file (data export: the records file)");
  app.add_option("--records-format", a.records_format, "Records format: jsonl or csv")
      ->capture_default_str();
  app.add_option("--json", a.json_file, "Write the summary as one JSON object to this file");
  app.add_option("--solver-opt", a.solver_opts,
                 "Solver option NAME=VALUE (repeatable; dsrun info --solver S lists them)");
  app.add_option("--task-opt", a.task_opts, "Task option NAME=VALUE (repeatable)");
  app.add_option("--generator-opt", a.generator_opts, "Generator option NAME=VALUE (repeatable)");
  o.time_limit = app.add_option(
      "--time-limit", a.time_limit,
      "Per-solve time limit in seconds for the solver (0 = none; default: the task's protocol "
      "limit, else none)");
  app.add_option("--hard-timeout", a.hard_timeout,
                 "Kill a worker whose solve runs longer (s; default 1.5 x time limit + 1, none "
                 "without a time limit)");
  app.add_option("--feas-tol", a.feas_tol, "Verification: max constraint violation allowed")
      ->capture_default_str();
  app.add_flag("--no-progress", a.no_progress, "No progress bar");
  app.add_flag(
      "--save-trajectories", a.save_trajectories,
      "Also write DIR/trajectories.jsonl (rollouts of raw samples and solutions; needs --out)");
  app.add_flag("--quiet,-q", a.quiet, "Print nothing but errors");
  app.add_option("--data", a.data,
                 "Dataset for generators that read one (optimal-uniform; default: the shipped "
                 "solution bank of the task)");
  app.add_option("--model", a.model,
                 "Model file of a learned generator (dm, cdm, cvae-lstm; default: the shipped "
                 "model of the task)");
  app.fallthrough();
  return o;
}

CLI::App* add_plot(CLI::App& app, dsrun::PlotArgs& a) {
  auto* plot = app.add_subcommand("plot", "Draw saved trajectories with the task's scene as SVG");
  plot->add_option("--trajectories", a.trajectories, "trajectories.jsonl from --save-trajectories");
  plot->add_option("--svg", a.svg, "Output SVG file");
  plot->add_option("--plot-condition", a.plot_condition, "Which condition to draw")
      ->capture_default_str();
  plot->add_option("--max-paths", a.max_paths, "At most this many distinct solutions")
      ->capture_default_str();
  plot->add_flag("--no-raw", a.no_raw, "Do not draw the raw samples");
  return plot;
}

CLI::App* add_collect(CLI::App& app, dsrun::CollectArgs& a) {
  auto* collect = app.add_subcommand(
      "collect", "Multi-start data collection into an HDF5 dataset (resumable; --shard; MPI)");
  collect->add_option("--guesses", a.guesses, "Initial guesses per condition")
      ->capture_default_str();
  collect->add_flag("--grid", a.grid,
                    "Collect over the task's fixed collection grid (e.g. cr3bp's 12 thrusts)");
  collect->add_option("--shard", a.shard, "Only share i of N of the jobs (i/N, for job arrays)");
  collect
      ->add_option("--checkpoint", a.checkpoint_s,
                   "Fold the journal into the HDF5 file every this many seconds")
      ->capture_default_str();
  collect
      ->add_option("--interleave", a.interleave,
                   "Run K guesses of every condition per round (0: condition by condition), "
                   "so that a partial collection covers every condition; the same attempts in "
                   "the end, and a stopped collection may resume in another order")
      ->capture_default_str();
  return collect;
}

CLI::App* add_train(CLI::App& app, dsrun::TrainArgs& a, CLI::Option*& lambda) {
  auto* train = app.add_subcommand(
      "train", "Train a learned generator on a dataset (checkpoints; a rerun resumes)");
  train->add_option("--epochs", a.epochs, "Epochs (default: the generator's)");
  train->add_option("--batch", a.batch, "Batch size (default: the generator's)");
  train->add_option("--lr", a.lr, "Adam learning rate (default: the generator's)");
  lambda = train->add_option("--lambda", a.lambda, "cdm: weight of the violation loss (default 1)");
  train->add_option("--validation", a.validation, "Held-out fraction of the data")
      ->capture_default_str();
  train->add_option("--threads", a.threads, "LibTorch threads (0: every core)")
      ->capture_default_str();
  train->add_option("--device", a.device, "cpu or cuda")->capture_default_str();
  train->add_flag("--no-resume", a.no_resume, "Start over even if a checkpoint matches");
  return train;
}

struct DataCommands {
  CLI::App *info, *merge, *filter, *compare, *seal, *export_;
  CLI::Option* max_objective;
};
DataCommands add_data(CLI::App& app, dsrun::DataArgs& a) {
  DataCommands d;
  auto* data = app.add_subcommand(
      "data", "Inspect and transform datasets: info, merge, filter, compare, seal, export");
  d.info = data->add_subcommand("info", "Summarise a dataset");
  d.info->add_option("file", a.inputs, "Dataset (HDF5)")->required();
  d.info->add_option("--bins", a.bins, "Histogram bins")->capture_default_str();
  d.merge = data->add_subcommand("merge", "Merge shards (same collection) or --concat collections");
  d.merge->add_option("inputs", a.inputs, "Input datasets")->required();
  d.merge->add_flag("--concat", a.concat,
                    "Concatenate different collections (conditions appended)");
  d.merge->add_flag("--float32", a.float32, "Store x as float32");
  d.filter = data->add_subcommand(
      "filter", "Training set: verified, J <= threshold (task default), de-duplicated");
  d.filter->add_option("input", a.inputs, "Input dataset")->required();
  d.max_objective =
      d.filter->add_option("--max-objective", a.max_objective,
                           "Keep J <= this (default: the task's threshold, dsrun info --task T)");
  d.filter->add_flag("--all-attempts", a.all_attempts, "Keep unverified attempts too");
  d.filter->add_flag("--no-dedupe", a.no_dedupe, "Keep identical optima");
  d.filter
      ->add_option("--dedupe-tol", a.dedupe_tol,
                   "Identical when max |x - x'| / range <= this (per condition)")
      ->capture_default_str();
  d.filter->add_flag("--float32", a.float32, "Store x as float32 (shipped training sets)");
  d.compare = data->add_subcommand(
      "compare",
      "Two collections of one task, per common condition: distinct optima, Vendi, best J");
  d.compare->add_option("files", a.inputs, "BASE OTHER (datasets)")->required()->expected(2);
  d.compare
      ->add_option("--dedupe-tol", a.dedupe_tol,
                   "Identical when max |x - x'| / range <= this (per condition)")
      ->capture_default_str();
  d.seal = data->add_subcommand(
      "seal", "Seal trusted dataset or model files written without an integrity seal (in place)");
  d.seal->add_option("files", a.inputs, "Dataset or model files (HDF5)")->required();
  d.seal->add_flag("--float32", a.float32, "Store a dataset's x as float32");
  d.export_ = data->add_subcommand(
      "export", "A dataset's attempts as records (--out FILE, --records-format jsonl|csv)");
  d.export_->add_option("file", a.inputs, "Dataset (HDF5)")->required();
  data->require_subcommand(1);
  return d;
}

CLI::App* add_bench(CLI::App& app, dsrun::BenchArgs& a, CLI::Option*& seeds) {
  auto* bench = app.add_subcommand(
      "bench",
      "Benchmark sweep: tasks x solvers x generators x seeds (+ oracle), with the paper's tables "
      "and figures in DIR/report.md (resumable; MPI)");
  bench->add_option("--sweep", a.sweep,
                    "Sweep file (.toml or .json) or a shipped sweep (default, quick); flags "
                    "override it (default: default)");
  bench->add_option("--tasks", a.tasks, "Tasks, comma-separated (names or paths)")->delimiter(',');
  bench->add_option("--generators", a.generators, "Generators, comma-separated")->delimiter(',');
  bench
      ->add_option("--solvers", a.solvers,
                   "Solvers, comma-separated; 'protocol' = each task's protocol solver")
      ->delimiter(',');
  seeds = bench->add_option(
      "--seeds", a.seeds,
      "Number of seeds per cell (--seed, --seed + 1, ...); 95% CIs are over seeds");
  bench->add_flag("--no-oracle", a.no_oracle,
                  "No oracle row (warm starts from the verified optima of the uniform cells)");
  bench->add_flag("--report-only", a.report_only,
                  "Run nothing: write the report from the cells already in DIR");
  bench->add_flag("--render-only", a.render_only,
                  "Read nothing but DIR/report.json: write report.md, the CSV tables and the "
                  "figures from it again (no plugin, cell or model is loaded)");
  return bench;
}

/// The command's own arguments with the common flags (parsed into `common`) copied in.
template <typename A>
const A& with_common(A& a, const CommonArgs& common) {
  static_cast<CommonArgs&>(a) = common;
  return a;
}

}  // namespace

int main(int argc, char** argv) {
  // Parallelism is across worker processes: keep a threaded BLAS (OpenBLAS, used by MUMPS) to
  // one thread per process unless the user says otherwise.
  ::setenv("OPENBLAS_NUM_THREADS", "1", 0);
  std::string command_line;
  for (int i = 0; i < argc; ++i) command_line += (i ? " " : "") + std::string(argv[i]);
  CLI::App app{
      "diffusolve: diverse locally optimal solutions of trajectory problems, fast.\n"
      "Runs generate -> solve -> verify; see also the subcommands."};
  app.set_version_flag("--version", ds::version() + " (" + ds::git_revision() + ")");
  CommonArgs common;
  dsrun::PlotArgs plot_args;
  dsrun::CollectArgs collect_args;
  dsrun::TrainArgs train_args;
  dsrun::DataArgs data_args;
  dsrun::BenchArgs bench_args;
  const CommonOptions given = add_common_options(app, common);
  app.add_subcommand("run", "Generate, solve and verify (the default command)");
  auto* list = app.add_subcommand("list", "List the plugins found on the search path");
  auto* info = app.add_subcommand(
      "info", "Describe a task, solver or generator (--task/--solver/--generator)");
  auto* plot = add_plot(app, plot_args);
  auto* collect = add_collect(app, collect_args);
  CLI::Option *lambda = nullptr, *seeds = nullptr;
  auto* train = add_train(app, train_args, lambda);
  const DataCommands data = add_data(app, data_args);
  auto* bench = add_bench(app, bench_args, seeds);
  app.require_subcommand(0, 1);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  common.has_solver = given.solver->count() > 0;
  common.has_time_limit = given.time_limit->count() > 0;
  common.has_samples = given.samples->count() > 0;
  common.has_seed = given.seed->count() > 0;
  data_args.has_max_objective = data.max_objective->count() > 0;
  train_args.has_lambda = lambda->count() > 0;
  bench_args.has_seeds = seeds->count() > 0;
  try {
    if (*list) return cmd_list();
    if (*plot) return cmd_plot(with_common(plot_args, common));
    if (*info)
      return cmd_info(common, given.task->count() > 0, given.solver->count() > 0,
                      given.generator->count() > 0);
    if (*collect) return dsrun::cmd_collect(with_common(collect_args, common), command_line);
    if (*train) return dsrun::cmd_train(with_common(train_args, common), command_line);
    if (*bench) return dsrun::cmd_bench(with_common(bench_args, common), command_line);
    const dsrun::DataArgs& d = with_common(data_args, common);
    if (*data.info) return dsrun::cmd_data_info(d);
    if (*data.merge) return dsrun::cmd_data_merge(d, command_line);
    if (*data.seal) return dsrun::cmd_data_seal(d);
    if (*data.filter) return dsrun::cmd_data_filter(d, command_line);
    if (*data.compare) return dsrun::cmd_data_compare(d);
    if (*data.export_) return dsrun::cmd_data_export(d);
    return cmd_run(common, command_line);
  } catch (const ds::PluginError& e) {
    std::cerr << "dsrun: " << e.what() << "\n";
    return 3;
  } catch (const ds::InvalidInput& e) {
    std::cerr << "dsrun: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "dsrun: error: " << e.what() << "\n";
    return 1;
  }
}

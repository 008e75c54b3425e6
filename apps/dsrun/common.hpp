// Shared pieces of the dsrun subcommands: the parsed arguments and small helpers.
#pragma once

#include <cstdint>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "diffusolve/experiment/mixture.hpp"
#include "diffusolve/experiment/records.hpp"
#include "diffusolve/experiment/run.hpp"
#include "diffusolve/experiment/sweep.hpp"
#include "diffusolve/generator.hpp"
#include "diffusolve/loader.hpp"
#include "diffusolve/metrics.hpp"
#include "diffusolve/options.hpp"
#include "diffusolve/solver.hpp"
#include "diffusolve/task.hpp"
#include "diffusolve/verify.hpp"

namespace dsrun {

/// The flags every command takes, before or after the subcommand's name (dsrun --task T collect
/// ... and dsrun collect --task T ... are the same). `dsrun run` takes these alone.
struct CommonArgs {
  std::string task, solver = "ipopt", generator = "uniform";
  int samples = 600;
  std::uint64_t seed = 1;
  int conditions = 0;
  std::vector<std::string> condition;
  int jobs = 0;
  bool in_process = false;
  bool raw_only = false;  // run: verify the raw samples only, no solver (Table 3)
  std::string out, json_file, records_format = "jsonl";
  std::vector<std::string> solver_opts, task_opts, generator_opts;
  double time_limit = 0.0;
  double hard_timeout = -1.0;
  double feas_tol = ds::kDefaultFeasTol;
  bool no_progress = false;
  bool quiet = false;
  bool save_trajectories = false;
  std::string data;   // --data FILE: dataset for generators that read one (optimal-uniform)
  std::string model;  // --model FILE: model of a learned generator
  // Given on the command line (the defaults above differ from "not given" for these):
  bool has_solver = false, has_time_limit = false, has_samples = false, has_seed = false;
};
using RunArgs = CommonArgs;

/// dsrun plot
struct PlotArgs : CommonArgs {
  std::string trajectories, svg;
  int plot_condition = 0, max_paths = 8;
  bool no_raw = false;
};

/// dsrun collect
struct CollectArgs : CommonArgs {
  int guesses = 100;
  bool grid = false;
  std::string shard;
  double checkpoint_s = 60.0;
  int interleave = 0;
};

/// dsrun data info | merge | filter | compare | seal
struct DataArgs : CommonArgs {
  std::vector<std::string> inputs;
  bool concat = false;
  double max_objective = 0.0;
  bool has_max_objective = false, all_attempts = false, no_dedupe = false, float32 = false;
  double dedupe_tol = ds::kSameSolutionTol;  // "the same solution" (diffusolve/metrics.hpp)
  int bins = 20;
};

/// dsrun bench
struct BenchArgs : CommonArgs {
  std::string sweep;  // sweep file or shipped sweep name (default: "default")
  std::vector<std::string> tasks, generators, solvers;
  int seeds = 0;
  bool has_seeds = false;  // --seeds given
  bool no_oracle = false, report_only = false;
  bool render_only = false;  // report.md, tables and figures again from DIR/report.json
};

/// dsrun train
struct TrainArgs : CommonArgs {
  std::string device = "cpu";
  int epochs = 0, batch = 0, threads = 0;
  double lr = 0.0, lambda = 0.0, validation = 0.1;
  bool has_lambda = false, no_resume = false;
};

/// The task, solver and generator named by the flags, loaded, with their options applied and
/// --data / --model handed to the generator.
struct Loaded : ds::Plugins {
  /// --time-limit, else the task's protocol_time_limit.
  double time_limit = 0.0;
};
Loaded load_plugins(const CommonArgs& a);
/// The plugins and options named by the flags.
ds::PluginChoice plugin_choice(const CommonArgs& a);
/// The experiment settings of `dsrun run` named by the flags (conditions left to the caller).
ds::RunSettings run_settings(const CommonArgs& a);

// The experiment library's names used unqualified here.
using ds::apply_options;
using ds::is_mixture_spec;
using ds::kOracle;
using ds::load_sweep;
using ds::machine_json;
using ds::MixtureGenerator;
using ds::OptionTable;
using ds::parse_mixture_spec;
using ds::print_failures;
using ds::read_records;
using ds::stats_json;
using ds::Sweep;

/// Common checks of --jobs, --time-limit, --feas-tol.
void check_run_flags(const CommonArgs& a);
/// Hard cut-off: --hard-timeout, else 1.5 x --time-limit + 1 s, else none.
double hard_timeout(const CommonArgs& a, double time_limit);

}  // namespace dsrun

// diffusolve/experiment/run.hpp — one experiment end to end, as `dsrun run` does it: the plugins
// loaded by name or path with their options; the task's protocol conditions, time limit and
// verification; every record streamed to DIR/records.jsonl as it completes; DIR/summary.json
// with the run's provenance (seed, git revision, plugin and model hashes, every option).
//
// Example (examples/experiment_library/main.cpp):
//   ds::PluginChoice choice;
//   choice.task = "two_car";                       // or a path: plugins/libtwo_car.so
//   choice.generator = "uniform";                  // or a mixture: "uniform:0.3,dm:0.7"
//   ds::RunSettings settings;
//   settings.samples = 40;
//   settings.out_dir = "two_car-run";              // records.jsonl, summary.json
//   ds::RunOutcome out = ds::run(ds::load_plugins(choice), settings);
//   std::cout << out.result.summary.feasible_optimal_ratio << "\n";
#pragma once

#include <cstdint>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "diffusolve/experiment.hpp"
#include "diffusolve/experiment/records.hpp"
#include "diffusolve/generator.hpp"
#include "diffusolve/loader.hpp"
#include "diffusolve/solver.hpp"
#include "diffusolve/task.hpp"
#include "diffusolve/verify.hpp"

namespace ds {

/// Which plugins an experiment uses, and their options.
struct PluginChoice {
  std::string task;  ///< a path (plugins/libtwo_car.so) or a name (two_car)
  /// Empty: the task's protocol solver (else ipopt) with the task's protocol_solver_options,
  /// applied before solver_options. A named solver starts from its plugin's defaults.
  std::string solver;
  std::string generator = "uniform";  ///< a plugin, or a mixture "uniform:0.3,dm:0.7"
  /// NAME=VALUE assignments, applied in order (errors name the flag of the same name).
  std::vector<std::string> task_options, solver_options, generator_options;
  std::string data;   ///< the generator's "data" option (optimal-uniform); empty: its default
  std::string model;  ///< the generator's "model" option (dm, cdm, cvae-lstm); empty: default
};

/// The loaded plugins (each shared_ptr keeps its library loaded).
struct Plugins {
  std::shared_ptr<Task> task;
  std::shared_ptr<Solver> solver;
  std::shared_ptr<Generator> generator;
  PluginDescription task_info, solver_info, generator_info;
};
/// Loads and configures the plugins of `choice`. Throws PluginError (a plugin cannot be loaded)
/// or InvalidInput (an option, --data or --model the plugin does not take).
Plugins load_plugins(const PluginChoice& choice);

/// Applies NAME=VALUE assignments; errors name `flag` and the assignment.
void apply_options(Configurable& c, const std::vector<std::string>& assignments,
                   const std::string& flag);

/// Conditions given as text, each `k` comma-separated numbers ("1.5,-2"), checked against the
/// task's condition box. Errors name "--condition" and the text.
std::vector<Vec> parse_conditions(const std::vector<std::string>& texts, const Task& task);

/// The hard cut-off of a solve for a per-solve time limit: 1.5 x limit + 1 s; none (0) without
/// a limit.
double default_hard_timeout(double time_limit_s);

/// How an experiment runs and where its files go.
struct RunSettings {
  int samples = 60;  ///< initial guesses over all conditions (>= 1)
  std::uint64_t seed = 1;
  /// The conditions; empty: `test_conditions` of the task's protocol test conditions.
  std::vector<Vec> conditions;
  int test_conditions = 0;  ///< with `conditions` empty: how many (0: the task's protocol)
  /// Per-solve time limit (s; 0: none); unset: the task's protocol limit.
  std::optional<double> time_limit_s;
  /// A worker whose solve runs longer is killed (s; 0: never); unset: default_hard_timeout.
  std::optional<double> hard_timeout_s;
  double feas_tol = kDefaultFeasTol;  ///< verification: the largest constraint violation accepted
  int workers = 0;                    ///< worker processes; 0: every core
  bool in_process = false;            ///< solve in this process (debugging; no crash isolation)
  bool solve = true;                  ///< false: only verify the raw guesses (the paper's Table 3)
  std::string out_dir;                ///< created if missing; empty: no files
  RecordFormat records_format = RecordFormat::kJsonl;
  bool save_trajectories = false;  ///< also DIR/trajectories.jsonl (needs out_dir)
  std::string command_line;        ///< recorded in the provenance
};

struct RunOutcome {
  ExperimentResult result;
  nlohmann::json summary;    ///< what summary.json holds (summary, settings, provenance)
  std::string records_path;  ///< DIR/records.jsonl or .csv; empty without out_dir
  int workers = 1;           ///< worker processes used
  double time_limit_s = 0;   ///< the per-solve limit used (0: none)
  bool interrupted = false;  ///< stopped early (summary.json then says "interrupted": true)
};

/// Checks the settings; InvalidInput names the dsrun flag of a bad setting ("--samples 0:
/// expected at least 1"), the vocabulary of the documentation.
void check(const RunSettings& settings);

/// Runs the experiment. Settings are checked (check) before anything runs; records reach the
/// disk as they complete, so an interrupted run keeps them.
RunOutcome run(const Plugins& plugins, const RunSettings& settings,
               const ProgressFn& progress = nullptr);

/// run()'s two halves, for a host that drives the solves itself (the Python module): the request
/// for the settings (conditions, limits, pool; out's time_limit_s and workers set), and, once
/// out.result holds the records and their summary, out.summary with the provenance, written to
/// DIR/summary.json (and trajectories) when the settings name a directory.
ExperimentRequest run_request(const Task& task, const RunSettings& settings, RunOutcome& out);
void finish_run(const Plugins& plugins, const RunSettings& settings,
                const ExperimentRequest& request, RunOutcome& out);

}  // namespace ds

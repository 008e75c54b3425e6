// diffusolve/experiment/sweep.hpp — benchmark sweeps (`dsrun bench`): the axes (tasks x solvers x
// generators x seeds), the number of guesses per cell, time limits and plugin options, read from a
// sweep file (TOML or JSON) and overridden by flags.
//
// A sweep file (JSON; the same keys in TOML):
//   {
//     "sweep_version": 1,               // optional; another version is refused
//     "tasks": ["two_car", "quadrotor", "cr3bp"],
//     "generators": ["uniform", "optimal-uniform", "cvae-lstm", "dm", "cdm"],
//     "solvers": ["protocol"],          // "protocol": the task's protocol solver (else ipopt)
//     "samples": 200,                   // guesses per cell (one seed), spread over the conditions
//     "seeds": 3,                       // seeds first_seed .. first_seed + seeds - 1
//     "first_seed": 1,
//     "oracle": true,                   // add the oracle row (warm start from verified optima)
//     "time_limit": null,               // per-solve limit in s; null: the task's protocol limit
//     "jobs": 0,                        // worker processes per cell; 0: every core
//     "per_task": {"cr3bp": {"samples": 10, "time_limit": 60}},
//     "task_options": {"cr3bp": {"fixed_steps": 0}},
//     "solver_options": {"ipopt": {"hessian_approximation": "exact"}},
//     "generator_options": {"dm": {"sampler": "ddim", "steps": 50}},
//     "baseline_solvers": {"ipopt-lbfgs": {"solver": "ipopt", "tasks": ["two_car"],
//                          "options": {"hessian_approximation": "limited-memory"}}}
//   }
// baseline_solvers: further solver settings (LABEL -> a solver plugin with its own options; the
// sweep's solver_options do not apply to them) under which the uniform generator alone also
// runs, so that the report can divide by the best-configured uniform: the lowest uniform q25
// over every solver setting the sweep runs for a task. "tasks" (optional) limits a setting to
// some tasks.
// Unknown keys, wrong types and out-of-range values are refused with a message naming the file
// and the key.
//
// Example:
//   ds::Sweep s = ds::load_sweep("quick");            // or a path: "my-sweep.toml"
//   for (const std::string& task : s.tasks)
//     for (std::uint64_t seed : s.seed_list()) run(task, s.samples_for(task), seed);
#pragma once

#include <cstdint>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "diffusolve/types.hpp"  // InvalidInput

namespace ds {

/// NAME -> VALUE option assignments per plugin name.
using OptionTable = std::map<std::string, std::map<std::string, std::string>>;

/// A solver setting run with the uniform generator only (see baseline_solvers above).
struct BaselineSolver {
  std::string label;                           ///< cell and report name, e.g. "ipopt-lbfgs"
  std::string solver;                          ///< plugin name or path
  std::vector<std::string> tasks;              ///< empty: every task of the sweep
  std::map<std::string, std::string> options;  ///< its options (the plugin's defaults otherwise)
  bool applies_to(const std::string& task) const;
};

struct Sweep {
  std::string source = "built-in";  ///< the file it came from (provenance)
  std::vector<std::string> tasks{"two_car", "quadrotor", "cr3bp"};
  std::vector<std::string> generators{"uniform", "optimal-uniform", "cvae-lstm", "dm", "cdm"};
  std::vector<std::string> solvers{"protocol"};
  int samples = 200;  ///< per cell (one seed)
  int seeds = 3;
  std::uint64_t first_seed = 1;
  bool oracle = true;
  double time_limit = -1.0;  ///< < 0: the task's protocol limit
  int jobs = 0;
  std::map<std::string, int> task_samples;        ///< per_task.<task>.samples
  std::map<std::string, double> task_time_limit;  ///< per_task.<task>.time_limit
  OptionTable task_options, solver_options, generator_options;
  std::vector<BaselineSolver> baseline_solvers;

  int samples_for(const std::string& task) const;
  /// < 0: the task's protocol limit.
  double time_limit_for(const std::string& task) const;
  std::vector<std::uint64_t> seed_list() const;
  /// Everything above as JSON (written to DIR/sweep.json, part of the report's provenance).
  nlohmann::json to_json() const;
};

/// The sweep-file format this diffusolve reads (optional key "sweep_version"; absent = this one).
inline constexpr int kSweepVersion = 1;

/// The generator name of the oracle row.
inline constexpr const char* kOracle = "oracle";

/// Parses a sweep document; `source` names it in error messages. Throws ds::InvalidInput.
Sweep parse_sweep_json(const nlohmann::json& doc, const std::string& source);
/// Parses TOML text into the same JSON document parse_sweep_json reads.
nlohmann::json toml_to_json(const std::string& text, const std::string& source);
/// Parses sweep text; format is "toml" or "json". Throws ds::InvalidInput naming source.
Sweep parse_sweep_text(const std::string& text, const std::string& format,
                       const std::string& source);
/// Reads a sweep file (.toml or .json), or a shipped sweep by name ("default", "quick": found
/// on the data search path as sweeps/NAME.toml or sweeps/NAME.json).
Sweep load_sweep(const std::string& path_or_name);

}  // namespace ds

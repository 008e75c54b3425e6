#include "common.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include "diffusolve/files.hpp"
#include "diffusolve/provenance.hpp"

using nlohmann::json;

namespace dsrun {

namespace {
// --data FILE / --model FILE: a generator option of that name; an error for generators without.
void set_file_option(ds::Generator& g, const std::string& option, const std::string& value,
                     const std::string& lacks) {
  if (value.empty()) return;
  if (!g.options().has(option))
    throw ds::InvalidInput("--" + option + " " + value + ": generator '" + g.name() + "' " + lacks);
  g.set_option(option, value);
}
}  // namespace

Loaded load_plugins(const Args& a) {
  Loaded l;
  l.task = ds::load_task(a.task, &l.task_info);
  const ds::TaskSpec& spec = l.task->spec();
  // The task's protocol solver and time limit stand in for flags that were not given.
  l.solver = ds::load_solver(
      a.has_solver || spec.protocol_solver.empty() ? a.solver : spec.protocol_solver,
      &l.solver_info);
  l.time_limit = a.has_time_limit ? a.time_limit : spec.protocol_time_limit;
  if (ds::is_mixture_spec(a.generator)) {  // --generator uniform:0.3,dm:0.7
    auto mix = std::make_shared<ds::MixtureGenerator>(a.generator);
    l.generator_info.kind = DS_PLUGIN_GENERATOR;
    l.generator_info.name = mix->name();
    l.generator_info.description = "a mixture of generators";
    for (const auto& c : mix->components())
      l.generator_info.path += (l.generator_info.path.empty() ? "" : ",") + c.info.path;
    l.generator = std::move(mix);
  } else {
    l.generator = ds::load_generator(a.generator, &l.generator_info);
  }
  apply_options(*l.task, a.task_opts, "--task-opt");
  apply_options(*l.solver, a.solver_opts, "--solver-opt");
  apply_options(*l.generator, a.generator_opts, "--generator-opt");
  set_file_option(*l.generator, "data", a.data, "does not read a dataset (optimal-uniform does)");
  set_file_option(*l.generator, "model", a.model, "has no model (dm, cdm and cvae-lstm do)");
  return l;
}

void apply_options(ds::Configurable& c, const std::vector<std::string>& assignments,
                   const std::string& flag) {
  for (const auto& a : assignments) {
    try {
      const auto eq = a.find('=');
      if (eq == std::string::npos || eq == 0)
        throw ds::InvalidInput("expected NAME=VALUE, got '" + a + "'");
      c.set_option(a.substr(0, eq), a.substr(eq + 1));
    } catch (const ds::InvalidInput& e) {
      throw ds::InvalidInput(flag + " " + a + ": " + e.what());
    }
  }
}

namespace {
ds::Vec parse_condition(const std::string& text, int k, const std::string& task) {
  std::vector<double> vals;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    char* end = nullptr;
    const double v = std::strtod(item.c_str(), &end);
    if (item.empty() || end != item.c_str() + item.size())
      throw ds::InvalidInput("--condition '" + text + "': '" + item +
                             "' is not a number (expected " + std::to_string(k) +
                             " comma-separated numbers for task '" + task + "')");
    vals.push_back(v);
  }
  ds::Vec y = Eigen::Map<ds::Vec>(vals.data(), static_cast<Eigen::Index>(vals.size()));
  return y;
}
}  // namespace

std::vector<ds::Vec> explicit_conditions(const std::vector<std::string>& texts,
                                         const ds::Task& task) {
  std::vector<ds::Vec> out;
  for (const auto& c : texts) {
    ds::Vec y = parse_condition(c, task.num_conditions(), task.name());
    try {
      task.check_condition(y);
    } catch (const ds::InvalidInput& e) {
      throw ds::InvalidInput("--condition " + c + ": " + e.what());
    }
    out.push_back(y);
  }
  return out;
}

void check_run_flags(const Args& a) {
  if (a.jobs < 0) throw ds::InvalidInput("--jobs " + std::to_string(a.jobs) + ": expected >= 1");
  if (!(a.time_limit >= 0) || !std::isfinite(a.time_limit))
    throw ds::InvalidInput("--time-limit: expected a non-negative number of seconds");
  if (!(a.feas_tol > 0)) throw ds::InvalidInput("--feas-tol: expected a positive number");
  if (!std::isfinite(a.hard_timeout) || (a.hard_timeout < 0 && a.hard_timeout != -1.0))
    throw ds::InvalidInput("--hard-timeout: expected a number of seconds >= 0 (0 = none), got " +
                           std::to_string(a.hard_timeout));
}

double hard_timeout(const Args& a, double time_limit) {
  return a.hard_timeout >= 0 ? a.hard_timeout : (time_limit > 0 ? time_limit * 1.5 + 1.0 : 0.0);
}

}  // namespace dsrun

#include "common.hpp"

#include <algorithm>
#include <cstdio>

namespace dsrun {

ds::PluginChoice plugin_choice(const CommonArgs& a) {
  ds::PluginChoice c;
  c.task = a.task;
  c.solver = a.has_solver ? a.solver : "";  // not given: the task's protocol solver
  c.generator = a.generator;
  c.task_options = a.task_opts;
  c.solver_options = a.solver_opts;
  c.generator_options = a.generator_opts;
  c.data = a.data;
  c.model = a.model;
  return c;
}

Loaded load_plugins(const CommonArgs& a) {
  Loaded l;
  static_cast<ds::Plugins&>(l) = ds::load_plugins(plugin_choice(a));
  // --time-limit as given (collect records it, even <= 0: no limit); else the protocol's.
  l.time_limit = a.has_time_limit ? a.time_limit : ds::protocol_time_limit(l.task->spec(), -1.0);
  // A named solver runs at its plugin's defaults: say so when that drops the protocol's options
  // (two_car with --solver ipopt: Ipopt's L-BFGS instead of the protocol's exact Hessian).
  const ds::TaskSpec& spec = l.task->spec();
  if (a.has_solver && !a.quiet && !spec.protocol_solver_options.empty()) {
    std::string opts;
    for (const auto& o : spec.protocol_solver_options) opts += (opts.empty() ? "" : " ") + o;
    std::fprintf(stderr,
                 "dsrun: note: --solver %s is given, so task '%s's protocol solver options (%s, "
                 "for its protocol solver %s) are not applied; leave --solver out for the "
                 "protocol, or add them with --solver-opt\n",
                 a.solver.c_str(), spec.name.c_str(), opts.c_str(),
                 ds::protocol_solver(spec).c_str());
  }
  return l;
}

ds::RunSettings run_settings(const CommonArgs& a) {
  ds::RunSettings s;
  s.samples = a.samples;
  s.seed = a.seed;
  s.test_conditions = a.conditions;
  if (a.has_time_limit) s.time_limit_s = a.time_limit;
  if (a.hard_timeout != -1.0) s.hard_timeout_s = a.hard_timeout;  // -1: not given
  s.feas_tol = a.feas_tol;
  s.workers = a.jobs;
  s.in_process = a.in_process;
  s.solve = !a.raw_only;
  s.out_dir = a.out;
  s.save_trajectories = a.save_trajectories;
  return s;
}

void check_run_flags(const CommonArgs& a) {
  ds::RunSettings s = run_settings(a);
  s.samples = std::max(s.samples, 1);  // --samples means other things to collect and bench
  s.test_conditions = std::max(s.test_conditions, 0);
  s.save_trajectories = false;
  ds::check(s);
}

double hard_timeout(const CommonArgs& a, double time_limit) {
  return a.hard_timeout >= 0 ? a.hard_timeout : ds::default_hard_timeout(time_limit);
}

}  // namespace dsrun

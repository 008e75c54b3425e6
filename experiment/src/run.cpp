#include "diffusolve/experiment/run.hpp"

#include <cmath>
#include <cstdlib>
#include <sstream>

#include "diffusolve/experiment/mixture.hpp"
#include "diffusolve/files.hpp"
#include "diffusolve/pipeline.hpp"
#include "diffusolve/provenance.hpp"

using nlohmann::json;

namespace ds {

namespace {

// --data FILE / --model FILE: a generator option of that name; an error for generators without.
void set_file_option(Generator& g, const std::string& option, const std::string& value,
                     const std::string& lacks) {
  if (value.empty()) return;
  if (!g.options().has(option))
    throw InvalidInput("--" + option + " " + value + ": generator '" + g.name() + "' " + lacks);
  g.set_option(option, value);
}

Vec parse_condition(const std::string& text, int k, const std::string& task) {
  std::vector<double> vals;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    char* end = nullptr;
    const double v = std::strtod(item.c_str(), &end);
    if (item.empty() || end != item.c_str() + item.size())
      throw InvalidInput("--condition '" + text + "': '" + item + "' is not a number (expected " +
                         std::to_string(k) + " comma-separated numbers for task '" + task + "')");
    vals.push_back(v);
  }
  return Eigen::Map<Vec>(vals.data(), static_cast<Eigen::Index>(vals.size()));
}

}  // namespace

void apply_options(Configurable& c, const std::vector<std::string>& assignments,
                   const std::string& flag) {
  for (const auto& a : assignments) {
    try {
      const auto eq = a.find('=');
      if (eq == std::string::npos || eq == 0)
        throw InvalidInput("expected NAME=VALUE, got '" + a + "'");
      c.set_option(a.substr(0, eq), a.substr(eq + 1));
    } catch (const InvalidInput& e) {
      throw InvalidInput(flag + " " + a + ": " + e.what());
    }
  }
}

Plugins load_plugins(const PluginChoice& choice) {
  Plugins l;
  l.task = load_task(choice.task, &l.task_info);
  const TaskSpec& spec = l.task->spec();
  // The task's protocol solver, with its options, stands in for a solver that was not named.
  const bool protocol = choice.solver.empty();
  const std::string solver = protocol ? protocol_solver(spec) : choice.solver;
  l.solver = load_solver(solver, &l.solver_info);
  if (is_mixture_spec(choice.generator)) {  // uniform:0.3,dm:0.7
    auto mix = std::make_shared<MixtureGenerator>(choice.generator);
    l.generator_info.kind = DS_PLUGIN_GENERATOR;
    l.generator_info.name = mix->name();
    l.generator_info.description = "a mixture of generators";
    for (const auto& c : mix->components())
      l.generator_info.path += (l.generator_info.path.empty() ? "" : ",") + c.info.path;
    l.generator = std::move(mix);
  } else {
    l.generator = load_generator(choice.generator, &l.generator_info);
  }
  apply_options(*l.task, choice.task_options, "--task-opt");
  if (protocol)
    apply_options(*l.solver, spec.protocol_solver_options,
                  "task '" + spec.name + "': protocol solver option");
  apply_options(*l.solver, choice.solver_options, "--solver-opt");
  apply_options(*l.generator, choice.generator_options, "--generator-opt");
  set_file_option(*l.generator, "data", choice.data,
                  "does not read a dataset (optimal-uniform and nearest do)");
  set_file_option(*l.generator, "model", choice.model, "has no model (dm, cdm and cvae-lstm do)");
  return l;
}

std::vector<Vec> parse_conditions(const std::vector<std::string>& texts, const Task& task) {
  std::vector<Vec> out;
  for (const auto& c : texts) {
    Vec y = parse_condition(c, task.num_conditions(), task.name());
    try {
      task.check_condition(y);
    } catch (const InvalidInput& e) {
      throw InvalidInput("--condition " + c + ": " + e.what());
    }
    out.push_back(y);
  }
  return out;
}

double default_hard_timeout(double time_limit_s) {
  return time_limit_s > 0 ? time_limit_s * 1.5 + 1.0 : 0.0;
}

void check(const RunSettings& s) {
  if (s.samples < 1)
    throw InvalidInput("--samples " + std::to_string(s.samples) + ": expected at least 1");
  if (s.test_conditions < 0)
    throw InvalidInput("--conditions " + std::to_string(s.test_conditions) + ": expected >= 1");
  if (s.workers < 0) throw InvalidInput("--jobs " + std::to_string(s.workers) + ": expected >= 1");
  if (s.time_limit_s && (!(*s.time_limit_s >= 0) || !std::isfinite(*s.time_limit_s)))
    throw InvalidInput("--time-limit: expected a non-negative number of seconds");
  if (!(s.feas_tol > 0)) throw InvalidInput("--feas-tol: expected a positive number");
  if (s.hard_timeout_s && (!std::isfinite(*s.hard_timeout_s) || *s.hard_timeout_s < 0))
    throw InvalidInput("--hard-timeout: expected a number of seconds >= 0 (0 = none), got " +
                       std::to_string(*s.hard_timeout_s));
  if (s.save_trajectories && s.out_dir.empty())
    throw InvalidInput("--save-trajectories needs --out DIR (it writes DIR/trajectories.jsonl)");
}

ExperimentRequest run_request(const Task& task, const RunSettings& s, RunOutcome& out) {
  out.time_limit_s = protocol_time_limit(task.spec(), s.time_limit_s.value_or(-1.0));
  ExperimentRequest req;
  req.conditions = s.conditions.empty() ? task.test_conditions(s.test_conditions) : s.conditions;
  req.samples = s.samples;
  req.seed = s.seed;
  req.context.time_limit_s = out.time_limit_s;
  req.verify.constraint_tol = s.feas_tol;
  req.pool.workers = s.workers;
  req.pool.in_process = s.in_process;
  req.solve = s.solve;
  req.pool.hard_timeout_s =
      s.hard_timeout_s ? *s.hard_timeout_s : default_hard_timeout(out.time_limit_s);
  out.workers = s.in_process ? 1 : (s.workers > 0 ? s.workers : available_cores());
  return req;
}

RunOutcome run(const Plugins& p, const RunSettings& s, const ProgressFn& progress) {
  check(s);
  const Task& task = *p.task;
  RunOutcome out;
  const ExperimentRequest req = run_request(task, s, out);
  std::optional<RecordWriter> writer;
  if (!s.out_dir.empty()) {
    make_output_dir(s.out_dir);
    out.records_path =
        s.out_dir + "/records." + (s.records_format == RecordFormat::kCsv ? "csv" : "jsonl");
    writer.emplace(out.records_path, s.records_format);
  }
  out.result =
      run_experiment(task, *p.generator, *p.solver, req, progress, [&](const ExperimentRecord& r) {
        if (writer) writer->write(r);
      });
  if (writer) writer->close();
  finish_run(p, s, req, out);
  return out;
}

void finish_run(const Plugins& p, const RunSettings& s, const ExperimentRequest& req,
                RunOutcome& out) {
  const Task& task = *p.task;
  json prov = {
      {"seed", s.seed},
      {"git_revision", git_revision()},
      {"diffusolve_version", version()},
      {"command", s.command_line},
      {"timestamp_utc", utc_timestamp()},
      {"machine", machine_json()},
      {"workers", out.workers},
      {"time_limit_s", out.time_limit_s},
      {"hard_timeout_s", req.pool.hard_timeout_s},
      {"verify",
       {{"constraint_tol", req.verify.constraint_tol}, {"bound_tol", req.verify.bound_tol}}},
  };
  prov.update(plugins_provenance(task, *p.solver, *p.generator, p.task_info, p.solver_info,
                                 p.generator_info));
  out.summary = {{"task", task.name()},
                 {"generator", p.generator_info.name},
                 {"solver", p.solver_info.name},
                 {"seed", s.seed},
                 {"conditions", static_cast<int>(req.conditions.size())},
                 {"raw_only", !s.solve}};
  out.summary.update(summary_json(out.result.summary));
  if (out.interrupted) out.summary["interrupted"] = true;
  out.summary["provenance"] = prov;
  if (!s.out_dir.empty()) {
    write_text_atomic(s.out_dir + "/summary.json", out.summary.dump(2) + "\n");
    if (s.save_trajectories)
      write_trajectories(s.out_dir + "/trajectories.jsonl", task, req.conditions,
                         out.result.records);
  }
}

}  // namespace ds

#include "diffusolve/experiment/bench.hpp"

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>

#include "diffusolve/files.hpp"
#include "diffusolve/pipeline.hpp"
#include "diffusolve/provenance.hpp"

using nlohmann::json;

namespace ds {

namespace {

/// SHA-256 of a plugin binary, hashed once per path.
std::string plugin_sha256(const std::string& path) {
  static std::mutex m;
  static std::map<std::string, std::string> cache;
  const std::lock_guard<std::mutex> lock(m);
  auto it = cache.find(path);
  if (it == cache.end()) it = cache.emplace(path, sha256_file(path)).first;
  return it->second;
}

/// Finishes a cell whose last result arrived: records.jsonl.part renamed to records.jsonl, then
/// summary.json (with the key) written atomically, the marker that the cell is done.
void finish_cell(PendingCell& p, int workers, double wall_s) {
  BenchCell& c = *p.cell;
  const std::string part = c.dir + "/records.jsonl.part";
  p.part->close();
  std::vector<ExperimentRecord> mapped = std::move(p.plan.records);
  for (auto& r : mapped) r.condition = p.condition_map.at(static_cast<std::size_t>(r.condition));
  const Task& task = *p.task->task;
  const VendiKernel kernel = vendi_kernel(task.lower_bounds(), task.upper_bounds());
  const SolutionMetric same =
      solution_metric(task.lower_bounds(), task.upper_bounds(), p.req.distinct_tol);
  ExperimentSummary s = summarise(mapped, p.task->conditions, same, &kernel);
  s.wall_time_s = wall_s;
  replace_file(part, c.dir + "/records.jsonl");
  json summary = {{"task", c.task},
                  {"generator", c.generator},
                  {"solver", c.solver},
                  {"seed", c.seed},
                  {"conditions", static_cast<int>(p.condition_map.size())},
                  {"cell_key", c.key}};
  summary.update(summary_json(s));
  json prov = {
      {"git_revision", git_revision()},
      {"timestamp_utc", utc_timestamp()},
      {"machine", machine_json()},
      {"workers", workers},
      {"time_limit_s", c.time_limit},
      {"hard_timeout_s", p.req.pool.hard_timeout_s},
      {"verify",
       {{"constraint_tol", p.req.verify.constraint_tol}, {"bound_tol", p.req.verify.bound_tol}}}};
  prov.update(plugins_provenance(task, *p.solver, *p.generator, p.task->info, *p.solver_info,
                                 *p.generator_info));
  summary["provenance"] = prov;
  write_text_atomic(c.dir + "/summary.json", summary.dump(2) + "\n");
  c.summary = std::move(summary);
  c.records = std::move(mapped);
  c.done = true;
}

}  // namespace

std::string cell_dir(const std::string& out, const BenchCell& c) {
  return out + "/cells/" + c.task + "/" + c.solver + "/" + c.generator + "/seed-" +
         std::to_string(c.seed);
}

std::vector<BenchCell> plan_cells(const Sweep& sweep, const std::vector<BenchTask>& tasks,
                                  const std::string& out,
                                  const std::function<std::string(const BenchCell&)>& key_of) {
  std::vector<BenchCell> cells;
  const auto add = [&](const BenchTask& t, const std::string& solver, const std::string& gen,
                       std::uint64_t seed, double limit) {
    BenchCell c;
    c.task = t.name;
    c.solver = solver;
    c.generator = gen;
    c.seed = seed;
    c.samples = sweep.samples_for(t.name);
    c.time_limit = limit;
    c.dir = cell_dir(out, c);
    if (gen != kOracle) c.key = key_of(c);
    cells.push_back(std::move(c));
  };
  const bool has_uniform = std::find(sweep.generators.begin(), sweep.generators.end(), "uniform") !=
                           sweep.generators.end();
  for (const auto& t : tasks) {
    const double limit = protocol_time_limit(t.task->spec(), sweep.time_limit_for(t.name));
    std::vector<std::string> gens = sweep.generators;
    if (sweep.oracle) gens.push_back(kOracle);
    for (const auto& s : t.solvers)
      for (const auto& g : gens)
        for (auto seed : sweep.seed_list()) add(t, s, g, seed, limit);
    // The baseline solver settings: the uniform generator only, no oracle.
    if (has_uniform)
      for (const auto& s : t.baseline_solvers)
        for (auto seed : sweep.seed_list()) add(t, s, "uniform", seed, limit);
  }
  return cells;
}

json cell_key_json(const BenchCell& c, const BenchTask& t, const Solver& solver,
                   const PluginDescription& solver_info, const Generator& gen,
                   const PluginDescription& generator_info, double feas_tol) {
  json conds = json::array();
  for (const auto& y : t.conditions) conds.push_back(vec_json(y));
  return {{"task", c.task},
          {"solver", c.solver},
          {"generator", c.generator},
          {"seed", c.seed},
          {"samples", c.samples},
          {"time_limit", c.time_limit},
          {"conditions", conds},
          {"task_options", options_json(t.task->options())},
          {"solver_options", options_json(solver.options())},
          {"generator_options", options_json(gen.options())},
          {"generator_provenance", gen.provenance()},
          {"feas_tol", feas_tol},
          {"binaries",
           {{"task", plugin_sha256(t.info.path)},
            {"solver", plugin_sha256(solver_info.path)},
            {"generator", plugin_sha256(generator_info.path)}}},
          {"protocol", 1}};
}

std::string cell_key(const json& key_json) {
  return sha256_hex(key_json.dump());
}

bool load_done_cell(BenchCell& c) {
  const std::string sp = c.dir + "/summary.json";
  if (!file_exists(sp)) return false;
  json s;
  try {
    std::ifstream in(sp);
    s = json::parse(in);
  } catch (const std::exception&) {
    return false;  // unreadable: the cell is run again
  }
  if (!s.is_object() || !s.contains("cell_key") || !s["cell_key"].is_string() ||
      s["cell_key"].get<std::string>() != c.key)
    return false;
  c.skipped = s.value("skipped", std::string());
  if (c.skipped.empty()) {
    if (!file_exists(c.dir + "/records.jsonl")) return false;
    c.records = read_records(c.dir + "/records.jsonl");
  }
  c.summary = std::move(s);
  c.done = true;
  return true;
}

void write_skipped_cell(BenchCell& c, const std::string& why) {
  make_output_dir(c.dir);
  json summary = {
      {"task", c.task},    {"generator", c.generator}, {"solver", c.solver}, {"seed", c.seed},
      {"cell_key", c.key}, {"skipped", why},           {"samples", 0},       {"successes", 0}};
  write_text_atomic(c.dir + "/summary.json", summary.dump(2) + "\n");
  c.summary = std::move(summary);
  c.skipped = why;
  c.done = true;
}

std::string oracle_reference_text(const BenchTask& t, const std::vector<BenchCell>& cells) {
  const auto main_solver = [&](const BenchCell& c) {
    return std::find(t.solvers.begin(), t.solvers.end(), c.solver) != t.solvers.end();
  };
  bool any_uniform = false;
  for (const auto& c : cells)
    any_uniform = any_uniform || (c.task == t.name && c.generator == "uniform" && main_solver(c));
  std::string text;
  for (const auto& c : cells) {
    if (c.task != t.name || c.generator == kOracle || !c.done || !c.skipped.empty() ||
        !main_solver(c))
      continue;
    if (any_uniform && c.generator != "uniform") continue;
    // In index order: a cell run now holds its records in plan order, one read back in the
    // order they completed.
    std::vector<const ExperimentRecord*> ok;
    for (const ExperimentRecord& r : c.records)
      if (r.success) ok.push_back(&r);
    std::sort(ok.begin(), ok.end(),
              [](const auto* a, const auto* b) { return a->index < b->index; });
    for (const ExperimentRecord* r : ok) text += record_json(*r).dump() + "\n";
  }
  return text;
}

int oracle_cell_samples(int per_cell, int conditions, const std::vector<int>& covered) {
  if (conditions < 1) return 0;
  int samples = 0;
  for (int ci : covered) samples += per_cell / conditions + (ci < per_cell % conditions ? 1 : 0);
  return samples;
}

void run_cells(std::vector<std::unique_ptr<PendingCell>>& group, int workers, bool in_process,
               double hard_timeout_s, const std::function<void(const PendingCell&)>& on_done,
               const std::function<void(int)>& on_result) {
  if (group.empty()) return;
  std::vector<Job> jobs;
  for (auto& p : group) {
    p->offset = jobs.size();
    for (Job j : p->plan.jobs) {
      j.index += static_cast<int>(p->offset);
      jobs.push_back(std::move(j));
    }
  }
  const auto owner = [&](int global) -> PendingCell& {
    std::size_t k = group.size() - 1;
    while (group[k]->offset > static_cast<std::size_t>(global)) --k;
    return *group[k];
  };
  PoolOptions po;
  po.workers = workers;
  po.in_process = in_process;  // no worker processes at all (debugging)
  po.hard_timeout_s = hard_timeout_s;
  WorkerPool pool(
      [&](const Job& gj) {
        PendingCell& p = owner(gj.index);
        Job j = gj;
        j.index -= static_cast<int>(p.offset);
        JobResult r = run_job(*p.task->task, *p.solver, j, p.plan.context_of(j), p.req);
        r.index = gj.index;
        return r;
      },
      po);
  auto last = std::chrono::steady_clock::now();
  pool.run(jobs, [&](const JobResult& gr, std::size_t) {
    PendingCell& p = owner(gr.index);
    ExperimentRecord& rec = p.plan.records.at(static_cast<std::size_t>(gr.index) - p.offset);
    rec.job = gr;
    rec.job.index = rec.index;
    rec.success = is_success(gr.result.status, gr.final);
    if (rec.success) ++p.successes;
    if (!p.part) {
      make_output_dir(p.cell->dir);
      p.part.emplace(p.cell->dir + "/records.jsonl.part");
    }
    ExperimentRecord m = rec;
    m.condition = p.condition_map.at(static_cast<std::size_t>(rec.condition));
    p.part->write(m);
    on_result(rec.success ? 1 : 0);
    if (++p.done == p.plan.jobs.size()) {
      // The cell's wall time: since the previous cell of the group finished (or the start).
      const auto now = std::chrono::steady_clock::now();
      finish_cell(p, workers, std::chrono::duration<double>(now - last).count());
      last = now;
      on_done(p);
    }
  });
}

}  // namespace ds

// dsrun bench: the paper's tables and figures for every task x solver x generator x seed.
//
// Every cell runs the same protocol as `dsrun run` (the task's test conditions, the cell's seed,
// the same per-solve time limit and the same verification) and leaves DIR/cells/.../records.jsonl
// and summary.json. A cell is done when its summary.json carries the cell's key (a hash of all
// that determines its result), so an interrupted sweep resumes where it stopped and a changed
// sweep reruns only the cells it changed. Plugins and models are loaded once and reused by every
// cell; each cell keeps every core busy with worker processes. Under mpirun the cells are dealt
// to the ranks; rank 0 writes the oracle references and the report.
#include <sys/stat.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <memory>
#include <numeric>
#include <set>

#include "bench.hpp"
#include "commands.hpp"
#include "diffusolve/files.hpp"
#include "diffusolve/pipeline.hpp"
#include "diffusolve/provenance.hpp"
#include "mpi_env.hpp"
#include "progress.hpp"

using nlohmann::json;

namespace dsrun {

namespace {

void make_dirs(const std::string& path) {
  std::string p;
  std::size_t pos = 0;
  while (pos != std::string::npos) {
    pos = path.find('/', pos + 1);
    p = path.substr(0, pos);
    if (!p.empty()) ::mkdir(p.c_str(), 0755);
  }
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0 || !S_ISDIR(st.st_mode))
    throw ds::InvalidInput("--out: cannot create the directory " + path);
}

bool file_exists(const std::string& p) {
  struct stat st {};
  return ::stat(p.c_str(), &st) == 0;
}

/// Flags override the sweep file (or the shipped default sweep).
Sweep resolve_sweep(const Args& a) {
  Sweep s = load_sweep(a.sweep.empty() ? "default" : a.sweep);
  if (!a.bench_tasks.empty()) s.tasks = a.bench_tasks;
  if (!a.bench_generators.empty()) s.generators = a.bench_generators;
  if (!a.bench_solvers.empty()) s.solvers = a.bench_solvers;
  if (a.has_samples) {
    if (a.samples < 1)
      throw ds::InvalidInput("--samples " + std::to_string(a.samples) +
                             ": expected at least 1 guess per cell");
    s.samples = a.samples;
    s.task_samples.clear();
  }
  if (a.has_seeds) {
    if (a.bench_seeds < 1 || a.bench_seeds > 1000)
      throw ds::InvalidInput("--seeds " + std::to_string(a.bench_seeds) + ": expected 1 .. 1000");
    s.seeds = a.bench_seeds;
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

/// Sweep options for a plugin: "NAME" applies to every task, "NAME@TASK" to one.
void apply_table(ds::Configurable& c, const OptionTable& table, const std::string& plugin,
                 const std::string& task, const std::string& what) {
  for (const std::string& key : {plugin, plugin + "@" + task}) {
    const auto it = table.find(key);
    if (it == table.end()) continue;
    for (const auto& [name, value] : it->second) {
      try {
        c.set_option(name, value);
      } catch (const ds::InvalidInput& e) {
        throw ds::InvalidInput("sweep " + what + "." + key + "." + name + ": " + e.what());
      }
    }
  }
}

/// --solver-opt / --generator-opt NAME=VALUE in a sweep: applied to every plugin that has NAME.
void apply_flag_options(const std::vector<ds::Configurable*>& targets,
                        const std::vector<std::string>& assignments, const std::string& flag) {
  for (const auto& as : assignments) {
    const auto eq = as.find('=');
    if (eq == std::string::npos || eq == 0)
      throw ds::InvalidInput(flag + " " + as + ": expected NAME=VALUE");
    const std::string name = as.substr(0, eq);
    int applied = 0;
    for (auto* t : targets)
      if (t->options().has(name)) {
        apply_options(*t, {as}, flag);
        ++applied;
      }
    if (applied == 0)
      throw ds::InvalidInput(flag + " " + as + ": no plugin of the sweep has an option '" + name +
                             "'");
  }
}

std::string cell_dir(const std::string& out, const BenchCell& c) {
  return out + "/cells/" + c.task + "/" + c.solver + "/" + c.generator + "/seed-" +
         std::to_string(c.seed);
}

/// The cell is done when DIR/.../summary.json holds its key; its records are read back.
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
  if (s.value("cell_key", std::string()) != c.key) return false;
  c.summary = s;
  c.skipped = s.value("skipped", std::string());
  if (c.skipped.empty()) {
    if (!file_exists(c.dir + "/records.jsonl")) return false;
    c.records = read_records(c.dir + "/records.jsonl");
  }
  c.done = true;
  return true;
}

/// A generator prepared once for its task (model loaded) and reused by every cell of the sweep:
/// run_experiment's prepare() is then free.
class Prepared final : public ds::Generator {
 public:
  explicit Prepared(ds::Generator& g) : g_(g) { options_ = g.options(); }
  std::string name() const override { return g_.name(); }
  void prepare(const ds::Task&) override {}
  ds::Mat generate(const ds::Task& t, const ds::Vec& y, int count, std::uint64_t seed) override {
    return g_.generate(t, y, count, seed);
  }
  ds::StartHint hint() const override { return g_.hint(); }
  std::string provenance() const override { return g_.provenance(); }

 private:
  ds::Generator& g_;
};

struct Plugins {
  // (task, solver) -> loaded solver with the sweep's options
  std::map<std::pair<std::string, std::string>, std::shared_ptr<ds::Solver>> solvers;
  std::map<std::string, ds::PluginDescription> solver_info;
  // (task, generator) -> loaded and prepared generator
  std::map<std::pair<std::string, std::string>, std::shared_ptr<ds::Generator>> generators;
  std::map<std::pair<std::string, std::string>, ds::PluginDescription> generator_info;
};

/// SHA-256 of a plugin binary, hashed once per path.
const std::string& plugin_sha256(const std::string& path) {
  static std::map<std::string, std::string> cache;
  auto it = cache.find(path);
  if (it == cache.end()) it = cache.emplace(path, ds::sha256_file(path)).first;
  return it->second;
}

/// A cell's key: everything its records depend on. Besides the cell's coordinates and every
/// plugin's options, the SHA-256 of the task, solver and generator binaries (so a resume never
/// mixes records of different code) and the generator's provenance (its model or solution
/// bank and that file's SHA-256).
json cell_key_json(const BenchCell& c, const BenchTask& t, const ds::Solver& solver,
                   const ds::PluginDescription& solver_info, const ds::Generator& gen,
                   const ds::PluginDescription& generator_info, double feas_tol) {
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

/// A cell to run: its guesses (planned in this process) and where its results go.
struct Pending {
  BenchCell* cell = nullptr;
  const BenchTask* task = nullptr;
  const ds::Solver* solver = nullptr;
  const ds::PluginDescription *solver_info = nullptr, *generator_info = nullptr;
  ds::Generator* generator = nullptr;
  std::vector<int> condition_map;  ///< the request's condition index -> the task's
  ds::ExperimentRequest req;
  ds::ExperimentPlan plan;
  std::size_t offset = 0;  ///< index of its first job in the group's pool
  std::size_t done = 0;
  int successes = 0;
  std::ofstream part;
};

/// Finishes a cell whose last result arrived: records.jsonl.part renamed to records.jsonl, then
/// summary.json (with the key) written atomically, the marker that the cell is done.
void finish_cell(Pending& p, int workers, double wall_s) {
  BenchCell& c = *p.cell;
  const std::string part = c.dir + "/records.jsonl.part";
  p.part.close();
  if (!p.part) throw ds::InvalidInput("--out: cannot write " + part);
  std::vector<ds::ExperimentRecord> mapped = std::move(p.plan.records);
  for (auto& r : mapped) r.condition = p.condition_map.at(static_cast<std::size_t>(r.condition));
  const ds::VendiKernel kernel =
      ds::vendi_kernel(p.task->task->lower_bounds(), p.task->task->upper_bounds());
  const ds::SolutionMetric same = ds::solution_metric(
      p.task->task->lower_bounds(), p.task->task->upper_bounds(), p.req.distinct_tol);
  ds::ExperimentSummary s = ds::summarise(mapped, p.task->conditions, same, &kernel);
  s.wall_time_s = wall_s;
  ds::replace_file(part, c.dir + "/records.jsonl");
  json summary = {{"task", c.task},
                  {"generator", c.generator},
                  {"solver", c.solver},
                  {"seed", c.seed},
                  {"conditions", static_cast<int>(p.condition_map.size())},
                  {"cell_key", c.key}};
  summary.update(summary_json(s));
  json prov = {
      {"git_revision", ds::git_revision()},
      {"timestamp_utc", ds::utc_timestamp()},
      {"machine", machine_json()},
      {"workers", workers},
      {"time_limit_s", c.time_limit},
      {"hard_timeout_s", p.req.pool.hard_timeout_s},
      {"verify",
       {{"constraint_tol", p.req.verify.constraint_tol}, {"bound_tol", p.req.verify.bound_tol}}}};
  prov.update(plugins_provenance(*p.task->task, *p.solver, *p.generator, p.task->info,
                                 *p.solver_info, *p.generator_info));
  summary["provenance"] = prov;
  ds::write_text_atomic(c.dir + "/summary.json", summary.dump(2) + "\n");
  c.summary = std::move(summary);
  c.records = std::move(mapped);
  c.done = true;
}

/// Runs the cells of one task in one pool of worker processes: the next cell's solves start
/// while the last ones of the previous cell are still running, so no core idles between cells.
/// Each cell's records stream to its records.jsonl.part as they arrive.
void run_group(std::vector<std::unique_ptr<Pending>>& group, int workers, bool in_process,
               double hard_timeout_s, const std::function<void(const Pending&)>& on_done,
               const std::function<void(int)>& on_result) {
  if (group.empty()) return;
  std::vector<ds::Job> jobs;
  for (auto& p : group) {
    p->offset = jobs.size();
    for (ds::Job j : p->plan.jobs) {
      j.index += static_cast<int>(p->offset);
      jobs.push_back(std::move(j));
    }
  }
  const auto owner = [&](int global) -> Pending& {
    std::size_t k = group.size() - 1;
    while (group[k]->offset > static_cast<std::size_t>(global)) --k;
    return *group[k];
  };
  ds::PoolOptions po;
  po.workers = workers;
  po.in_process = in_process;  // --in-process: no worker processes at all (debugging)
  po.hard_timeout_s = hard_timeout_s;
  ds::WorkerPool pool(
      [&](const ds::Job& gj) {
        Pending& p = owner(gj.index);
        ds::Job j = gj;
        j.index -= static_cast<int>(p.offset);
        ds::JobResult r = ds::run_job(*p.task->task, *p.solver, j, p.plan.context, p.req);
        r.index = gj.index;
        return r;
      },
      po);
  auto last = std::chrono::steady_clock::now();
  pool.run(jobs, [&](const ds::JobResult& gr, std::size_t) {
    Pending& p = owner(gr.index);
    ds::ExperimentRecord& rec = p.plan.records.at(static_cast<std::size_t>(gr.index) - p.offset);
    rec.job = gr;
    rec.job.index = rec.index;
    rec.success = ds::is_success(gr.result.status, gr.final);
    if (rec.success) ++p.successes;
    if (!p.part.is_open()) {
      make_dirs(p.cell->dir);
      p.part.open(p.cell->dir + "/records.jsonl.part", std::ios::trunc);
      if (!p.part)
        throw ds::InvalidInput("--out: cannot write " + p.cell->dir + "/records.jsonl.part");
    }
    ds::ExperimentRecord m = rec;
    m.condition = p.condition_map.at(static_cast<std::size_t>(rec.condition));
    p.part << record_json(m).dump() << '\n';
    p.part.flush();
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

void write_skipped(BenchCell& c, const std::string& why) {
  make_dirs(c.dir);
  json summary = {
      {"task", c.task},    {"generator", c.generator}, {"solver", c.solver}, {"seed", c.seed},
      {"cell_key", c.key}, {"skipped", why},           {"samples", 0},       {"successes", 0}};
  ds::write_text_atomic(c.dir + "/summary.json", summary.dump(2) + "\n");
  c.summary = std::move(summary);
  c.skipped = why;
  c.done = true;
}

/// The oracle's reference optima of a task: the verified solutions of its uniform cells (the
/// reference multi-start; every cell of the task when the sweep has no uniform row), copied
/// line by line from their records.jsonl (so the file, and the oracle cells' keys, are the same
/// whether the cells ran now or earlier). The baseline solver settings' cells do not count:
/// the reference is the same whatever baselines a sweep adds.
void write_oracle_reference(const std::string& out, const BenchTask& t,
                            const std::vector<BenchCell>& cells) {
  const std::string& task = t.name;
  const auto main_solver = [&](const BenchCell& c) {
    return std::find(t.solvers.begin(), t.solvers.end(), c.solver) != t.solvers.end();
  };
  bool any_uniform = false;
  for (const auto& c : cells)
    any_uniform = any_uniform || (c.task == task && c.generator == "uniform" && main_solver(c));
  std::string text;
  for (const auto& c : cells) {
    if (c.task != task || c.generator == kOracle || !c.done || !c.skipped.empty() ||
        !main_solver(c))
      continue;
    if (any_uniform && c.generator != "uniform") continue;
    std::ifstream in(c.dir + "/records.jsonl");
    std::string line;
    while (std::getline(in, line)) {
      if (line.empty()) continue;
      try {
        if (json::parse(line).value("success", false)) text += line + "\n";
      } catch (const std::exception&) {
        // read_records already refused unreadable files when the cell was loaded
      }
    }
  }
  make_dirs(out + "/oracle");
  ds::write_text_atomic(out + "/oracle/" + task + ".reference.jsonl", text);
}

std::string fmt_seconds(double s) {
  char b[32];
  std::snprintf(b, sizeof b, "%.3g s", s);
  return b;
}

}  // namespace

int cmd_bench(const Args& a, const std::string& command_line) {
  const auto t_start = std::chrono::steady_clock::now();
  check_run_flags(a);
  Sweep sweep = resolve_sweep(a);
  struct MpiGuard {
    Mpi m;
    ~MpiGuard() { mpi_stop(m); }
  } mg;
  mg.m = mpi_start();
  const Mpi& mpi = mg.m;
  const bool root = mpi.rank == 0;
  const bool show = root && !a.quiet;
  const std::string out = a.out.empty() ? "bench-report" : a.out;

  // Load every plugin and model once, before any cell runs: a missing model or a bad option is
  // refused here, not after hours of solving.
  std::vector<BenchTask> tasks;
  Plugins pl;
  std::vector<ds::Configurable*> solver_targets, generator_targets;
  for (const auto& name : sweep.tasks) {
    BenchTask t;
    t.name = name;
    t.task = ds::load_task(name, &t.info);
    t.name = t.task->name();
    apply_table(*t.task, sweep.task_options, t.name, t.name, "task_options");
    apply_options(*t.task, a.task_opts, "--task-opt");
    t.conditions = t.task->test_conditions(0);
    const ds::TaskSpec& spec = t.task->spec();
    for (const auto& s : sweep.solvers) {
      const std::string resolved =
          s == "protocol" ? (spec.protocol_solver.empty() ? "ipopt" : spec.protocol_solver) : s;
      if (std::find(t.solvers.begin(), t.solvers.end(), resolved) == t.solvers.end())
        t.solvers.push_back(resolved);
      if (!pl.solvers.count({t.name, resolved})) {  // one instance per task: NAME@TASK options
        ds::PluginDescription d;
        auto solver = ds::load_solver(resolved, &d);
        apply_table(*solver, sweep.solver_options, resolved, t.name, "solver_options");
        pl.solvers[{t.name, resolved}] = solver;
        pl.solver_info[resolved] = d;
        solver_targets.push_back(solver.get());
      }
    }
    for (const auto& b : sweep.baseline_solvers) {
      if (!b.applies_to(t.name)) continue;
      if (std::find(t.solvers.begin(), t.solvers.end(), b.label) != t.solvers.end())
        throw ds::InvalidInput("sweep baseline_solvers." + b.label + ": task '" + t.name +
                               "' already runs a solver of that name; give the setting its own "
                               "label");
      ds::PluginDescription d;
      auto solver = ds::load_solver(b.solver, &d);
      for (const auto& [option, value] : b.options) {
        try {
          solver->set_option(option, value);
        } catch (const ds::InvalidInput& e) {
          throw ds::InvalidInput("sweep baseline_solvers." + b.label + ".options." + option + ": " +
                                 e.what());
        }
      }
      t.baseline_solvers.push_back(b.label);
      pl.solvers[{t.name, b.label}] = solver;
      pl.solver_info[b.label] = d;
      solver_targets.push_back(solver.get());
    }
    std::vector<std::string> gens = sweep.generators;
    if (sweep.oracle) gens.push_back(kOracle);
    for (const auto& g : gens) {
      ds::PluginDescription d;
      auto gen = ds::load_generator(g == kOracle ? "perturbed" : g, &d);
      if (g == kOracle) {
        gen->set_option("sigma", "0");
        gen->set_option("hint", "near_optimal");
      } else {
        apply_table(*gen, sweep.generator_options, g, t.name, "generator_options");
        generator_targets.push_back(gen.get());
      }
      pl.generators[{t.name, g}] = gen;
      pl.generator_info[{t.name, g}] = d;
    }
    tasks.push_back(std::move(t));
  }
  apply_flag_options(solver_targets, a.solver_opts, "--solver-opt");
  apply_flag_options(generator_targets, a.generator_opts, "--generator-opt");
  for (const auto& t : tasks)
    for (const auto& g : sweep.generators) {
      auto& gen = pl.generators.at({t.name, g});
      try {
        gen->prepare(*t.task);
      } catch (const ds::InvalidInput& e) {
        throw ds::InvalidInput("bench: generator '" + g + "' for task '" + t.name +
                               "': " + e.what());
      }
    }

  // Everything is loaded and checked: only now does DIR come into being (a refused sweep
  // leaves nothing behind).
  if (root) make_dirs(out);
  mpi_barrier(mpi);

  const int workers = a.in_process ? 1 : (sweep.jobs > 0 ? sweep.jobs : ds::available_cores());
  std::vector<BenchCell> cells;
  const auto task_named = [&](const std::string& name) -> const BenchTask& {
    for (const auto& t : tasks)
      if (t.name == name) return t;
    throw std::logic_error("bench: unknown task " + name);
  };
  const auto key_json_of = [&](const BenchCell& c) {
    return cell_key_json(c, task_named(c.task), *pl.solvers.at({c.task, c.solver}),
                         pl.solver_info.at(c.solver), *pl.generators.at({c.task, c.generator}),
                         pl.generator_info.at({c.task, c.generator}), a.feas_tol);
  };
  const auto key_of = [&](const BenchCell& c) { return ds::sha256_hex(key_json_of(c).dump()); };
  for (const auto& t : tasks) {
    const double spec_limit = t.task->spec().protocol_time_limit;
    const double limit =
        sweep.time_limit_for(t.name) >= 0 ? sweep.time_limit_for(t.name) : spec_limit;
    std::vector<std::string> gens = sweep.generators;
    if (sweep.oracle) gens.push_back(kOracle);
    for (const auto& s : t.solvers)
      for (const auto& g : gens)
        for (auto seed : sweep.seed_list()) {
          BenchCell c;
          c.task = t.name;
          c.solver = s;
          c.generator = g;
          c.seed = seed;
          c.samples = sweep.samples_for(t.name);
          c.time_limit = limit;
          c.dir = cell_dir(out, c);
          if (g != kOracle) c.key = key_of(c);
          cells.push_back(std::move(c));
        }
    // The baseline solver settings: the uniform generator only, no oracle.
    if (std::find(sweep.generators.begin(), sweep.generators.end(), "uniform") !=
        sweep.generators.end())
      for (const auto& s : t.baseline_solvers)
        for (auto seed : sweep.seed_list()) {
          BenchCell c;
          c.task = t.name;
          c.solver = s;
          c.generator = "uniform";
          c.seed = seed;
          c.samples = sweep.samples_for(t.name);
          c.time_limit = limit;
          c.dir = cell_dir(out, c);
          c.key = key_of(c);
          cells.push_back(std::move(c));
        }
  }

  std::size_t total = 0, base = 0;
  int resumed = 0, run_count = 0;
  for (std::size_t i = 0; i < cells.size(); ++i) {
    if (static_cast<int>(i % static_cast<std::size_t>(mpi.size)) != mpi.rank) continue;
    total += static_cast<std::size_t>(cells[i].samples);
  }
  if (show)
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
  ProgressBar bar(mpi.active ? "rank 0 bench" : "bench", show && !a.no_progress);
  std::size_t done_so_far = 0;
  int ok_so_far = 0;
  std::map<std::size_t, std::vector<int>> oracle_map;  // cell index -> covered conditions

  const auto run_phase = [&](bool oracle_phase) {
    for (const auto& t : tasks) {
      std::vector<std::unique_ptr<Pending>> group;
      double hard = 0;
      for (std::size_t i = 0; i < cells.size(); ++i) {
        BenchCell& c = cells[i];
        if (c.task != t.name || (c.generator == kOracle) != oracle_phase) continue;
        if (static_cast<int>(i % static_cast<std::size_t>(mpi.size)) != mpi.rank) continue;
        std::vector<int> cmap(t.conditions.size());
        std::iota(cmap.begin(), cmap.end(), 0);
        if (oracle_phase) cmap = oracle_map.at(i);
        if (load_done_cell(c)) {
          base += static_cast<std::size_t>(c.samples);
          done_so_far += static_cast<std::size_t>(c.samples);
          ++resumed;
          continue;
        }
        if (a.report_only) continue;
        if (oracle_phase && (cmap.empty() || c.samples == 0)) {
          write_skipped(c,
                        "no verified reference optimum for any condition (the uniform cells "
                        "found none)");
          continue;
        }
        auto& gen = *pl.generators.at({c.task, c.generator});
        if (oracle_phase && group.empty()) {
          gen.set_option("reference", out + "/oracle/" + c.task + ".reference.jsonl");
          gen.prepare(*t.task);
        }
        auto p = std::make_unique<Pending>();
        p->cell = &c;
        p->task = &t;
        p->solver = pl.solvers.at({c.task, c.solver}).get();
        p->solver_info = &pl.solver_info.at(c.solver);
        p->generator_info = &pl.generator_info.at({c.task, c.generator});
        p->generator = &gen;
        p->condition_map = cmap;
        for (int ci : cmap) p->req.conditions.push_back(t.conditions.at(ci));
        p->req.samples = c.samples;
        p->req.seed = c.seed;
        p->req.context.time_limit_s = c.time_limit;
        p->req.verify.constraint_tol = a.feas_tol;
        p->req.pool.workers = workers;
        p->req.pool.in_process = a.in_process;
        p->req.pool.hard_timeout_s = hard_timeout(a, c.time_limit);
        hard = std::max(hard, p->req.pool.hard_timeout_s);
        Prepared prepared(gen);  // the model was loaded once, up front
        p->plan = ds::plan_experiment(*t.task, prepared, p->req);
        group.push_back(std::move(p));
      }
      if (group.empty()) continue;
      if (show) {
        std::size_t guesses = 0;
        for (const auto& p : group) guesses += p->plan.jobs.size();
        std::fprintf(stderr, "%s%s: %zu cells, %zu guesses%s\n", bar.break_line() ? "\n" : "",
                     t.name.c_str(), group.size(), guesses,
                     hard > 0 ? (", hard cut-off " + fmt_seconds(hard)).c_str() : "");
      }
      run_group(
          group, workers, a.in_process, hard,
          [&](const Pending& p) {
            ++run_count;
            if (!show) return;
            const BenchCell& c = *p.cell;
            const json& ts = c.summary["time_s"];
            std::map<std::string, int> failed;  // by status: crashed, timed_out, error, ...
            for (const auto& f : c.summary.value("failures", json::array()))
              failed[f.value("status", std::string())] += f.value("count", 0);
            std::string failures;
            for (const auto& [status, n] : failed)
              failures +=
                  (failures.empty() ? "; failed: " : ", ") + status + " " + std::to_string(n);
            std::fprintf(stderr, "%s  done %s %s %s seed %llu: %d / %zu verified, q25 %s%s\n",
                         bar.break_line() ? "\n" : "", c.task.c_str(), c.solver.c_str(),
                         c.generator.c_str(), static_cast<unsigned long long>(c.seed), p.successes,
                         p.plan.jobs.size(),
                         ts.value("count", 0) > 0 ? fmt_seconds(ts.value("q25", 0.0)).c_str() : "-",
                         failures.c_str());
          },
          [&](int ok) {
            ++done_so_far;
            ok_so_far += ok;
            bar.update(done_so_far, total, ok_so_far);
          });
    }
  };
  bar.set_base(base);
  // A phase runs on every rank; a failure on any rank stops all of them (no rank left waiting).
  const auto run_on_all_ranks = [&](bool oracle_phase) {
    std::string failure;
    try {
      run_phase(oracle_phase);
    } catch (const std::exception& e) {
      failure = e.what();
    }
    if (!mpi_all(mpi, failure.empty()))
      throw ds::InvalidInput(failure.empty() ? "bench: another MPI rank failed" : failure);
  };
  run_on_all_ranks(false);
  if (sweep.oracle) {
    if (root) {
      // Every rank's cells of phase 1 are on disk: read the ones rank 0 did not run.
      for (auto& c : cells)
        if (c.generator != kOracle && !c.done) load_done_cell(c);
      for (const auto& t : tasks) write_oracle_reference(out, t, cells);
    }
    mpi_barrier(mpi);
    // Every rank (and the report) needs the oracle cells' conditions, sizes and keys; each
    // task's reference is read and hashed once.
    std::map<std::string, std::pair<std::set<int>, std::string>> refs;  // covered, sha256
    for (const auto& t : tasks) {
      const std::string ref = out + "/oracle/" + t.name + ".reference.jsonl";
      auto& [covered, sha] = refs[t.name];
      if (!file_exists(ref)) continue;
      for (const auto& r : read_records(ref)) covered.insert(r.condition);
      sha = ds::sha256_file(ref);
    }
    for (std::size_t i = 0; i < cells.size(); ++i) {
      BenchCell& c = cells[i];
      if (c.generator != kOracle) continue;
      const BenchTask& t = task_named(c.task);
      const auto& [covered, ref_sha] = refs.at(c.task);
      oracle_map[i].assign(covered.begin(), covered.end());
      const int nc = static_cast<int>(t.conditions.size());
      if (static_cast<int>(i % static_cast<std::size_t>(mpi.size)) == mpi.rank)
        total -= static_cast<std::size_t>(c.samples);
      // As many guesses per covered condition as the other cells gave it.
      const int per = sweep.samples_for(c.task);
      c.samples = 0;
      for (int ci : covered) c.samples += per / nc + (ci < per % nc ? 1 : 0);
      if (static_cast<int>(i % static_cast<std::size_t>(mpi.size)) == mpi.rank)
        total += static_cast<std::size_t>(c.samples);
      json kj = key_json_of(c);
      kj["reference_sha256"] = ref_sha;
      kj["covered_conditions"] = oracle_map[i];
      c.key = ds::sha256_hex(kj.dump());
    }
    run_on_all_ranks(true);
  }
  if (!root) return 0;
  for (auto& c : cells)
    if (!c.done) load_done_cell(c);

  ReportInput in;
  in.sweep = sweep;
  in.out = out;
  in.tasks = tasks;
  in.cells = cells;
  in.workers = workers;
  in.cells_run = run_count;
  in.cells_resumed = resumed;
  json plugin_hashes = json::object();
  for (const auto& t : tasks) {
    plugin_hashes["tasks"][t.name] = {{"path", t.info.path},
                                      {"sha256", ds::sha256_file(t.info.path)}};
    for (const auto& g : sweep.generators)
      plugin_hashes["generator_provenance"][t.name][g] =
          pl.generators.at({t.name, g})->provenance();
  }
  for (const auto& [n, d] : pl.solver_info)
    plugin_hashes["solvers"][n] = {{"path", d.path}, {"sha256", ds::sha256_file(d.path)}};
  in.provenance = {{"git_revision", ds::git_revision()},
                   {"diffusolve_version", ds::version()},
                   {"command", command_line},
                   {"timestamp_utc", ds::utc_timestamp()},
                   {"machine", machine_json()},
                   {"mpi_ranks", mpi.size},
                   {"plugins", plugin_hashes},
                   {"feas_tol", a.feas_tol}};
  ds::write_text_atomic(out + "/sweep.json", sweep.to_json().dump(2) + "\n");
  in.invocation_wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  write_report(in);
  int missing = 0;
  for (const auto& c : cells) missing += c.done ? 0 : 1;
  if (show) {
    std::fprintf(stderr, "bench: %d cells run, %d resumed, %d missing; %.1f s\n", run_count,
                 resumed, missing, in.invocation_wall_s);
    std::printf("report: %s/report.md\n", out.c_str());
  }
  return 0;
}

}  // namespace dsrun

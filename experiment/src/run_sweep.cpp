// A whole sweep: load and check every plugin once, plan the cells, resume the done ones, run the
// rest phase by phase (the generators' cells, then the oracle's), and write the report.
#include "diffusolve/experiment/run_sweep.hpp"

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <map>
#include <memory>
#include <numeric>
#include <set>
#include <stdexcept>

#include "diffusolve/experiment/report.hpp"
#include "diffusolve/experiment/run.hpp"
#include "diffusolve/files.hpp"
#include "diffusolve/pipeline.hpp"
#include "diffusolve/provenance.hpp"

using nlohmann::json;

namespace ds {

namespace {

/// Sweep options for a plugin: "NAME" applies to every task, "NAME@TASK" to one.
void apply_table(Configurable& c, const OptionTable& table, const std::string& plugin,
                 const std::string& task, const std::string& what) {
  for (const std::string& key : {plugin, plugin + "@" + task}) {
    const auto it = table.find(key);
    if (it == table.end()) continue;
    for (const auto& [name, value] : it->second) {
      try {
        c.set_option(name, value);
      } catch (const InvalidInput& e) {
        throw InvalidInput("sweep " + what + "." + key + "." + name + ": " + e.what());
      }
    }
  }
}

/// --solver-opt / --generator-opt NAME=VALUE in a sweep: applied to every plugin that has NAME.
void apply_flag_options(const std::vector<Configurable*>& targets,
                        const std::vector<std::string>& assignments, const std::string& flag) {
  for (const auto& as : assignments) {
    const auto eq = as.find('=');
    if (eq == std::string::npos || eq == 0)
      throw InvalidInput(flag + " " + as + ": expected NAME=VALUE");
    const std::string name = as.substr(0, eq);
    int applied = 0;
    for (auto* t : targets)
      if (t->options().has(name)) {
        apply_options(*t, {as}, flag);
        ++applied;
      }
    if (applied == 0)
      throw InvalidInput(flag + " " + as + ": no plugin of the sweep has an option '" + name + "'");
  }
}

/// Every plugin of the sweep, loaded once, with the sweep's and the flags' options.
struct Loaded {
  std::vector<BenchTask> tasks;
  // (task, solver label) -> solver; a label's plugin description
  std::map<std::pair<std::string, std::string>, std::shared_ptr<Solver>> solvers;
  std::map<std::string, PluginDescription> solver_info;
  // (task, generator) -> generator (prepared for the task, the oracle's when its phase starts)
  std::map<std::pair<std::string, std::string>, std::shared_ptr<Generator>> generators;
  std::map<std::pair<std::string, std::string>, PluginDescription> generator_info;
  std::vector<Configurable*> solver_targets, generator_targets;  // what the flags' options reach

  const BenchTask& task(const std::string& name) const {
    for (const auto& t : tasks)
      if (t.name == name) return t;
    throw std::logic_error("sweep: unknown task " + name);
  }
};

void load_solvers(BenchTask& t, const Sweep& sweep, Loaded& l) {
  const TaskSpec& spec = t.task->spec();
  for (const auto& s : sweep.solvers) {
    const bool protocol = s == "protocol";
    const std::string resolved = protocol ? protocol_solver(spec) : s;
    // "protocol" carries the task's solver options and the named solver does not: the two are
    // different settings and would share one label.
    if (protocol && !spec.protocol_solver_options.empty() &&
        std::find(sweep.solvers.begin(), sweep.solvers.end(), resolved) != sweep.solvers.end()) {
      std::string opts;
      for (const auto& o : spec.protocol_solver_options) opts += (opts.empty() ? "" : " ") + o;
      throw InvalidInput("sweep solvers: on task '" + t.name + "', \"protocol\" is " + resolved +
                         " with the task's options (" + opts + ") and \"" + resolved +
                         "\" (its plugin's defaults) is listed too; keep one, or run the other "
                         "as a baseline_solvers setting with its own label");
    }
    if (std::find(t.solvers.begin(), t.solvers.end(), resolved) == t.solvers.end())
      t.solvers.push_back(resolved);
    if (l.solvers.count({t.name, resolved})) continue;  // one instance per task: NAME@TASK
    PluginDescription d;
    auto solver = load_solver(resolved, &d);
    if (protocol)
      apply_options(*solver, spec.protocol_solver_options,
                    "task '" + t.name + "': protocol solver option");
    apply_table(*solver, sweep.solver_options, resolved, t.name, "solver_options");
    l.solvers[{t.name, resolved}] = solver;
    l.solver_info[resolved] = d;
    l.solver_targets.push_back(solver.get());
  }
  for (const auto& b : sweep.baseline_solvers) {
    if (!b.applies_to(t.name)) continue;
    if (std::find(t.solvers.begin(), t.solvers.end(), b.label) != t.solvers.end())
      throw InvalidInput("sweep baseline_solvers." + b.label + ": task '" + t.name +
                         "' already runs a solver of that name; give the setting its own label");
    PluginDescription d;
    auto solver = load_solver(b.solver, &d);
    for (const auto& [option, value] : b.options) {
      try {
        solver->set_option(option, value);
      } catch (const InvalidInput& e) {
        throw InvalidInput("sweep baseline_solvers." + b.label + ".options." + option + ": " +
                           e.what());
      }
    }
    t.baseline_solvers.push_back(b.label);
    l.solvers[{t.name, b.label}] = solver;
    l.solver_info[b.label] = d;
    l.solver_targets.push_back(solver.get());
  }
}

void load_generators(const BenchTask& t, const Sweep& sweep, Loaded& l) {
  std::vector<std::string> gens = sweep.generators;
  if (sweep.oracle) gens.push_back(kOracle);
  for (const auto& g : gens) {
    PluginDescription d;
    auto gen = load_generator(g == kOracle ? "perturbed" : g, &d);
    if (g == kOracle) {
      gen->set_option("sigma", "0");
      gen->set_option("hint", "near_optimal");
    } else {
      apply_table(*gen, sweep.generator_options, g, t.name, "generator_options");
      l.generator_targets.push_back(gen.get());
    }
    l.generators[{t.name, g}] = gen;
    l.generator_info[{t.name, g}] = d;
  }
}

/// Loads every plugin and model before any cell runs: a missing model or a bad option is
/// refused here, not after hours of solving.
Loaded load_all(const Sweep& sweep, const SweepRunSettings& s) {
  Loaded l;
  for (const auto& name : sweep.tasks) {
    BenchTask t;
    t.task = load_task(name, &t.info);
    t.name = t.task->name();
    apply_table(*t.task, sweep.task_options, t.name, t.name, "task_options");
    apply_options(*t.task, s.task_options, "--task-opt");
    t.conditions = t.task->test_conditions(0);
    load_solvers(t, sweep, l);
    load_generators(t, sweep, l);
    l.tasks.push_back(std::move(t));
  }
  apply_flag_options(l.solver_targets, s.solver_options, "--solver-opt");
  apply_flag_options(l.generator_targets, s.generator_options, "--generator-opt");
  for (const auto& t : l.tasks)
    for (const auto& g : sweep.generators) {
      try {
        l.generators.at({t.name, g})->prepare(*t.task);
      } catch (const InvalidInput& e) {
        throw InvalidInput("bench: generator '" + g + "' for task '" + t.name + "': " + e.what());
      }
    }
  return l;
}

/// One call of run_sweep.
class SweepRun {
 public:
  SweepRun(const Sweep& sweep, const SweepRunSettings& s, const SweepEvents& ev,
           const SweepRanks& ranks)
      : sweep_(sweep), s_(s), ev_(ev), ranks_(ranks), l_(load_all(sweep, s)) {
    workers_ = s.in_process ? 1 : (sweep.jobs > 0 ? sweep.jobs : available_cores());
  }

  SweepOutcome run() {
    const auto t_start = std::chrono::steady_clock::now();
    // Everything is loaded and checked: only now does DIR come into being (a refused sweep
    // leaves nothing behind).
    if (root()) make_output_dir(s_.out);
    barrier();
    cells_ = plan_cells(sweep_, l_.tasks, s_.out,
                        [&](const BenchCell& c) { return cell_key(key_json(c)); });
    for (std::size_t i = 0; i < cells_.size(); ++i)
      if (mine(i)) progress_.total += static_cast<std::size_t>(cells_[i].samples);
    if (ev_.planned) ev_.planned(cells_, l_.tasks, workers_);
    on_all_ranks(false);
    if (sweep_.oracle) {
      prepare_oracle_cells();
      on_all_ranks(true);
    }
    SweepOutcome o;
    o.cells = static_cast<int>(cells_.size());
    o.cells_run = run_count_, o.cells_resumed = resumed_, o.workers = workers_;
    if (root()) {
      for (auto& c : cells_)
        if (!c.done) load_done_cell(c);
      for (const auto& c : cells_) o.cells_missing += c.done ? 0 : 1;
      o.wall_s = seconds_since(t_start);
      report(o);
      o.reported = true;
    }
    o.wall_s = seconds_since(t_start);
    return o;
  }

 private:
  static double seconds_since(std::chrono::steady_clock::time_point t) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
  }
  bool root() const { return ranks_.rank == 0; }
  bool mine(std::size_t i) const {
    return static_cast<int>(i % static_cast<std::size_t>(std::max(ranks_.size, 1))) == ranks_.rank;
  }
  void barrier() const {
    if (ranks_.size > 1 && ranks_.barrier) ranks_.barrier();
  }
  json key_json(const BenchCell& c) const {
    return cell_key_json(c, l_.task(c.task), *l_.solvers.at({c.task, c.solver}),
                         l_.solver_info.at(c.solver), *l_.generators.at({c.task, c.generator}),
                         l_.generator_info.at({c.task, c.generator}), s_.feas_tol);
  }
  std::string reference_path(const std::string& task) const {
    return s_.out + "/oracle/" + task + ".reference.jsonl";
  }

  /// A phase runs on every rank; a failure on any rank stops all of them (none left waiting).
  void on_all_ranks(bool oracle_phase) {
    std::string failure;
    try {
      for (const auto& t : l_.tasks) run_group(t, oracle_phase);
    } catch (const std::exception& e) {
      failure = e.what();
    }
    const bool ok = failure.empty();
    if (!(ranks_.size > 1 && ranks_.all ? ranks_.all(ok) : ok))
      throw InvalidInput(ok ? "bench: another rank failed" : failure);
  }

  /// The pending cell of cells_[i], its guesses planned.
  std::unique_ptr<PendingCell> pending(std::size_t i, const BenchTask& t, Generator& gen,
                                       std::vector<int> cmap) {
    BenchCell& c = cells_[i];
    auto p = std::make_unique<PendingCell>();
    p->cell = &c;
    p->task = &t;
    p->solver = l_.solvers.at({c.task, c.solver}).get();
    p->solver_info = &l_.solver_info.at(c.solver);
    p->generator_info = &l_.generator_info.at({c.task, c.generator});
    p->generator = &gen;
    for (int ci : cmap) p->req.conditions.push_back(t.conditions.at(ci));
    p->condition_map = std::move(cmap);
    p->req.samples = c.samples;
    p->req.seed = c.seed;
    p->req.context.time_limit_s = c.time_limit;
    p->req.verify.constraint_tol = s_.feas_tol;
    p->req.pool.workers = workers_;
    p->req.pool.in_process = s_.in_process;
    p->req.pool.hard_timeout_s =
        s_.hard_timeout_s ? *s_.hard_timeout_s : default_hard_timeout(c.time_limit);
    PreparedGenerator prepared(gen);  // the model was loaded once, up front
    p->plan = plan_experiment(*t.task, prepared, p->req);
    return p;
  }

  /// One task's cells of a phase: the done ones read back, the others run in one pool.
  void run_group(const BenchTask& t, bool oracle_phase) {
    std::vector<std::unique_ptr<PendingCell>> group;
    double hard = 0;
    for (std::size_t i = 0; i < cells_.size(); ++i) {
      BenchCell& c = cells_[i];
      if (c.task != t.name || (c.generator == kOracle) != oracle_phase || !mine(i)) continue;
      std::vector<int> cmap(t.conditions.size());
      std::iota(cmap.begin(), cmap.end(), 0);
      if (oracle_phase) cmap = oracle_map_.at(i);
      if (load_done_cell(c)) {
        progress_.resumed += static_cast<std::size_t>(c.samples);
        progress_.done += static_cast<std::size_t>(c.samples);
        ++resumed_;
        continue;
      }
      if (s_.report_only) continue;
      if (oracle_phase && (cmap.empty() || c.samples == 0)) {
        write_skipped_cell(c,
                           "no verified reference optimum for any condition (the uniform cells "
                           "found none)");
        continue;
      }
      auto& gen = *l_.generators.at({c.task, c.generator});
      if (oracle_phase && group.empty()) {
        gen.set_option("reference", reference_path(c.task));
        gen.prepare(*t.task);
      }
      group.push_back(pending(i, t, gen, std::move(cmap)));
      hard = std::max(hard, group.back()->req.pool.hard_timeout_s);
    }
    if (group.empty()) return;
    if (ev_.group) {
      std::size_t guesses = 0;
      for (const auto& p : group) guesses += p->plan.jobs.size();
      ev_.group(t.name, group.size(), guesses, hard);
    }
    run_cells(
        group, workers_, s_.in_process, hard,
        [&](const PendingCell& p) {
          ++run_count_;
          if (ev_.cell_done) ev_.cell_done(p);
        },
        [&](int ok) {
          ++progress_.done;
          progress_.successes += ok;
          if (ev_.progress) ev_.progress(progress_);
        });
  }

  /// After the first phase: the references written (rank 0), then on every rank the oracle
  /// cells' covered conditions, sizes and keys (each task's reference read and hashed once).
  void prepare_oracle_cells() {
    if (root()) {
      // Every rank's cells of phase 1 are on disk: read the ones this rank did not run.
      for (auto& c : cells_)
        if (c.generator != kOracle && !c.done) load_done_cell(c);
      for (const auto& t : l_.tasks) {
        make_output_dir(s_.out + "/oracle");
        write_text_atomic(reference_path(t.name), oracle_reference_text(t, cells_));
      }
    }
    barrier();
    std::map<std::string, std::pair<std::set<int>, std::string>> refs;  // covered, sha256
    for (const auto& t : l_.tasks) {
      const std::string ref = reference_path(t.name);
      auto& [covered, sha] = refs[t.name];
      if (!file_exists(ref)) continue;
      for (const auto& r : read_records(ref)) covered.insert(r.condition);
      sha = sha256_file(ref);
    }
    for (std::size_t i = 0; i < cells_.size(); ++i) {
      BenchCell& c = cells_[i];
      if (c.generator != kOracle) continue;
      const auto& [covered, ref_sha] = refs.at(c.task);
      oracle_map_[i].assign(covered.begin(), covered.end());
      const int nc = static_cast<int>(l_.task(c.task).conditions.size());
      if (mine(i)) progress_.total -= static_cast<std::size_t>(c.samples);
      // As many guesses per covered condition as the other cells gave it.
      c.samples = oracle_cell_samples(sweep_.samples_for(c.task), nc, oracle_map_[i]);
      if (mine(i)) progress_.total += static_cast<std::size_t>(c.samples);
      json kj = key_json(c);
      kj["reference_sha256"] = ref_sha;
      kj["covered_conditions"] = oracle_map_[i];
      c.key = cell_key(kj);
    }
  }

  void report(const SweepOutcome& o) const {
    ReportInput in;
    in.sweep = sweep_;
    in.out = s_.out;
    in.tasks = l_.tasks;
    in.cells = cells_;
    in.workers = workers_;
    in.cells_run = o.cells_run;
    in.cells_resumed = o.cells_resumed;
    json plugins = json::object();
    for (const auto& t : l_.tasks) {
      plugins["tasks"][t.name] = {{"path", t.info.path}, {"sha256", sha256_file(t.info.path)}};
      for (const auto& g : sweep_.generators)
        plugins["generator_provenance"][t.name][g] = l_.generators.at({t.name, g})->provenance();
    }
    for (const auto& [n, d] : l_.solver_info)
      plugins["solvers"][n] = {{"path", d.path}, {"sha256", sha256_file(d.path)}};
    in.provenance = {{"git_revision", git_revision()},
                     {"diffusolve_version", version()},
                     {"command", s_.command_line},
                     {"timestamp_utc", utc_timestamp()},
                     {"machine", machine_json()},
                     {"mpi_ranks", ranks_.size},
                     {"plugins", plugins},
                     {"feas_tol", s_.feas_tol}};
    write_text_atomic(s_.out + "/sweep.json", sweep_.to_json().dump(2) + "\n");
    in.invocation_wall_s = o.wall_s;
    write_report(in);
  }

  const Sweep& sweep_;
  const SweepRunSettings& s_;
  const SweepEvents& ev_;
  const SweepRanks& ranks_;
  Loaded l_;
  int workers_ = 1;
  std::vector<BenchCell> cells_;
  std::map<std::size_t, std::vector<int>> oracle_map_;  // cell index -> covered conditions
  SweepProgress progress_;
  int run_count_ = 0, resumed_ = 0;
};

}  // namespace

SweepOutcome run_sweep(const Sweep& sweep, const SweepRunSettings& settings,
                       const SweepEvents& events, const SweepRanks& ranks) {
  SweepRun run(sweep, settings, events, ranks);
  return run.run();
}

}  // namespace ds

// dsrun bench: the paper's tables and figures for every task x solver x generator x seed.
//
// Every cell runs the same protocol as `dsrun run` (the task's test conditions, the cell's seed,
// the same per-solve time limit and the same verification) and leaves DIR/cells/.../records.jsonl
// and summary.json. A cell is done when its summary.json carries the cell's key (a hash of all
// that determines its result), so an interrupted sweep resumes where it stopped and a changed
// sweep reruns only the cells it changed. Plugins and models are loaded once and reused by every
// cell; each cell keeps every core busy with worker processes. Under mpirun the cells are dealt
// to the ranks; rank 0 writes the oracle references and the report.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <numeric>
#include <optional>
#include <set>

#include "commands.hpp"
#include "diffusolve/experiment/report.hpp"
#include "diffusolve/files.hpp"
#include "diffusolve/pipeline.hpp"
#include "diffusolve/provenance.hpp"
#include "mpi_env.hpp"
#include "progress.hpp"

using nlohmann::json;

namespace dsrun {

using ds::BenchCell;
using ds::BenchTask;

namespace {

/// Flags override the sweep file (or the shipped default sweep).
Sweep resolve_sweep(const BenchArgs& a) {
  Sweep s = load_sweep(a.sweep.empty() ? "default" : a.sweep);
  if (!a.tasks.empty()) s.tasks = a.tasks;
  if (!a.generators.empty()) s.generators = a.generators;
  if (!a.solvers.empty()) s.solvers = a.solvers;
  if (a.has_samples) {
    if (a.samples < 1)
      throw ds::InvalidInput("--samples " + std::to_string(a.samples) +
                             ": expected at least 1 guess per cell");
    s.samples = a.samples;
    s.task_samples.clear();
  }
  if (a.has_seeds) {
    if (a.seeds < 1 || a.seeds > 1000)
      throw ds::InvalidInput("--seeds " + std::to_string(a.seeds) + ": expected 1 .. 1000");
    s.seeds = a.seeds;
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

struct Plugins {
  // (task, solver) -> loaded solver with the sweep's options
  std::map<std::pair<std::string, std::string>, std::shared_ptr<ds::Solver>> solvers;
  std::map<std::string, ds::PluginDescription> solver_info;
  // (task, generator) -> loaded and prepared generator
  std::map<std::pair<std::string, std::string>, std::shared_ptr<ds::Generator>> generators;
  std::map<std::pair<std::string, std::string>, ds::PluginDescription> generator_info;
};

/// DIR/oracle/<task>.reference.jsonl: the reference optima of the oracle row.
void write_oracle_reference(const std::string& out, const BenchTask& t,
                            const std::vector<BenchCell>& cells) {
  ds::make_output_dir(out + "/oracle");
  ds::write_text_atomic(out + "/oracle/" + t.name + ".reference.jsonl",
                        ds::oracle_reference_text(t, cells));
}

std::string fmt_seconds(double s) {
  char b[32];
  std::snprintf(b, sizeof b, "%.3g s", s);
  return b;
}

}  // namespace

int cmd_bench(const BenchArgs& a, const std::string& command_line) {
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
  if (root) ds::make_output_dir(out);
  mpi_barrier(mpi);

  const int workers = a.in_process ? 1 : (sweep.jobs > 0 ? sweep.jobs : ds::available_cores());
  const auto task_named = [&](const std::string& name) -> const BenchTask& {
    for (const auto& t : tasks)
      if (t.name == name) return t;
    throw std::logic_error("bench: unknown task " + name);
  };
  const auto key_json_of = [&](const BenchCell& c) {
    return ds::cell_key_json(c, task_named(c.task), *pl.solvers.at({c.task, c.solver}),
                             pl.solver_info.at(c.solver), *pl.generators.at({c.task, c.generator}),
                             pl.generator_info.at({c.task, c.generator}), a.feas_tol);
  };
  std::vector<BenchCell> cells = ds::plan_cells(
      sweep, tasks, out, [&](const BenchCell& c) { return ds::cell_key(key_json_of(c)); });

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
      std::vector<std::unique_ptr<ds::PendingCell>> group;
      double hard = 0;
      for (std::size_t i = 0; i < cells.size(); ++i) {
        BenchCell& c = cells[i];
        if (c.task != t.name || (c.generator == kOracle) != oracle_phase) continue;
        if (static_cast<int>(i % static_cast<std::size_t>(mpi.size)) != mpi.rank) continue;
        std::vector<int> cmap(t.conditions.size());
        std::iota(cmap.begin(), cmap.end(), 0);
        if (oracle_phase) cmap = oracle_map.at(i);
        if (ds::load_done_cell(c)) {
          base += static_cast<std::size_t>(c.samples);
          done_so_far += static_cast<std::size_t>(c.samples);
          ++resumed;
          continue;
        }
        if (a.report_only) continue;
        if (oracle_phase && (cmap.empty() || c.samples == 0)) {
          ds::write_skipped_cell(
              c,
              "no verified reference optimum for any condition (the uniform cells "
              "found none)");
          continue;
        }
        auto& gen = *pl.generators.at({c.task, c.generator});
        if (oracle_phase && group.empty()) {
          gen.set_option("reference", out + "/oracle/" + c.task + ".reference.jsonl");
          gen.prepare(*t.task);
        }
        auto p = std::make_unique<ds::PendingCell>();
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
        ds::PreparedGenerator prepared(gen);  // the model was loaded once, up front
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
      ds::run_cells(
          group, workers, a.in_process, hard,
          [&](const ds::PendingCell& p) {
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
        if (c.generator != kOracle && !c.done) ds::load_done_cell(c);
      for (const auto& t : tasks) write_oracle_reference(out, t, cells);
    }
    mpi_barrier(mpi);
    // Every rank (and the report) needs the oracle cells' conditions, sizes and keys; each
    // task's reference is read and hashed once.
    std::map<std::string, std::pair<std::set<int>, std::string>> refs;  // covered, sha256
    for (const auto& t : tasks) {
      const std::string ref = out + "/oracle/" + t.name + ".reference.jsonl";
      auto& [covered, sha] = refs[t.name];
      if (!std::filesystem::exists(ref)) continue;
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
      c.samples = ds::oracle_cell_samples(sweep.samples_for(c.task), nc, oracle_map[i]);
      if (static_cast<int>(i % static_cast<std::size_t>(mpi.size)) == mpi.rank)
        total += static_cast<std::size_t>(c.samples);
      json kj = key_json_of(c);
      kj["reference_sha256"] = ref_sha;
      kj["covered_conditions"] = oracle_map[i];
      c.key = ds::cell_key(kj);
    }
    run_on_all_ranks(true);
  }
  if (!root) return 0;
  for (auto& c : cells)
    if (!c.done) ds::load_done_cell(c);

  ds::ReportInput in;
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
  ds::write_report(in);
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

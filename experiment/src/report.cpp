// The report of `dsrun bench`: the paper's Tables 1-3 on our cells, 95% confidence intervals
// over seeds, the paper's numbers side by side, and the figures (SVG): time-to-solution
// histograms (paper Fig. 4), raw samples vs refined solutions (Fig. 3), four diverse solutions
// (Fig. 5) and the cut-off-time curve.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <map>
#include <regex>
#include <set>
#include <sstream>

#include "diffusolve/experiment/report.hpp"

#include "diffusolve/experiment/records.hpp"
#include "diffusolve/experiment/statistics.hpp"
#include "diffusolve/experiment/svg_chart.hpp"
#include "diffusolve/experiment/svg_plot.hpp"
#include "diffusolve/files.hpp"
#include "diffusolve/loader.hpp"
#include "diffusolve/metrics.hpp"

using nlohmann::json;

namespace ds {

namespace {

const double kNaN = std::numeric_limits<double>::quiet_NaN();

std::string fmt(double v, const char* f = "%.4g") {
  if (!std::isfinite(v)) return "—";
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}
std::string pm(double v, double half, const char* f = "%.4g") {
  if (!std::isfinite(v)) return "—";
  if (!std::isfinite(half)) return fmt(v, f);
  return fmt(v, f) + " ± " + fmt(half, "%.2g");
}
json jnum(double v) {
  return std::isfinite(v) ? json(v) : json(nullptr);
}
std::string csv_num(double v) {
  if (!std::isfinite(v)) return "";
  char b[64];
  std::snprintf(b, sizeof b, "%.10g", v);
  return b;
}

/// One row of Table 2 (and the inputs of Tables 1 and 3): a task x solver x method, pooled over
/// its seeds, with the per-seed values behind the CIs.
struct Row {
  std::string task, solver, method;
  int seeds = 0, samples = 0, successes = 0;
  std::string skipped;
  ds::ExperimentSummary pooled;
  std::vector<std::uint64_t> seed_ids;  ///< the seed of each per-seed value below
  std::vector<double> ratio_s, q25_s, median_s, mean_s, vendi_samples_s, vendi_solutions_s,
      vraw_mean_s, speedup_s, speedup_best_s;
  double speedup = kNaN;      ///< pooled: uniform's pooled q25 / this row's pooled q25
  bool baseline = false;      ///< a baseline solver setting (uniform only)
  std::string best_uniform;   ///< the solver setting of the best-configured uniform
  std::vector<double> times;  ///< time to solution of every success (pooled)
  std::vector<const ds::ExperimentRecord*> records;
  double wall_s = 0;  ///< sum of the cells' wall times
};

std::string short_hash(const std::string& provenance) {
  static const std::regex re("sha256 ([0-9a-f]{12})");
  std::smatch m;
  return std::regex_search(provenance, m, re) ? m[1].str() : "";
}

const json* paper_value(const json& paper, const char* table, const std::string& task,
                        const std::string& method) {
  if (!paper.contains(table) || !paper[table].contains(task) ||
      !paper[table][task].contains(method))
    return nullptr;
  return &paper[table][task][method];
}

/// A method's name in the tables: the oracle is labelled as the bound it is.
std::string method_label(const std::string& m) {
  return m == kOracle ? "oracle (bound)" : m;
}

struct Figures {
  std::vector<std::pair<std::string, std::string>> items;  ///< (file name, caption)
};

void write_figure(const std::string& out, Figures& figs, const std::string& name,
                  const std::string& svg, const std::string& caption) {
  ds::write_text_atomic(out + "/figures/" + name, svg);
  figs.items.emplace_back(name, caption);
}

}  // namespace

void write_report(const ReportInput& in) {
  const std::string& out = in.out;
  ds::make_output_dir(out + "/figures");
  json paper;
  if (const std::string pp = ds::find_data_file("paper/diffusolve-paper.json"); !pp.empty()) {
    try {
      std::ifstream f(pp);
      paper = json::parse(f);
    } catch (const std::exception&) {
      paper = json();
    }
  }
  std::vector<std::string> methods = in.sweep.generators;
  if (in.sweep.oracle) methods.push_back(kOracle);

  // ---- rows: task x solver x method, pooled over seeds
  std::vector<Row> rows;
  std::map<std::string, const BenchTask*> task_by_name;
  for (const auto& t : in.tasks) task_by_name[t.name] = &t;
  int missing_cells = 0;
  for (const auto& t : in.tasks) {
    const ds::VendiKernel kernel = ds::vendi_kernel(t.task->lower_bounds(), t.task->upper_bounds());
    const ds::SolutionMetric same =
        ds::solution_metric(t.task->lower_bounds(), t.task->upper_bounds());
    std::vector<std::pair<std::string, bool>> settings;  // (solver, is a baseline setting)
    for (const auto& s : t.solvers) settings.emplace_back(s, false);
    for (const auto& s : t.baseline_solvers) settings.emplace_back(s, true);
    for (const auto& [s, is_baseline] : settings)
      for (const auto& m : methods) {
        if (is_baseline && m != "uniform") continue;
        Row r;
        r.task = t.name, r.solver = s, r.method = m, r.baseline = is_baseline;
        std::vector<ds::ExperimentRecord> pooled;
        for (const auto& c : in.cells) {
          if (c.task != t.name || c.solver != s || c.generator != m) continue;
          if (!c.done) {
            ++missing_cells;
            continue;
          }
          if (!c.skipped.empty()) {
            r.skipped = c.skipped;
            continue;
          }
          ++r.seeds;
          r.seed_ids.push_back(c.seed);
          r.wall_s += c.summary.value("wall_time_s", 0.0);
          const ds::ExperimentSummary cs = ds::summarise(c.records, t.conditions, same, &kernel);
          r.ratio_s.push_back(cs.feasible_optimal_ratio);
          r.q25_s.push_back(cs.time_s.count ? cs.time_s.q25 : kNaN);
          r.median_s.push_back(cs.time_s.count ? cs.time_s.median : kNaN);
          r.mean_s.push_back(cs.time_s.count ? cs.time_s.mean : kNaN);
          r.vendi_samples_s.push_back(cs.vendi_samples);
          r.vendi_solutions_s.push_back(cs.vendi_solutions);
          r.vraw_mean_s.push_back(cs.violation_raw.count ? cs.violation_raw.mean : kNaN);
          for (const auto& rec : c.records) {
            pooled.push_back(rec);
            r.records.push_back(&rec);
            if (rec.success) r.times.push_back(rec.sample_time_s + rec.job.result.wall_time_s);
          }
        }
        r.pooled = ds::summarise(pooled, t.conditions, same, &kernel);
        r.samples = r.pooled.samples;
        r.successes = r.pooled.successes;
        rows.push_back(std::move(r));
      }
  }
  // Speedup of each method's q25 over uniform's, per seed (seed k against seed k: the same
  // conditions): (a) at the same task and solver setting; (b) against the best-configured
  // uniform, the uniform row of the task with the lowest mean-over-seeds q25 over every solver
  // setting the sweep ran (its baseline settings included).
  const auto per_seed_speedups = [](const Row& u, const Row& r) {
    return ds::matched_ratios(u.seed_ids, u.q25_s, r.seed_ids, r.q25_s);
  };
  std::map<std::string, const Row*> best_uniform;
  for (const auto& u : rows) {
    if (u.method != "uniform" || !u.skipped.empty() || !std::isfinite(mean_ci(u.q25_s).mean))
      continue;
    const Row*& b = best_uniform[u.task];
    if (b == nullptr || mean_ci(u.q25_s).mean < mean_ci(b->q25_s).mean) b = &u;
  }
  for (auto& r : rows) {
    for (const auto& u : rows) {
      if (u.task != r.task || u.solver != r.solver || u.method != "uniform") continue;
      if (u.pooled.time_s.count && r.pooled.time_s.count)
        r.speedup = u.pooled.time_s.q25 / r.pooled.time_s.q25;
      r.speedup_s = per_seed_speedups(u, r);
    }
    if (const auto it = best_uniform.find(r.task); it != best_uniform.end()) {
      r.best_uniform = it->second->solver;
      r.speedup_best_s = per_seed_speedups(*it->second, r);
    }
  }

  // ---- provenance lines
  const json& prov = in.provenance;
  const json& mach = prov.value("machine", json::object());
  const std::string machine = mach.value("cpu", std::string("?")) + ", " +
                              std::to_string(mach.value("cores", 0)) + " cores, " +
                              fmt(mach.value("memory_gib", 0.0), "%.0f") + " GiB, " +
                              mach.value("os", std::string("?"));
  const auto seeds = in.sweep.seed_list();
  const std::string seed_text =
      seeds.size() == 1 ? std::to_string(seeds.front())
                        : std::to_string(seeds.front()) + ".." + std::to_string(seeds.back());
  std::string hash_text;
  if (prov.contains("plugins") && prov["plugins"].contains("generator_provenance"))
    for (const auto& [task, gens] : prov["plugins"]["generator_provenance"].items()) {
      std::string part;
      for (const auto& [g, p] : gens.items()) {
        const std::string h = short_hash(p.get<std::string>());
        if (!h.empty()) part += (part.empty() ? "" : ", ") + g + " " + h;
      }
      if (!part.empty()) hash_text += (hash_text.empty() ? "" : "; ") + task + ": " + part;
    }
  // The revisions the cells were computed at (a resumed sweep may span several).
  std::set<std::string> revs;
  for (const auto& c : in.cells)
    if (c.done && c.summary.contains("provenance"))
      revs.insert(c.summary["provenance"].value("git_revision", std::string("?")));
  std::string rev_text;
  for (const auto& r : revs) rev_text += (rev_text.empty() ? "" : ", ") + r;
  if (rev_text.empty()) rev_text = prov.value("git_revision", std::string("?"));
  const std::string stamp =
      "Machine: " + machine + ". Cells computed at revision " + rev_text + ", seeds " + seed_text +
      ". Dataset/model SHA-256 (first 12): " + (hash_text.empty() ? "none" : hash_text) + ".";

  std::ostringstream md;
  md << "# diffusolve benchmark report\n\n"
     << "Written by `" << prov.value("command", std::string("dsrun bench")) << "` at "
     << prov.value("timestamp_utc", std::string()) << " (revision "
     << prov.value("git_revision", std::string("?")) << ").\n\n"
     << "- **Machine**: " << machine << "; " << in.workers << " worker process(es) per cell"
     << (prov.value("mpi_ranks", 1) > 1
             ? ", " + std::to_string(prov.value("mpi_ranks", 1)) + " MPI ranks"
             : "")
     << ".\n"
     << "- **Sweep**: " << in.sweep.source << "; tasks ";
  for (const auto& t : in.tasks)
    md << t.name << " (" << in.sweep.samples_for(t.name) << " guesses per cell over "
       << t.conditions.size() << " conditions) ";
  md << "; methods";
  for (const auto& m : methods) md << " " << m;
  md << "; seeds " << seed_text << " (" << seeds.size() << " per method, so "
     << "each method's pooled figures come from seeds x guesses per cell).\n";
  double cells_wall = 0;
  std::map<std::string, double> task_wall, task_busy;
  for (const auto& r : rows) {
    cells_wall += r.wall_s, task_wall[r.task] += r.wall_s;
    for (const auto* rec : r.records)
      if (std::isfinite(rec->job.result.wall_time_s))
        task_busy[r.task] += rec->job.result.wall_time_s;
  }
  md << "- **Wall time**: the cells took " << fmt(cells_wall, "%.0f") << " s together (";
  bool first = true;
  for (const auto& [t, w] : task_wall) {
    md << (first ? "" : ", ") << t << " " << fmt(w, "%.0f") << " s";
    if (w > 0) md << " at " << fmt(100 * task_busy[t] / (in.workers * w), "%.0f") << "% worker use";
    first = false;
  }
  md << "); this invocation " << fmt(in.invocation_wall_s, "%.0f") << " s, " << in.cells_run
     << " cells run, " << in.cells_resumed << " found done";
  if (missing_cells > 0) md << ", **" << missing_cells << " missing** (rerun to complete)";
  md << ".\n"
     << "- **Protocol** (docs/protocol.md): a solve counts when the solver reports convergence "
        "AND core's independent check passes (max violation <= "
     << fmt(prov.value("feas_tol", 1e-5))
     << ", bounds respected). Time to solution = the "
        "generator's time per guess + the solve's wall time, over the successful solves.\n"
     << "- **The oracle is a bound, not a method**: it restarts the solver from verified optima "
        "of the same condition found by the uniform cells, so its ratio (100%) and its speedup "
        "are guaranteed by construction. It shows how far any generator could go; it is kept "
        "out of the headline.\n"
     << "- **Estimator**: ratio, q25, median, speedups and Vendi are the mean over seeds of the "
        "per-seed value, ± the 95% Student-t half-width of those per-seed values (seed k of a "
        "method against seed k of uniform for speedups: the same conditions). \"ok / guesses\", "
        "mean ± std and best J are pooled over all seeds' guesses.\n"
     << "- **Speedups**: *same settings* divides uniform's q25 at the same solver setting by the "
        "method's; *vs best uniform* divides the best-configured uniform's q25 (the lowest over "
        "every solver setting the sweep ran for the task, its baseline settings included) by "
        "the method's.\n"
     << "- **Vendi**: kernel exp(-||(x - x') ./ range|| / h) on x normalised by the task's box, "
        "h = sqrt(n / 6) (the RMS distance of two uniform points of the unit n-cube; ";
  for (const auto& t : in.tasks)
    md << t.name << " " << fmt(std::sqrt(t.task->num_variables() / 6.0), "%.3g") << ", ";
  md << "fixed per task), per condition, averaged over conditions; at most the guesses per "
        "condition (uniform guesses score about 7 of 10).\n";
  {
    bool dirty = false;
    for (const auto& r : revs) dirty = dirty || r.find("dirty") != std::string::npos || r == "?";
    const std::string now = prov.value("git_revision", std::string("?"));
    if (dirty || now.find("dirty") != std::string::npos)
      md << "- **Not a clean revision**: some cells or this report were computed from a working "
            "tree with uncommitted changes (revisions above); do not ship this report.\n";
  }
  md << "\n";

  // ---- Headline: the methods (no oracle) at each task's first solver setting, the speedup
  // against the best-configured uniform first.
  md << "## Headline\n\n"
     << "Per task at its first solver setting; mean over seeds ± 95% t-interval. The speedup "
        "that counts is the one against the best-configured uniform (uniform at its fastest "
        "solver setting of this sweep, named in brackets); the oracle, a bound, is in Table 2."
        "\n\n| task | solver | method | feasible-optimal (%) | q25 [s] | speedup vs best "
        "uniform | speedup, same settings | raw V mean |\n|---|---|---|---|---|---|---|---|\n";
  for (const auto& t : in.tasks) {
    if (t.solvers.empty()) continue;
    for (const auto& r : rows) {
      if (r.task != t.name || r.solver != t.solvers.front() || r.method == kOracle ||
          !r.skipped.empty())
        continue;
      const MeanCi c = mean_ci(r.ratio_s), q = mean_ci(r.q25_s), sp = mean_ci(r.speedup_s),
                   spb = mean_ci(r.speedup_best_s);
      md << "| " << r.task << " | " << r.solver << " | " << r.method << " | "
         << pm(100 * c.mean, 100 * c.half, "%.1f") << " | " << pm(q.mean, q.half) << " | "
         << (r.best_uniform.empty() ? "—"
                                    : pm(spb.mean, spb.half, "%.3g") + " (" + r.best_uniform + ")")
         << " | " << (r.method == "uniform" ? "1" : pm(sp.mean, sp.half, "%.3g")) << " | "
         << (r.pooled.violation_raw.count ? fmt(r.pooled.violation_raw.mean) : "—") << " |\n";
    }
  }
  md << "\n";

  // ---- Table 1
  std::ostringstream t1csv;
  t1csv << "task,solver,method,seeds,samples,successes,ratio,ratio_ci95,paper_ratio\n";
  md << "## Table 1: feasible-optimal ratio (%)\n\n" << stamp << "\n\n| task | solver |";
  for (const auto& m : methods) md << " " << method_label(m) << " |";
  md << "\n|---|---|";
  for (std::size_t i = 0; i < methods.size(); ++i) md << "---|";
  md << "\n";
  for (const auto& t : in.tasks) {
    for (const auto& s : t.solvers) {
      md << "| " << t.name << " | " << s << " |";
      for (const auto& r : rows) {
        if (r.task != t.name || r.solver != s) continue;
        const MeanCi c = mean_ci(r.ratio_s);
        const double ratio = r.samples ? 100.0 * r.successes / r.samples : kNaN;
        md << " " << (r.skipped.empty() ? pm(100 * c.mean, 100 * c.half, "%.1f") : "skipped")
           << " |";
        const json* p = paper_value(paper, "table1_ratio_percent", t.name, r.method);
        t1csv << r.task << ',' << r.solver << ',' << r.method << ',' << r.seeds << ',' << r.samples
              << ',' << r.successes << ',' << csv_num(ratio / 100) << ',' << csv_num(c.half) << ','
              << (p ? csv_num(p->get<double>() / 100) : "") << '\n';
      }
      md << "\n";
    }
    if (paper.contains("table1_ratio_percent") && paper["table1_ratio_percent"].contains(t.name)) {
      md << "| " << t.name << " | *paper (" << paper.value("solver", std::string("SNOPT"))
         << ")* |";
      for (const auto& m : methods) {
        const json* p = paper_value(paper, "table1_ratio_percent", t.name, m);
        md << " " << (p ? "*" + fmt(p->get<double>(), "%.2f") + "*" : "") << " |";
      }
      md << "\n";
    }
  }
  md << "\n";

  // ---- Table 2
  std::ostringstream t2csv;
  t2csv << "task,solver,method,seeds,samples,successes,time_mean_s,time_std_s,time_q25_s,"
           "time_q25_ci95_s,time_median_s,time_median_ci95_s,speedup_q25,speedup_ci95,"
           "vendi_samples,vendi_samples_ci95,vendi_solutions,vendi_solutions_ci95,"
           "best_objective,median_iterations,wall_time_s,paper_time_mean_s,paper_time_q25_s,"
           "paper_time_median_s,paper_speedup_q25,paper_vendi,time_q25_mean_s,"
           "time_median_mean_s,speedup_q25_mean,speedup_vs_best_uniform,"
           "speedup_vs_best_uniform_ci95,best_uniform_solver,baseline_setting\n";
  md << "## Table 2: time to solution (sampling + solving) and diversity\n\n"
     << stamp
     << " q25, median, speedups and Vendi: mean over seeds ± 95% t-interval of the per-seed "
        "values; ok / guesses, mean ± std and best J: pooled. Speedup (q25), same settings: "
        "uniform's q25 at the same solver setting / the method's; vs best uniform: the "
        "best-configured uniform's q25 (named in the column) / the method's. Rows marked "
        "*baseline* are solver settings the sweep runs for uniform only. Vendi: the protocol's "
        "kernel on range-normalised x (see above), of the raw samples and of the distinct "
        "verified solutions of one seed. The oracle is a bound (see above).\n\n"
     << "| task | solver | method | ok / guesses | mean ± std [s] | q25 [s] | median [s] | "
        "speedup, same settings | speedup vs best uniform | Vendi samples | Vendi solutions | "
        "best J | paper q25 [s] | paper speedup | paper Vendi |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  json rows_json = json::array();
  for (const auto& r : rows) {
    const ds::Stats& ts = r.pooled.time_s;
    const MeanCi q = mean_ci(r.q25_s), med = mean_ci(r.median_s), sp = mean_ci(r.speedup_s),
                 spb = mean_ci(r.speedup_best_s), vs = mean_ci(r.vendi_samples_s),
                 vsol = mean_ci(r.vendi_solutions_s);
    const std::string solver_cell = r.baseline ? r.solver + " *baseline*" : r.solver;
    const json* p = paper_value(paper, "table2_time_s", r.task, r.method);
    const json* pu = paper_value(paper, "table2_time_s", r.task, "uniform");
    const double p_speed = p && pu ? (*pu)["q25"].get<double>() / (*p)["q25"].get<double>() : kNaN;
    if (!r.skipped.empty()) {
      md << "| " << r.task << " | " << solver_cell << " | " << method_label(r.method)
         << " | skipped: " << r.skipped << " ||||||||||||\n";
    } else {
      md << "| " << r.task << " | " << solver_cell << " | " << method_label(r.method) << " | "
         << r.successes << " / " << r.samples << " | "
         << (ts.count ? fmt(ts.mean) + " ± " + fmt(ts.std, "%.3g") : "—") << " | "
         << (ts.count ? pm(q.mean, q.half) : "—") << " | "
         << (ts.count ? pm(med.mean, med.half) : "—") << " | "
         << (r.method == "uniform" ? "1" : pm(sp.mean, sp.half, "%.3g")) << " | "
         << (r.best_uniform.empty()
                 ? "—"
                 : pm(spb.mean, spb.half, "%.3g") + " (vs " + r.best_uniform + ")")
         << " | " << pm(vs.mean, vs.half, "%.3g") << " | " << pm(vsol.mean, vsol.half, "%.3g")
         << " | " << fmt(r.pooled.best_objective, "%.6g") << " | "
         << (p ? fmt((*p)["q25"].get<double>()) : "") << " | " << (p ? fmt(p_speed, "%.3g") : "")
         << " | " << (p ? fmt((*p)["vendi"].get<double>(), "%.0f") : "") << " |\n";
    }
    t2csv << r.task << ',' << r.solver << ',' << r.method << ',' << r.seeds << ',' << r.samples
          << ',' << r.successes << ',' << csv_num(ts.count ? ts.mean : kNaN) << ','
          << csv_num(ts.count ? ts.std : kNaN) << ',' << csv_num(ts.count ? ts.q25 : kNaN) << ','
          << csv_num(q.half) << ',' << csv_num(ts.count ? ts.median : kNaN) << ','
          << csv_num(med.half) << ',' << csv_num(r.speedup) << ',' << csv_num(sp.half) << ','
          << csv_num(vs.mean) << ',' << csv_num(vs.half) << ',' << csv_num(vsol.mean) << ','
          << csv_num(vsol.half) << ',' << csv_num(r.pooled.best_objective) << ','
          << csv_num(r.pooled.iterations.count ? r.pooled.iterations.median : kNaN) << ','
          << csv_num(r.wall_s) << ',' << (p ? csv_num((*p)["mean"].get<double>()) : "") << ','
          << (p ? csv_num((*p)["q25"].get<double>()) : "") << ','
          << (p ? csv_num((*p)["median"].get<double>()) : "") << ',' << csv_num(p_speed) << ','
          << (p ? csv_num((*p)["vendi"].get<double>()) : "") << ',' << csv_num(q.mean) << ','
          << csv_num(med.mean) << ',' << csv_num(sp.mean) << ',' << csv_num(spb.mean) << ','
          << csv_num(spb.half) << ',' << r.best_uniform << ',' << (r.baseline ? 1 : 0) << '\n';
    rows_json.push_back(
        {{"task", r.task},
         {"solver", r.solver},
         {"method", r.method},
         {"seeds", r.seeds},
         {"samples", r.samples},
         {"successes", r.successes},
         {"skipped", r.skipped},
         {"feasible_optimal_ratio", jnum(r.samples ? double(r.successes) / r.samples : kNaN)},
         {"feasible_optimal_ratio_ci95", jnum(mean_ci(r.ratio_s).half)},
         {"time_s", stats_json(ts)},
         {"time_q25_ci95_s", jnum(q.half)},
         {"time_median_ci95_s", jnum(med.half)},
         {"speedup_q25", jnum(r.speedup)},
         {"speedup_q25_ci95", jnum(sp.half)},
         {"speedup_q25_mean", jnum(sp.mean)},
         {"speedup_vs_best_uniform", jnum(spb.mean)},
         {"speedup_vs_best_uniform_ci95", jnum(spb.half)},
         {"best_uniform_solver", r.best_uniform},
         {"baseline_setting", r.baseline},
         {"time_q25_mean_s", jnum(q.mean)},
         {"time_median_mean_s", jnum(med.mean)},
         {"is_bound", r.method == kOracle},
         {"vendi_samples", jnum(vs.mean)},
         {"vendi_samples_ci95", jnum(vs.half)},
         {"vendi_solutions", jnum(vsol.mean)},
         {"vendi_solutions_ci95", jnum(vsol.half)},
         {"best_objective", jnum(r.pooled.best_objective)},
         {"iterations", stats_json(r.pooled.iterations)},
         {"violation_raw", stats_json(r.pooled.violation_raw)},
         {"violation_raw_mean_ci95", jnum(mean_ci(r.vraw_mean_s).half)},
         {"feasible_ratio_raw", r.pooled.feasible_ratio_raw},
         {"status_counts", r.pooled.status_counts},
         {"converged_but_infeasible", r.pooled.converged_infeasible},
         {"wall_time_s", r.wall_s},
         {"per_seed",
          {{"feasible_optimal_ratio", r.ratio_s},
           {"time_q25_s", r.q25_s},
           {"time_median_s", r.median_s},
           {"speedup_q25", r.speedup_s},
           {"speedup_vs_best_uniform", r.speedup_best_s}}},
         {"paper", p ? *p : json(nullptr)}});
  }
  md << "\n";

  // ---- Table 3: raw samples (identical across solvers: the first solver's cells)
  std::ostringstream t3csv;
  t3csv << "task,method,samples,violation_mean,violation_std,violation_mean_ci95,violation_q25,"
           "violation_median,raw_feasible_permille,vendi_samples,paper_violation_mean,"
           "paper_violation_std,paper_violation_q25,paper_violation_median,"
           "paper_feasible_permille\n";
  md << "## Table 3: raw samples, no solver\n\n"
     << stamp
     << " V = sum of max(g, 0) + sum of |h| in task units, on the raw guesses (the same guesses "
        "for every solver; from the first solver's cells).\n\n"
     << "| task | method | V mean ± std | V q25 | V median | raw feasible (‰) | paper V mean ± std "
        "| paper q25 | paper median | paper ‰ |\n|---|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& t : in.tasks) {
    if (t.solvers.empty()) continue;
    for (const auto& r : rows) {
      if (r.task != t.name || r.solver != t.solvers.front() || !r.skipped.empty()) continue;
      const ds::Stats& v = r.pooled.violation_raw;
      const json* p = paper_value(paper, "table3_raw", r.task, r.method);
      const MeanCi vc = mean_ci(r.vraw_mean_s);
      md << "| " << r.task << " | " << r.method << " | "
         << (v.count ? fmt(v.mean) + " ± " + fmt(v.std, "%.3g") : "—")
         << (std::isfinite(vc.half) ? " (CI ± " + fmt(vc.half, "%.2g") + ")" : "") << " | "
         << (v.count ? fmt(v.q25) : "—") << " | " << (v.count ? fmt(v.median) : "—") << " | "
         << fmt(1000 * r.pooled.feasible_ratio_raw, "%.1f") << " | "
         << (p ? fmt((*p)["mean"].get<double>()) + " ± " + fmt((*p)["std"].get<double>()) : "")
         << " | " << (p ? fmt((*p)["q25"].get<double>()) : "") << " | "
         << (p ? fmt((*p)["median"].get<double>()) : "") << " | "
         << (p ? fmt((*p)["feasible_permille"].get<double>(), "%.1f") : "") << " |\n";
      t3csv << r.task << ',' << r.method << ',' << r.samples << ','
            << csv_num(v.count ? v.mean : kNaN) << ',' << csv_num(v.count ? v.std : kNaN) << ','
            << csv_num(vc.half) << ',' << csv_num(v.count ? v.q25 : kNaN) << ','
            << csv_num(v.count ? v.median : kNaN) << ','
            << csv_num(1000 * r.pooled.feasible_ratio_raw) << ','
            << csv_num(mean_ci(r.vendi_samples_s).mean) << ','
            << (p ? csv_num((*p)["mean"].get<double>()) : "") << ','
            << (p ? csv_num((*p)["std"].get<double>()) : "") << ','
            << (p ? csv_num((*p)["q25"].get<double>()) : "") << ','
            << (p ? csv_num((*p)["median"].get<double>()) : "") << ','
            << (p ? csv_num((*p)["feasible_permille"].get<double>()) : "") << '\n';
    }
  }
  md << "\n";

  // ---- Failures by cause (crashed, timed out, numerical error, solver errors, ...)
  {
    std::ostringstream fm;
    int total = 0;
    for (const auto& c : in.cells) {
      if (!c.done || !c.skipped.empty()) continue;
      for (const auto& f : c.summary.value("failures", json::array())) {
        const std::string status = f.value("status", std::string());
        if (status == "infeasible" || status == "iteration_limit" || status == "converged")
          continue;  // ordinary outcomes of a local solver, counted in Table 1
        total += f.value("count", 0);
        std::string cause = f.value("cause", std::string());
        for (char& ch : cause)
          if (ch == '|' || ch == '\n') ch = ' ';
        fm << "| " << c.task << " | " << c.solver << " | " << c.generator << " | " << c.seed
           << " | " << status << " | " << f.value("count", 0) << " | " << cause << " |\n";
      }
    }
    md << "## Failures\n\n";
    if (total == 0) {
      md << "No solve crashed, timed out, hit a numerical error or a solver error.\n\n";
    } else {
      md << total
         << " solves crashed, timed out or failed with an error (each is recorded in its cell's "
            "records.jsonl with the cause; the other solves of the cell are unaffected):\n\n"
         << "| task | solver | method | seed | status | solves | cause |\n"
            "|---|---|---|---|---|---|---|\n"
         << fm.str() << "\n";
    }
  }

  // ---- Targets of the learned generators (issue 5)
  if (paper.contains("targets")) {
    const json& tg = paper["targets"];
    md << "## Against the targets\n\nTargets: " << tg.value("source", std::string()) << ".\n\n"
       << "| task | solver | method | ratio | target | speedup (q25, same settings) | target |\n"
       << "|---|---|---|---|---|---|---|\n";
    for (const auto& r : rows) {
      if ((r.method != "dm" && r.method != "cdm") || !r.skipped.empty()) continue;
      const double ratio = r.samples ? double(r.successes) / r.samples : kNaN;
      const double speedup = mean_ci(r.speedup_s).mean;
      const double rt = tg["ratio"].value(r.task, kNaN), st = tg["speedup"].value(r.task, kNaN);
      md << "| " << r.task << " | " << r.solver << " | " << r.method << " | "
         << fmt(100 * ratio, "%.1f") << "% | >= " << fmt(100 * rt, "%.0f") << "% "
         << (ratio >= rt - 1e-12 ? "met" : "missed") << " | " << fmt(speedup, "%.3g")
         << "x | >= " << fmt(st, "%.0f") << "x " << (speedup >= st ? "met" : "missed") << " |\n";
    }
    md << "\n";
  }

  // ---- Figures
  Figures figs;
  json cutoff_json = json::array();
  for (const auto& t : in.tasks) {
    for (const auto& s : t.solvers) {
      // Fig. 4: histogram of time to solution per method (log-spaced bins shared by all).
      double lo = std::numeric_limits<double>::infinity(), hi = 0;
      for (const auto& r : rows)
        if (r.task == t.name && r.solver == s)
          for (double v : r.times)
            if (v > 0) lo = std::min(lo, v), hi = std::max(hi, v);
      std::vector<ChartSeries> hist, cut;
      if (std::isfinite(lo) && hi > 0) {
        if (hi <= lo) hi = lo * 1.5;
        const int nb = 24;
        std::vector<double> edges(nb + 1);
        for (int k = 0; k <= nb; ++k)
          edges[k] = std::exp(std::log(lo) + (std::log(hi * 1.0001) - std::log(lo)) * k / nb);
        int mi = 0;
        for (const auto& r : rows) {
          if (r.task != t.name || r.solver != s) continue;
          ChartSeries cs;
          cs.label = r.method + " (" + std::to_string(r.successes) + ")";
          cs.colour = chart_colour(mi++);
          cs.step = true;
          cs.x = edges;
          cs.y.assign(nb, 0.0);
          for (double v : r.times) {
            int k = static_cast<int>(std::floor(nb * (std::log(v) - std::log(lo)) /
                                                (std::log(hi * 1.0001) - std::log(lo))));
            cs.y[std::clamp(k, 0, nb - 1)] += 1;
          }
          cs.dashed = r.method == kOracle;
          hist.push_back(std::move(cs));
        }
        ChartOptions o;
        o.title = t.name + " (" + s + "): time to solution of the verified solutions, per method";
        o.xlabel = "time to solution, sampling + solving [s]";
        o.ylabel = "verified solutions per bin";
        o.logx = true;
        o.note = "diffusolve " + rev_text + ", seeds " + seed_text + ", " +
                 mach.value("cpu", std::string()) + "; legend: (verified solutions)";
        const std::string name = "time-hist-" + t.name + "-" + s + ".svg";
        write_figure(out, figs, name, line_chart(hist, o),
                     "Time to solution per method, " + t.name + " with " + s +
                         " (paper Fig. 4): a method to the left solves faster.");

        // Cut-off curve: with a cut-off T every guess costs min(t, T); solutions found per
        // second of wall time with the sweep's workers = workers * found(T) / sum min(t, T).
        std::vector<const ds::ExperimentRecord*> all;
        for (const auto& r : rows)
          if (r.task == t.name && r.solver == s)
            all.insert(all.end(), r.records.begin(), r.records.end());
        const auto [tmin, tmax] = ds::time_range(all);
        mi = 0;
        for (const auto& r : rows) {
          if (r.task != t.name || r.solver != s) continue;
          ChartSeries cs;
          cs.label = r.method;
          cs.colour = chart_colour(mi++);
          cs.dashed = r.method == kOracle;
          double best_rate = 0, best_t = kNaN, full_rate = kNaN;
          if (tmax > 0) {
            const ds::CutoffCurve curve = ds::cutoff_curve(r.records, in.workers, tmin, tmax);
            cs.x = curve.cutoff_s;
            cs.y = curve.solutions_per_s;
            best_rate = curve.best_solutions_per_s, best_t = curve.best_cutoff_s;
            full_rate = curve.full_solutions_per_s;
          }
          cut.push_back(std::move(cs));
          cutoff_json.push_back({{"task", t.name},
                                 {"solver", s},
                                 {"method", r.method},
                                 {"best_cutoff_s", jnum(best_t)},
                                 {"solutions_per_s_at_best", best_rate},
                                 {"solutions_per_s_without_cutoff", jnum(full_rate)}});
        }
        ChartOptions oc;
        oc.title = t.name + " (" + s + "): verified solutions per second of wall time vs cut-off";
        oc.xlabel = "cut-off time per guess T [s] (a solve still running at T is abandoned)";
        oc.ylabel = "solutions / s (" + std::to_string(in.workers) + " workers)";
        oc.logx = true;
        oc.note = o.note;
        const std::string cname = "cutoff-" + t.name + "-" + s + ".svg";
        write_figure(out, figs, cname, line_chart(cut, oc),
                     "Cut-off-time curve, " + t.name + " with " + s +
                         ": throughput of verified solutions if every solve were stopped at T "
                         "(computed from the recorded times).");
      }
    }

    // Fig. 3: raw samples and their refined solutions for condition 0 of the showcase method.
    std::string show;
    for (const char* m : {"cdm", "dm", "cvae-lstm", "optimal-uniform", "uniform"})
      if (show.empty() && std::find(methods.begin(), methods.end(), m) != methods.end()) show = m;
    if (show.empty() && !methods.empty()) show = methods.front();
    const BenchCell* cell = nullptr;
    for (const auto& c : in.cells)
      if (!cell && c.task == t.name && c.generator == show && c.done && c.skipped.empty() &&
          !t.solvers.empty() && c.solver == t.solvers.front())
        cell = &c;
    if (cell && !cell->records.empty()) {
      try {
        std::vector<ds::ExperimentRecord> recs;
        for (const auto& r : cell->records)
          if (r.condition == 0) recs.push_back(r);
        if (!recs.empty()) {
          const json header = trajectories_header(*t.task, t.conditions, recs);
          std::vector<json> lines;
          for (const auto& r : recs) lines.push_back(trajectory_line(*t.task, t.conditions, r));
          PlotOptions po;
          po.condition = 0;
          po.max_paths = static_cast<int>(recs.size());
          po.raw = true;
          po.all_raw = true;
          po.title = show + ", " + cell->solver + ", seed " + std::to_string(cell->seed) +
                     ": every raw sample of the condition (dashed) and the distinct verified "
                     "solutions (solid); "
                     "diffusolve " +
                     rev_text;
          const std::string name = "raw-refined-" + t.name + ".svg";
          write_figure(out, figs, name, render_svg(header, lines, po),
                       "Raw samples of " + show + " and their refined solutions, " + t.name +
                           ", condition 0 (paper Fig. 3).");
        }
      } catch (const std::exception& e) {
        md << "(figure raw-refined-" << t.name << " not drawn: " << e.what() << ")\n\n";
      }
    }

    // Fig. 5: four diverse verified solutions of condition 0 (all methods pooled).
    std::vector<const ds::ExperimentRecord*> sols;
    std::map<const ds::ExperimentRecord*, std::string> found_by;
    for (const auto& c : in.cells)
      if (c.task == t.name && c.done)
        for (const auto& r : c.records)
          if (r.success && r.condition == 0 && r.job.result.x.size() == t.task->num_variables()) {
            sols.push_back(&r);
            found_by[&r] = c.generator;
          }
    const auto four = ds::diverse_solutions(
        sols, ds::solution_metric(t.task->lower_bounds(), t.task->upper_bounds()), 4);
    if (!four.empty()) {
      try {
        std::vector<ds::ExperimentRecord> recs;
        std::string who;
        for (const auto* r : four) {
          recs.push_back(*r);
          who += (who.empty() ? "" : ", ") + found_by[r] + " (J " +
                 fmt(r->job.final.objective, "%.5g") + ")";
        }
        const json header = trajectories_header(*t.task, t.conditions, recs);
        std::vector<json> lines;
        for (const auto& r : recs) lines.push_back(trajectory_line(*t.task, t.conditions, r));
        PlotOptions po;
        po.condition = 0;
        po.max_paths = 4;
        po.raw = false;
        po.dedupe = false;
        po.title =
            "the most spread-out verified solutions found by any method; diffusolve " + rev_text;
        const std::string name = "diverse-" + t.name + ".svg";
        write_figure(out, figs, name, render_svg(header, lines, po),
                     std::to_string(four.size()) + " diverse verified solutions, " + t.name +
                         ", condition 0 (paper Fig. 5), found by: " + who + ".");
      } catch (const std::exception& e) {
        md << "(figure diverse-" << t.name << " not drawn: " << e.what() << ")\n\n";
      }
    }
  }

  md << "## Cut-off time\n\nWith a cut-off T, a guess costs min(t, T) and counts only when its "
        "verified solution came by T. The best T maximises verified solutions per second of "
        "wall time ("
     << in.workers << " workers).\n\n"
     << "| task | solver | method | best cut-off [s] | solutions/s at best | solutions/s without "
        "cut-off |\n|---|---|---|---|---|---|\n";
  for (const auto& c : cutoff_json)
    md << "| " << c["task"].get<std::string>() << " | " << c["solver"].get<std::string>() << " | "
       << c["method"].get<std::string>() << " | "
       << (c["best_cutoff_s"].is_null() ? "—" : fmt(c["best_cutoff_s"].get<double>())) << " | "
       << fmt(c["solutions_per_s_at_best"].get<double>(), "%.3g") << " | "
       << (c["solutions_per_s_without_cutoff"].is_null()
               ? "—"
               : fmt(c["solutions_per_s_without_cutoff"].get<double>(), "%.3g"))
       << " |\n";
  md << "\n## Figures\n\n";
  for (const auto& [name, caption] : figs.items)
    md << "**" << caption << "**\n\n![" << name << "](figures/" << name << ")\n\n";

  // ---- The paper side by side
  md << "## Against the paper\n\n"
     << "The paper's numbers (" << paper.value("source", std::string("not found"))
     << ") are in "
        "the *paper* rows and columns above. What differs in scale:\n\n"
     << "- **Solver**: the paper refines with SNOPT (an SQP that exploits warm starts); we use "
        "Ipopt (interior point; exact Hessian where the sweep sets it) and NLopt SLSQP, with "
        "the per-solve limit of the task's protocol. Absolute times are not comparable; the "
        "speedup over uniform and the ratios are.\n"
     << "- **Machine**: " << machine
     << ", CPU only; the paper's times include Python overhead "
        "and its machine is not stated in the tables.\n"
     << "- **Guesses**: the paper uses 600 per method (20 conditions x 3 seeds x 10, cr3bp 600 at "
        "one thrust); this sweep uses ";
  for (const auto& t : in.tasks)
    md << t.name << " " << in.sweep.samples_for(t.name) * static_cast<int>(seeds.size()) << " ";
  md << "per method (seeds x guesses per cell).\n"
     << "- **Vendi score**: the paper's values (hundreds to 6000) are not on the scale of ours "
        "(the mean over conditions of one seed's Vendi score, at most the guesses per "
        "condition); compare the order of the methods, not the values.\n"
     << "- **Models and data**: the generators' models and solution banks are named with their "
        "SHA-256 above; data/README.md gives their sizes, training sets and training times.\n\n";

  // ---- Provenance
  md << "## Provenance\n\n```json\n"
     << prov.dump(2) << "\n```\n\nSweep:\n\n```json\n"
     << in.sweep.to_json().dump(2)
     << "\n```\n\nEvery cell's records, summary and options are in "
        "`cells/<task>/<solver>/<method>/seed-<seed>/`. Regenerate: `"
     << prov.value("command", std::string("dsrun bench")) << "` (finished cells are kept).\n";

  ds::write_text_atomic(out + "/report.md", md.str());
  ds::write_text_atomic(out + "/table1.csv", t1csv.str());
  ds::write_text_atomic(out + "/table2.csv", t2csv.str());
  ds::write_text_atomic(out + "/table3.csv", t3csv.str());
  json fig_json = json::array();
  for (const auto& [name, caption] : figs.items)
    fig_json.push_back({{"file", "figures/" + name}, {"caption", caption}});
  json report = {{"provenance", prov},
                 {"sweep", in.sweep.to_json()},
                 {"workers", in.workers},
                 {"cells_wall_time_s", cells_wall},
                 {"invocation_wall_time_s", in.invocation_wall_s},
                 {"cells_run", in.cells_run},
                 {"cells_resumed", in.cells_resumed},
                 {"cells_missing", missing_cells},
                 {"rows", rows_json},
                 {"cutoff", cutoff_json},
                 {"figures", fig_json},
                 {"paper", paper}};
  ds::write_text_atomic(out + "/report.json", report.dump(2) + "\n");
}

}  // namespace ds

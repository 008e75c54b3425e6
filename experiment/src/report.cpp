// The statistics of `dsrun bench`: the cells pooled into rows (task x solver setting x method)
// with 95% confidence intervals over seeds, the speedups, the cut-off curves, the failures, and
// the data of every figure, as one JSON document (report.json). report_render.cpp turns that
// document into report.md, the CSV tables and the SVG figures.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <map>
#include <set>

#include "diffusolve/experiment/report.hpp"

#include "diffusolve/experiment/records.hpp"
#include "diffusolve/experiment/statistics.hpp"
#include "diffusolve/experiment/svg_chart.hpp"
#include "diffusolve/files.hpp"
#include "diffusolve/loader.hpp"
#include "diffusolve/metrics.hpp"
#include "report_format.hpp"

using nlohmann::json;

namespace ds {

namespace {

using report_format::fmt;
using report_format::jnum;
using report_format::report_paper_value;
using report_format::report_revisions_text;

const double kNaN = std::numeric_limits<double>::quiet_NaN();

/// One row of Table 2 (and the inputs of Tables 1 and 3): a task x solver x method, pooled over
/// its seeds, with the per-seed values behind the CIs.
struct Row {
  std::string task, solver, method;
  int seeds = 0, samples = 0, successes = 0;
  std::string skipped;
  ds::ExperimentSummary pooled;
  std::vector<std::uint64_t> seed_ids;  ///< the seed of each per-seed value below
  std::vector<double> ratio_s, q25_s, median_s, vendi_samples_s, vendi_solutions_s, vraw_mean_s,
      speedup_s, speedup_best_s;
  double speedup = kNaN;      ///< pooled: uniform's pooled q25 / this row's pooled q25
  bool baseline = false;      ///< a baseline solver setting (uniform only)
  std::string best_uniform;   ///< the solver setting of the best-configured uniform
  std::vector<double> times;  ///< time to solution of every success (pooled)
  std::vector<const ds::ExperimentRecord*> records;
  double wall_s = 0;  ///< sum of the cells' wall times
};

std::vector<std::string> report_methods(const Sweep& sweep) {
  std::vector<std::string> methods = sweep.generators;
  if (sweep.oracle) methods.push_back(kOracle);
  return methods;
}

/// One row from the done cells of (task, solver, method); counts the cells not done yet.
Row pool_row(const BenchTask& t, const std::vector<BenchCell>& cells, const std::string& solver,
             const std::string& method, bool baseline, int& missing_cells) {
  const ds::VendiKernel kernel = ds::vendi_kernel(t.task->lower_bounds(), t.task->upper_bounds());
  const ds::SolutionMetric same =
      ds::solution_metric(t.task->lower_bounds(), t.task->upper_bounds());
  Row r;
  r.task = t.name, r.solver = solver, r.method = method, r.baseline = baseline;
  std::vector<ds::ExperimentRecord> pooled;
  for (const auto& c : cells) {
    if (c.task != t.name || c.solver != solver || c.generator != method) continue;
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
  return r;
}

/// Speedup of each method's q25 over uniform's, per seed (seed k against seed k: the same
/// conditions): (a) at the same task and solver setting; (b) against the best-configured
/// uniform, the uniform row of the task with the lowest mean-over-seeds q25 over every solver
/// setting the sweep ran (its baseline settings included).
void add_speedups(std::vector<Row>& rows) {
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
}

json row_json(const Row& r, const json& paper) {
  const MeanCi ratio = mean_ci(r.ratio_s), q = mean_ci(r.q25_s), med = mean_ci(r.median_s),
               sp = mean_ci(r.speedup_s), spb = mean_ci(r.speedup_best_s),
               vs = mean_ci(r.vendi_samples_s), vsol = mean_ci(r.vendi_solutions_s),
               vraw = mean_ci(r.vraw_mean_s);
  const json* p = report_paper_value(paper, "table2_time_s", r.task, r.method);
  return {{"task", r.task},
          {"solver", r.solver},
          {"method", r.method},
          {"seeds", r.seeds},
          {"samples", r.samples},
          {"successes", r.successes},
          {"skipped", r.skipped},
          {"feasible_optimal_ratio", jnum(r.samples ? double(r.successes) / r.samples : kNaN)},
          {"feasible_optimal_ratio_ci95", jnum(ratio.half)},
          {"feasible_optimal_ratio_mean", jnum(ratio.mean)},
          {"time_s", stats_json(r.pooled.time_s)},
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
          {"violation_raw_mean_ci95", jnum(vraw.half)},
          {"feasible_ratio_raw", r.pooled.feasible_ratio_raw},
          {"status_counts", r.pooled.status_counts},
          {"converged_but_infeasible", r.pooled.converged_infeasible},
          {"wall_time_s", r.wall_s},
          {"per_seed",
           {{"seed", r.seed_ids},
            {"feasible_optimal_ratio", r.ratio_s},
            {"time_q25_s", r.q25_s},
            {"time_median_s", r.median_s},
            {"speedup_q25", r.speedup_s},
            {"speedup_vs_best_uniform", r.speedup_best_s},
            {"vendi_samples", r.vendi_samples_s},
            {"vendi_solutions", r.vendi_solutions_s},
            {"violation_raw_mean", r.vraw_mean_s}}},
          {"paper", p ? *p : json(nullptr)}};
}

/// Per task: its conditions, guesses, solver settings, and the cells' wall and busy time.
json tasks_json(const ReportInput& in, const std::vector<Row>& rows) {
  json tasks = json::array();
  for (const auto& t : in.tasks) {
    double wall = 0, busy = 0;
    for (const auto& r : rows) {
      if (r.task != t.name) continue;
      wall += r.wall_s;
      for (const auto* rec : r.records)
        if (std::isfinite(rec->job.result.wall_time_s)) busy += rec->job.result.wall_time_s;
    }
    tasks.push_back({{"name", t.name},
                     {"solvers", t.solvers},
                     {"baseline_solvers", t.baseline_solvers},
                     {"conditions", t.conditions.size()},
                     {"samples_per_cell", in.sweep.samples_for(t.name)},
                     {"num_variables", t.task->num_variables()},
                     {"wall_time_s", wall},
                     {"busy_s", busy},
                     // busy / (workers x wall): the share of the workers' time spent solving
                     {"worker_use", jnum(busy / (std::max(in.workers, 1) * wall))},
                     {"vendi_bandwidth",
                      ds::vendi_kernel(t.task->lower_bounds(), t.task->upper_bounds()).bandwidth}});
  }
  return tasks;
}

/// Crashes, timeouts, numerical and solver errors, cell by cell (the ordinary outcomes of a
/// local solver, infeasible and iteration limit, are counted in Table 1 instead).
json failures_json(const std::vector<BenchCell>& cells) {
  json out = json::array();
  for (const auto& c : cells) {
    if (!c.done || !c.skipped.empty()) continue;
    for (const auto& f : c.summary.value("failures", json::array())) {
      const std::string status = f.value("status", std::string());
      if (status == "infeasible" || status == "iteration_limit" || status == "converged") continue;
      out.push_back({{"task", c.task},
                     {"solver", c.solver},
                     {"method", c.generator},
                     {"seed", c.seed},
                     {"status", status},
                     {"count", f.value("count", 0)},
                     {"cause", f.value("cause", std::string())}});
    }
  }
  return out;
}

json chart_json(const std::vector<ChartSeries>& series, const ChartOptions& o) {
  json s = json::array();
  for (const auto& c : series)
    s.push_back({{"label", c.label},
                 {"x", c.x},
                 {"y", c.y},
                 {"step", c.step},
                 {"dashed", c.dashed},
                 {"colour", c.colour}});
  return {{"series", s},
          {"options",
           {{"title", o.title},
            {"xlabel", o.xlabel},
            {"ylabel", o.ylabel},
            {"note", o.note},
            {"logx", o.logx},
            {"logy", o.logy},
            {"width", o.width},
            {"height", o.height},
            {"y_from_zero", o.y_from_zero}}}};
}

/// The figures' data: charts (series and options) and trajectory plots (the header and solve
/// lines of trajectories.jsonl with the plot's options), and the notes of figures not drawn.
struct FigureData {
  json figures = json::array();
  json cutoff = json::array();
  json notes = json::array();
  void add(const std::string& file, const std::string& caption, const char* kind, json data) {
    figures.push_back({{"file", "figures/" + file}, {"caption", caption}, {kind, std::move(data)}});
  }
};

/// Fig. 4 (time-to-solution histograms) and the cut-off curves of one task and solver setting.
void add_time_figures(FigureData& f, const std::vector<Row>& rows, const std::string& task,
                      const std::string& solver, int workers, const std::string& note) {
  double lo = std::numeric_limits<double>::infinity(), hi = 0;
  for (const auto& r : rows)
    if (r.task == task && r.solver == solver)
      for (double v : r.times)
        if (v > 0) lo = std::min(lo, v), hi = std::max(hi, v);
  if (!std::isfinite(lo) || hi <= 0) return;
  if (hi <= lo) hi = lo * 1.5;
  // Log-spaced bins shared by every method.
  const int nb = 24;
  const double llo = std::log(lo), lhi = std::log(hi * 1.0001);
  std::vector<double> edges(nb + 1);
  for (int k = 0; k <= nb; ++k) edges[k] = std::exp(llo + (lhi - llo) * k / nb);
  std::vector<ChartSeries> hist, cut;
  std::vector<const ds::ExperimentRecord*> all;
  for (const auto& r : rows)
    if (r.task == task && r.solver == solver)
      all.insert(all.end(), r.records.begin(), r.records.end());
  const auto [tmin, tmax] = ds::time_range(all);
  int mi = 0;
  for (const auto& r : rows) {
    if (r.task != task || r.solver != solver) continue;
    ChartSeries cs;
    cs.label = r.method + " (" + std::to_string(r.successes) + ")";
    cs.colour = chart_colour(mi);
    cs.step = true;
    cs.x = edges;
    cs.y.assign(nb, 0.0);
    for (double v : r.times) {
      const int k = static_cast<int>(std::floor(nb * (std::log(v) - llo) / (lhi - llo)));
      cs.y[std::clamp(k, 0, nb - 1)] += 1;
    }
    cs.dashed = r.method == kOracle;
    hist.push_back(std::move(cs));
    // Cut-off curve: with a cut-off T every guess costs min(t, T); solutions found per second
    // of wall time with the sweep's workers = workers * found(T) / sum min(t, T).
    ChartSeries cc;
    cc.label = r.method;
    cc.colour = chart_colour(mi++);
    cc.dashed = r.method == kOracle;
    double best_rate = 0, best_t = kNaN, full_rate = kNaN;
    if (tmax > 0) {
      const ds::CutoffCurve curve = ds::cutoff_curve(r.records, workers, tmin, tmax);
      cc.x = curve.cutoff_s;
      cc.y = curve.solutions_per_s;
      best_rate = curve.best_solutions_per_s, best_t = curve.best_cutoff_s;
      full_rate = curve.full_solutions_per_s;
    }
    cut.push_back(std::move(cc));
    f.cutoff.push_back({{"task", task},
                        {"solver", solver},
                        {"method", r.method},
                        {"best_cutoff_s", jnum(best_t)},
                        {"solutions_per_s_at_best", best_rate},
                        {"solutions_per_s_without_cutoff", jnum(full_rate)}});
  }
  ChartOptions o;
  o.title = task + " (" + solver + "): time to solution of the verified solutions, per method";
  o.xlabel = "time to solution, sampling + solving [s]";
  o.ylabel = "verified solutions per bin";
  o.logx = true;
  o.note = note + "; legend: (verified solutions)";
  f.add("time-hist-" + task + "-" + solver + ".svg",
        "Time to solution per method, " + task + " with " + solver +
            " (paper Fig. 4): a method to the left solves faster.",
        "chart", chart_json(hist, o));
  ChartOptions oc;
  oc.title = task + " (" + solver + "): verified solutions per second of wall time vs cut-off";
  oc.xlabel = "cut-off time per guess T [s] (a solve still running at T is abandoned)";
  oc.ylabel = "solutions / s (" + std::to_string(workers) + " workers)";
  oc.logx = true;
  oc.note = o.note;
  f.add("cutoff-" + task + "-" + solver + ".svg",
        "Cut-off-time curve, " + task + " with " + solver +
            ": throughput of verified solutions if every solve were stopped at T (computed from "
            "the recorded times).",
        "chart", chart_json(cut, oc));
}

/// A trajectory plot of records of condition 0: the trajectories.jsonl header and lines.
json plot_json(const BenchTask& t, const std::vector<ds::ExperimentRecord>& recs, int max_paths,
               bool raw, bool all_raw, bool dedupe, const std::string& title) {
  json lines = json::array();
  for (const auto& r : recs) lines.push_back(trajectory_line(*t.task, t.conditions, r));
  return {{"header", trajectories_header(*t.task, t.conditions, recs)},
          {"lines", lines},
          {"options",
           {{"condition", 0},
            {"max_paths", max_paths},
            {"raw", raw},
            {"all_raw", all_raw},
            {"dedupe", dedupe},
            {"title", title}}}};
}

/// Fig. 3: raw samples and their refined solutions for condition 0 of the showcase method.
void add_raw_refined(FigureData& f, const BenchTask& t, const std::vector<BenchCell>& cells,
                     const std::vector<std::string>& methods, const std::string& rev_text) {
  std::string show;
  for (const char* m : {"cdm", "dm", "cvae-lstm", "optimal-uniform", "uniform"})
    if (show.empty() && std::find(methods.begin(), methods.end(), m) != methods.end()) show = m;
  if (show.empty() && !methods.empty()) show = methods.front();
  const BenchCell* cell = nullptr;
  for (const auto& c : cells)
    if (!cell && c.task == t.name && c.generator == show && c.done && c.skipped.empty() &&
        !t.solvers.empty() && c.solver == t.solvers.front())
      cell = &c;
  if (!cell || cell->records.empty()) return;
  std::vector<ds::ExperimentRecord> recs;
  for (const auto& r : cell->records)
    if (r.condition == 0) recs.push_back(r);
  if (recs.empty()) return;
  const std::string name = "raw-refined-" + t.name + ".svg";
  try {
    f.add(name,
          "Raw samples of " + show + " and their refined solutions, " + t.name +
              ", condition 0 (paper Fig. 3).",
          "plot",
          plot_json(t, recs, static_cast<int>(recs.size()), true, true, true,
                    show + ", " + cell->solver + ", seed " + std::to_string(cell->seed) +
                        ": every raw sample of the condition (dashed) and the distinct verified "
                        "solutions (solid); diffusolve " +
                        rev_text));
  } catch (const std::exception& e) {
    f.notes.push_back("(figure raw-refined-" + t.name + " not drawn: " + e.what() + ")");
  }
}

/// Fig. 5: four diverse verified solutions of condition 0 (all methods pooled).
void add_diverse(FigureData& f, const BenchTask& t, const std::vector<BenchCell>& cells,
                 const std::string& rev_text) {
  std::vector<const ds::ExperimentRecord*> sols;
  std::map<const ds::ExperimentRecord*, std::string> found_by;
  for (const auto& c : cells)
    if (c.task == t.name && c.done)
      for (const auto& r : c.records)
        if (r.success && r.condition == 0 && r.job.result.x.size() == t.task->num_variables()) {
          sols.push_back(&r);
          found_by[&r] = c.generator;
        }
  const auto four = ds::diverse_solutions(
      sols, ds::solution_metric(t.task->lower_bounds(), t.task->upper_bounds()), 4);
  if (four.empty()) return;
  std::vector<ds::ExperimentRecord> recs;
  std::string who;
  for (const auto* r : four) {
    recs.push_back(*r);
    who += (who.empty() ? "" : ", ") + found_by[r] + " (J " + fmt(r->job.final.objective, "%.5g") +
           ")";
  }
  try {
    f.add("diverse-" + t.name + ".svg",
          std::to_string(four.size()) + " diverse verified solutions, " + t.name +
              ", condition 0 (paper Fig. 5), found by: " + who + ".",
          "plot",
          plot_json(t, recs, 4, false, false, false,
                    "the most spread-out verified solutions found by any method; diffusolve " +
                        rev_text));
  } catch (const std::exception& e) {
    f.notes.push_back("(figure diverse-" + t.name + " not drawn: " + e.what() + ")");
  }
}

json load_paper() {
  if (const std::string pp = ds::find_data_file("paper/diffusolve-paper.json"); !pp.empty()) {
    try {
      std::ifstream f(pp);
      return json::parse(f);
    } catch (const std::exception&) {
    }
  }
  return json();
}

}  // namespace

json report_json(const ReportInput& in) {
  const json paper = load_paper();
  const std::vector<std::string> methods = report_methods(in.sweep);
  std::vector<Row> rows;
  int missing_cells = 0;
  for (const auto& t : in.tasks) {
    std::vector<std::pair<std::string, bool>> settings;  // (solver, is a baseline setting)
    for (const auto& s : t.solvers) settings.emplace_back(s, false);
    for (const auto& s : t.baseline_solvers) settings.emplace_back(s, true);
    for (const auto& [s, is_baseline] : settings)
      for (const auto& m : methods)
        if (!is_baseline || m == "uniform")
          rows.push_back(pool_row(t, in.cells, s, m, is_baseline, missing_cells));
  }
  add_speedups(rows);

  // The revisions the cells were computed at (a resumed sweep may span several).
  std::set<std::string> revs;
  for (const auto& c : in.cells)
    if (c.done && c.summary.contains("provenance"))
      revs.insert(c.summary["provenance"].value("git_revision", std::string("?")));
  json report = {{"provenance", in.provenance},
                 {"sweep", in.sweep.to_json()},
                 {"workers", in.workers},
                 {"invocation_wall_time_s", in.invocation_wall_s},
                 {"cells_run", in.cells_run},
                 {"cells_resumed", in.cells_resumed},
                 {"cells_missing", missing_cells},
                 {"methods", methods},
                 {"seeds", in.sweep.seed_list()},
                 {"revisions", revs},
                 {"tasks", tasks_json(in, rows)},
                 {"failures", failures_json(in.cells)},
                 {"paper", paper}};
  double cells_wall = 0;
  json rows_json = json::array();
  for (const auto& r : rows) {
    cells_wall += r.wall_s;
    rows_json.push_back(row_json(r, paper));
  }
  report["cells_wall_time_s"] = cells_wall;
  report["rows"] = rows_json;

  const std::string rev_text = report_revisions_text(report);
  const auto seeds = in.sweep.seed_list();
  const std::string seed_text =
      seeds.size() == 1 ? std::to_string(seeds.front())
                        : std::to_string(seeds.front()) + ".." + std::to_string(seeds.back());
  const std::string note =
      "diffusolve " + rev_text + ", seeds " + seed_text + ", " +
      in.provenance.value("machine", json::object()).value("cpu", std::string());
  FigureData f;
  for (const auto& t : in.tasks) {
    for (const auto& s : t.solvers) add_time_figures(f, rows, t.name, s, in.workers, note);
    add_raw_refined(f, t, in.cells, methods, rev_text);
    add_diverse(f, t, in.cells, rev_text);
  }
  report["figures"] = f.figures;
  report["figure_notes"] = f.notes;
  report["cutoff"] = f.cutoff;
  return report;
}

void write_report(const ReportInput& in) {
  json report = report_json(in);
  // The rollouts behind the trajectory figures are large (megabytes): they go to
  // DIR/figures/<figure>.trajectories.jsonl (the format of `dsrun plot`), not into report.json.
  ds::make_output_dir(in.out + "/figures");
  std::vector<std::pair<json*, std::string>> plots;  // (plot, its file), still inline
  for (auto& f : report["figures"]) {
    if (!f.contains("plot")) continue;
    std::string data = f["file"].get<std::string>();
    data = data.substr(0, data.rfind('.')) + ".trajectories.jsonl";
    Trajectories t;
    t.header = f["plot"]["header"];
    t.solves.assign(f["plot"]["lines"].begin(), f["plot"]["lines"].end());
    write_trajectories(in.out + "/" + data, t);
    plots.emplace_back(&f["plot"], data);
  }
  // Drawn from the rollouts in memory (not read back from their files); report.json is written
  // whatever the rendering does.
  const auto write_json = [&] {
    for (auto& [plot, data] : plots) {
      plot->erase("header");
      plot->erase("lines");
      (*plot)["trajectories"] = data;
    }
    ds::write_text_atomic(in.out + "/report.json", report.dump(2) + "\n");
  };
  try {
    render_report(report, in.out);
  } catch (...) {
    write_json();
    throw;
  }
  write_json();
}

json read_report(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw InvalidInput(path + ": cannot open (expected a report.json of dsrun bench)");
  json r;
  try {
    r = json::parse(f);
  } catch (const std::exception& e) {
    throw InvalidInput(path + ": not JSON (" + e.what() + ")");
  }
  for (const char* key : {"provenance", "sweep", "rows", "tasks", "methods", "figures"})
    if (!r.is_object() || !r.contains(key))
      throw InvalidInput(path + ": no '" + std::string(key) +
                         "' (expected a report.json written by dsrun bench of diffusolve 0.9 or "
                         "later)");
  return r;
}

}  // namespace ds

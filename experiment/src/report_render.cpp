// The renderer of `dsrun bench`'s report: report.md, the CSV tables and the SVG figures, from
// the report.json document of report.cpp alone (no plugin, cell or model is read here).
#include <cmath>
#include <map>
#include <regex>
#include <sstream>

#include "diffusolve/experiment/report.hpp"

#include "diffusolve/experiment/records.hpp"
#include "diffusolve/experiment/svg_chart.hpp"
#include "diffusolve/experiment/svg_plot.hpp"
#include "diffusolve/files.hpp"
#include "diffusolve/types.hpp"
#include "diffusolve/verify.hpp"
#include "report_format.hpp"

using nlohmann::json;

namespace ds {

namespace {

using report_format::csv_num;
using report_format::fmt;
using report_format::num;
using report_format::pm;
using report_format::report_paper_value;
using report_format::report_revisions_text;

const double kNaN = std::numeric_limits<double>::quiet_NaN();

std::string str(const json& j, const char* key, const std::string& fallback = "") {
  return j.is_object() && j.contains(key) && j[key].is_string() ? j[key].get<std::string>()
                                                                : fallback;
}

/// A method's name in the tables: the oracle is labelled as the bound it is.
std::string method_label(const std::string& m) {
  return m == kOracle ? "oracle (bound)" : m;
}

std::string short_hash(const std::string& provenance) {
  static const std::regex re("sha256 ([0-9a-f]{12})");
  std::smatch m;
  return std::regex_search(provenance, m, re) ? m[1].str() : "";
}

/// What every section needs: the document and the strings made once from it.
struct Ctx {
  const json& r;
  const json& paper;
  const json& prov;
  std::string machine, seed_text, rev_text, stamp;
  std::size_t seed_count = 0;
  std::ostringstream md;

  explicit Ctx(const json& report)
      : r(report), paper(report.at("paper")), prov(report.at("provenance")) {
    const json mach = prov.value("machine", json::object());
    machine = str(mach, "cpu", "?") + ", " + std::to_string(mach.value("cores", 0)) + " cores, " +
              fmt(mach.value("memory_gib", 0.0), "%.0f") + " GiB, " + str(mach, "os", "?");
    const json& seeds = r.at("seeds");
    seed_count = seeds.size();
    seed_text = seeds.empty()       ? "?"
                : seeds.size() == 1 ? std::to_string(seeds.front().get<std::uint64_t>())
                                    : std::to_string(seeds.front().get<std::uint64_t>()) + ".." +
                                          std::to_string(seeds.back().get<std::uint64_t>());
    rev_text = report_revisions_text(r);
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
    stamp = "Machine: " + machine + ". Cells computed at revision " + rev_text + ", seeds " +
            seed_text +
            ". Dataset/model SHA-256 (first 12): " + (hash_text.empty() ? "none" : hash_text) + ".";
  }
  const json* paper_value(const char* table, const std::string& task,
                          const std::string& method) const {
    return report_paper_value(paper, table, task, method);
  }
  bool first_solver_row(const json& row, const json& task) const {
    return row["task"] == task["name"] && !task["solvers"].empty() &&
           row["solver"] == task["solvers"].front();
  }
};

void render_intro(Ctx& c) {
  const json& r = c.r;
  std::ostringstream& md = c.md;
  const int workers = r.value("workers", 1);
  md << "# diffusolve benchmark report\n\n"
     << "Written by `" << str(c.prov, "command", "dsrun bench") << "` at "
     << str(c.prov, "timestamp_utc") << " (revision " << str(c.prov, "git_revision", "?")
     << ").\n\n"
     << "- **Machine**: " << c.machine << "; " << workers << " worker process(es) per cell"
     << (c.prov.value("mpi_ranks", 1) > 1
             ? ", " + std::to_string(c.prov.value("mpi_ranks", 1)) + " MPI ranks"
             : "")
     << ".\n"
     << "- **Sweep**: " << str(r["sweep"], "source") << "; tasks ";
  for (const auto& t : r["tasks"])
    md << t["name"].get<std::string>() << " (" << t["samples_per_cell"].get<int>()
       << " guesses per cell over " << t["conditions"].get<std::size_t>() << " conditions) ";
  md << "; methods";
  for (const auto& m : r["methods"]) md << " " << m.get<std::string>();
  md << "; seeds " << c.seed_text << " (" << c.seed_count << " per method, so "
     << "each method's pooled figures come from seeds x guesses per cell).\n";
  std::map<std::string, std::pair<double, double>> task_time;  // name -> (wall, worker use)
  for (const auto& t : r["tasks"])
    task_time[t["name"].get<std::string>()] = {num(t, "wall_time_s"), num(t, "worker_use")};
  md << "- **Wall time**: the cells took " << fmt(num(r, "cells_wall_time_s"), "%.0f")
     << " s together (";
  bool first = true;
  for (const auto& [t, wb] : task_time) {
    md << (first ? "" : ", ") << t << " " << fmt(wb.first, "%.0f") << " s";
    if (std::isfinite(wb.second)) md << " at " << fmt(100 * wb.second, "%.0f") << "% worker use";
    first = false;
  }
  const int missing = r.value("cells_missing", 0);
  md << "); this invocation " << fmt(num(r, "invocation_wall_time_s"), "%.0f") << " s, "
     << r.value("cells_run", 0) << " cells run, " << r.value("cells_resumed", 0) << " found done";
  if (missing > 0) md << ", **" << missing << " missing** (rerun to complete)";
  md << ".\n";
}

void render_method_notes(Ctx& c) {
  std::ostringstream& md = c.md;
  md << "- **Protocol** (docs/protocol.md): a solve counts when the solver reports convergence "
        "AND core's independent check passes (max violation <= "
     << fmt(c.prov.value("feas_tol", kDefaultFeasTol))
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
  for (const auto& t : c.r["tasks"])
    if (t.contains("vendi_bandwidth"))
      md << t["name"].get<std::string>() << " " << fmt(num(t, "vendi_bandwidth"), "%.3g") << ", ";
  md << "fixed per task), per condition, averaged over conditions; at most the guesses per "
        "condition (uniform guesses score about 7 of 10).\n";
  bool dirty = false;
  for (const auto& rev : c.r.value("revisions", json::array())) {
    const std::string s = rev.get<std::string>();
    dirty = dirty || s.find("dirty") != std::string::npos || s == "?";
  }
  if (dirty || str(c.prov, "git_revision", "?").find("dirty") != std::string::npos)
    md << "- **Not a clean revision**: some cells or this report were computed from a working "
          "tree with uncommitted changes (revisions above); do not ship this report.\n";
  md << "\n";
}

/// The methods (no oracle) at each task's first solver setting, the speedup against the
/// best-configured uniform first.
void render_headline(Ctx& c) {
  std::ostringstream& md = c.md;
  md << "## Headline\n\n"
     << "Per task at its first solver setting; mean over seeds ± 95% t-interval. The speedup "
        "that counts is the one against the best-configured uniform (uniform at its fastest "
        "solver setting of this sweep, named in brackets); the oracle, a bound, is in Table 2."
        "\n\n| task | solver | method | feasible-optimal (%) | q25 [s] | speedup vs best "
        "uniform | speedup, same settings | raw V mean |\n|---|---|---|---|---|---|---|---|\n";
  for (const auto& t : c.r["tasks"])
    for (const auto& row : c.r["rows"]) {
      if (!c.first_solver_row(row, t) || row["method"] == kOracle ||
          !row["skipped"].get<std::string>().empty())
        continue;
      const json& v = row["violation_raw"];
      const std::string best = row["best_uniform_solver"];
      md << "| " << row["task"].get<std::string>() << " | " << row["solver"].get<std::string>()
         << " | " << row["method"].get<std::string>() << " | "
         << pm(100 * num(row, "feasible_optimal_ratio_mean"),
               100 * num(row, "feasible_optimal_ratio_ci95"), "%.1f")
         << " | " << pm(num(row, "time_q25_mean_s"), num(row, "time_q25_ci95_s")) << " | "
         << (best.empty() ? "—"
                          : pm(num(row, "speedup_vs_best_uniform"),
                               num(row, "speedup_vs_best_uniform_ci95"), "%.3g") +
                                " (" + best + ")")
         << " | "
         << (row["method"] == "uniform"
                 ? "1"
                 : pm(num(row, "speedup_q25_mean"), num(row, "speedup_q25_ci95"), "%.3g"))
         << " | " << (v.value("count", 0) ? fmt(num(v, "mean")) : "—") << " |\n";
    }
  md << "\n";
}

std::string render_table1(Ctx& c) {
  std::ostringstream& md = c.md;
  std::ostringstream csv;
  csv << "task,solver,method,seeds,samples,successes,ratio,ratio_ci95,paper_ratio\n";
  const json& methods = c.r["methods"];
  md << "## Table 1: feasible-optimal ratio (%)\n\n" << c.stamp << "\n\n| task | solver |";
  for (const auto& m : methods) md << " " << method_label(m) << " |";
  md << "\n|---|---|";
  for (std::size_t i = 0; i < methods.size(); ++i) md << "---|";
  md << "\n";
  for (const auto& t : c.r["tasks"]) {
    const std::string name = t["name"];
    for (const auto& s : t["solvers"]) {
      md << "| " << name << " | " << s.get<std::string>() << " |";
      for (const auto& row : c.r["rows"]) {
        if (row["task"] != name || row["solver"] != s) continue;
        const std::string skipped = row["skipped"];
        md << " "
           << (skipped.empty() ? pm(100 * num(row, "feasible_optimal_ratio_mean"),
                                    100 * num(row, "feasible_optimal_ratio_ci95"), "%.1f")
                               : "skipped")
           << " |";
        const json* p = c.paper_value("table1_ratio_percent", name, row["method"]);
        csv << name << ',' << s.get<std::string>() << ',' << row["method"].get<std::string>() << ','
            << row["seeds"].get<int>() << ',' << row["samples"].get<int>() << ','
            << row["successes"].get<int>() << ',' << csv_num(num(row, "feasible_optimal_ratio"))
            << ',' << csv_num(num(row, "feasible_optimal_ratio_ci95")) << ','
            << (p ? csv_num(p->get<double>() / 100) : "") << '\n';
      }
      md << "\n";
    }
    if (c.paper.is_object() && c.paper.contains("table1_ratio_percent") &&
        c.paper["table1_ratio_percent"].contains(name)) {
      md << "| " << name << " | *paper (" << str(c.paper, "solver", "SNOPT") << ")* |";
      for (const auto& m : methods) {
        const json* p = c.paper_value("table1_ratio_percent", name, m);
        md << " " << (p ? "*" + fmt(p->get<double>(), "%.2f") + "*" : "") << " |";
      }
      md << "\n";
    }
  }
  md << "\n";
  return csv.str();
}

void render_table2_md(Ctx& c, const json& row) {
  const json& ts = row["time_s"];
  const bool timed = ts.value("count", 0) > 0;
  const std::string solver_cell =
      row["solver"].get<std::string>() + (row["baseline_setting"].get<bool>() ? " *baseline*" : "");
  const std::string lead = "| " + row["task"].get<std::string>() + " | " + solver_cell + " | " +
                           method_label(row["method"]) + " | ";
  const std::string skipped = row["skipped"];
  if (!skipped.empty()) {
    c.md << lead << "skipped: " << skipped << " ||||||||||||\n";
    return;
  }
  const json* p = c.paper_value("table2_time_s", row["task"], row["method"]);
  const json* pu = c.paper_value("table2_time_s", row["task"], "uniform");
  const double p_speed = p && pu ? num(*pu, "q25") / num(*p, "q25") : kNaN;
  const std::string best = row["best_uniform_solver"];
  c.md << lead << row["successes"].get<int>() << " / " << row["samples"].get<int>() << " | "
       << (timed ? fmt(num(ts, "mean")) + " ± " + fmt(num(ts, "std"), "%.3g") : "—") << " | "
       << (timed ? pm(num(row, "time_q25_mean_s"), num(row, "time_q25_ci95_s")) : "—") << " | "
       << (timed ? pm(num(row, "time_median_mean_s"), num(row, "time_median_ci95_s")) : "—")
       << " | "
       << (row["method"] == "uniform"
               ? "1"
               : pm(num(row, "speedup_q25_mean"), num(row, "speedup_q25_ci95"), "%.3g"))
       << " | "
       << (best.empty() ? "—"
                        : pm(num(row, "speedup_vs_best_uniform"),
                             num(row, "speedup_vs_best_uniform_ci95"), "%.3g") +
                              " (vs " + best + ")")
       << " | " << pm(num(row, "vendi_samples"), num(row, "vendi_samples_ci95"), "%.3g") << " | "
       << pm(num(row, "vendi_solutions"), num(row, "vendi_solutions_ci95"), "%.3g") << " | "
       << fmt(num(row, "best_objective"), "%.6g") << " | " << (p ? fmt(num(*p, "q25")) : "")
       << " | " << (p ? fmt(p_speed, "%.3g") : "") << " | "
       << (p ? fmt(num(*p, "vendi"), "%.0f") : "") << " |\n";
}

void render_table2_csv(Ctx& c, const json& row, std::ostringstream& csv) {
  const json& ts = row["time_s"];
  const bool timed = ts.value("count", 0) > 0;
  const json& it = row["iterations"];
  const json* p = c.paper_value("table2_time_s", row["task"], row["method"]);
  const json* pu = c.paper_value("table2_time_s", row["task"], "uniform");
  const double p_speed = p && pu ? num(*pu, "q25") / num(*p, "q25") : kNaN;
  const auto paper = [&](const char* key) { return p ? csv_num(num(*p, key)) : std::string(); };
  const auto t = [&](const char* key) { return csv_num(timed ? num(ts, key) : kNaN); };
  csv << row["task"].get<std::string>() << ',' << row["solver"].get<std::string>() << ','
      << row["method"].get<std::string>() << ',' << row["seeds"].get<int>() << ','
      << row["samples"].get<int>() << ',' << row["successes"].get<int>() << ',' << t("mean") << ','
      << t("std") << ',' << t("q25") << ',' << csv_num(num(row, "time_q25_ci95_s")) << ','
      << t("median") << ',' << csv_num(num(row, "time_median_ci95_s")) << ','
      << csv_num(num(row, "speedup_q25")) << ',' << csv_num(num(row, "speedup_q25_ci95")) << ','
      << csv_num(num(row, "vendi_samples")) << ',' << csv_num(num(row, "vendi_samples_ci95")) << ','
      << csv_num(num(row, "vendi_solutions")) << ',' << csv_num(num(row, "vendi_solutions_ci95"))
      << ',' << csv_num(num(row, "best_objective")) << ','
      << csv_num(it.value("count", 0) ? num(it, "median") : kNaN) << ','
      << csv_num(num(row, "wall_time_s")) << ',' << paper("mean") << ',' << paper("q25") << ','
      << paper("median") << ',' << csv_num(p_speed) << ',' << paper("vendi") << ','
      << csv_num(num(row, "time_q25_mean_s")) << ',' << csv_num(num(row, "time_median_mean_s"))
      << ',' << csv_num(num(row, "speedup_q25_mean")) << ','
      << csv_num(num(row, "speedup_vs_best_uniform")) << ','
      << csv_num(num(row, "speedup_vs_best_uniform_ci95")) << ','
      << row["best_uniform_solver"].get<std::string>() << ','
      << (row["baseline_setting"].get<bool>() ? 1 : 0) << '\n';
}

std::string render_table2(Ctx& c) {
  std::ostringstream csv;
  csv << "task,solver,method,seeds,samples,successes,time_mean_s,time_std_s,time_q25_s,"
         "time_q25_ci95_s,time_median_s,time_median_ci95_s,speedup_q25,speedup_ci95,"
         "vendi_samples,vendi_samples_ci95,vendi_solutions,vendi_solutions_ci95,"
         "best_objective,median_iterations,wall_time_s,paper_time_mean_s,paper_time_q25_s,"
         "paper_time_median_s,paper_speedup_q25,paper_vendi,time_q25_mean_s,"
         "time_median_mean_s,speedup_q25_mean,speedup_vs_best_uniform,"
         "speedup_vs_best_uniform_ci95,best_uniform_solver,baseline_setting\n";
  c.md << "## Table 2: time to solution (sampling + solving) and diversity\n\n"
       << c.stamp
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
  for (const auto& row : c.r["rows"]) {
    render_table2_md(c, row);
    render_table2_csv(c, row, csv);
  }
  c.md << "\n";
  return csv.str();
}

/// Raw samples (identical across solvers: the first solver's cells).
std::string render_table3(Ctx& c) {
  std::ostringstream& md = c.md;
  std::ostringstream csv;
  csv << "task,method,samples,violation_mean,violation_std,violation_mean_ci95,violation_q25,"
         "violation_median,raw_feasible_permille,vendi_samples,paper_violation_mean,"
         "paper_violation_std,paper_violation_q25,paper_violation_median,"
         "paper_feasible_permille\n";
  md << "## Table 3: raw samples, no solver\n\n"
     << c.stamp
     << " V = sum of max(g, 0) + sum of |h| in task units, on the raw guesses (the same guesses "
        "for every solver; from the first solver's cells).\n\n"
     << "| task | method | V mean ± std | V q25 | V median | raw feasible (‰) | paper V mean ± std "
        "| paper q25 | paper median | paper ‰ |\n|---|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& t : c.r["tasks"])
    for (const auto& row : c.r["rows"]) {
      if (!c.first_solver_row(row, t) || !row["skipped"].get<std::string>().empty()) continue;
      const json& v = row["violation_raw"];
      const bool have = v.value("count", 0) > 0;
      const json* p = c.paper_value("table3_raw", row["task"], row["method"]);
      const auto pv = [&](const char* key) { return p ? num(*p, key) : kNaN; };
      const double half = num(row, "violation_raw_mean_ci95");
      const double feasible = 1000 * num(row, "feasible_ratio_raw");
      md << "| " << row["task"].get<std::string>() << " | " << row["method"].get<std::string>()
         << " | " << (have ? fmt(num(v, "mean")) + " ± " + fmt(num(v, "std"), "%.3g") : "—")
         << (std::isfinite(half) ? " (CI ± " + fmt(half, "%.2g") + ")" : "") << " | "
         << (have ? fmt(num(v, "q25")) : "—") << " | " << (have ? fmt(num(v, "median")) : "—")
         << " | " << fmt(feasible, "%.1f") << " | "
         << (p ? fmt(pv("mean")) + " ± " + fmt(pv("std")) : "") << " | "
         << (p ? fmt(pv("q25")) : "") << " | " << (p ? fmt(pv("median")) : "") << " | "
         << (p ? fmt(pv("feasible_permille"), "%.1f") : "") << " |\n";
      const auto vv = [&](const char* key) { return csv_num(have ? num(v, key) : kNaN); };
      const auto pc = [&](const char* key) { return p ? csv_num(pv(key)) : std::string(); };
      csv << row["task"].get<std::string>() << ',' << row["method"].get<std::string>() << ','
          << row["samples"].get<int>() << ',' << vv("mean") << ',' << vv("std") << ','
          << csv_num(half) << ',' << vv("q25") << ',' << vv("median") << ',' << csv_num(feasible)
          << ',' << csv_num(num(row, "vendi_samples")) << ',' << pc("mean") << ',' << pc("std")
          << ',' << pc("q25") << ',' << pc("median") << ',' << pc("feasible_permille") << '\n';
    }
  md << "\n";
  return csv.str();
}

/// Crashes, timeouts, numerical and solver errors.
void render_failures(Ctx& c) {
  std::ostringstream fm;
  int total = 0;
  for (const auto& f : c.r.value("failures", json::array())) {
    total += f.value("count", 0);
    std::string cause = str(f, "cause");
    for (char& ch : cause)
      if (ch == '|' || ch == '\n') ch = ' ';
    fm << "| " << str(f, "task") << " | " << str(f, "solver") << " | " << str(f, "method") << " | "
       << f.value("seed", std::uint64_t{0}) << " | " << str(f, "status") << " | "
       << f.value("count", 0) << " | " << cause << " |\n";
  }
  c.md << "## Failures\n\n";
  if (total == 0) {
    c.md << "No solve crashed, timed out, hit a numerical error or a solver error.\n\n";
    return;
  }
  c.md << total
       << " solves crashed, timed out or failed with an error (each is recorded in its cell's "
          "records.jsonl with the cause; the other solves of the cell are unaffected):\n\n"
       << "| task | solver | method | seed | status | solves | cause |\n"
          "|---|---|---|---|---|---|---|\n"
       << fm.str() << "\n";
}

/// The learned generators against the targets of the paper's file.
void render_targets(Ctx& c) {
  if (!c.paper.is_object() || !c.paper.contains("targets")) return;
  const json& tg = c.paper["targets"];
  c.md << "## Against the targets\n\nTargets: " << str(tg, "source") << ".\n\n"
       << "| task | solver | method | ratio | target | speedup (q25, same settings) | target |\n"
       << "|---|---|---|---|---|---|---|\n";
  for (const auto& row : c.r["rows"]) {
    if ((row["method"] != "dm" && row["method"] != "cdm") ||
        !row["skipped"].get<std::string>().empty())
      continue;
    const double ratio = num(row, "feasible_optimal_ratio");
    const double speedup = num(row, "speedup_q25_mean");
    const std::string task = row["task"];
    const double rt = tg["ratio"].value(task, kNaN), st = tg["speedup"].value(task, kNaN);
    c.md << "| " << task << " | " << row["solver"].get<std::string>() << " | "
         << row["method"].get<std::string>() << " | " << fmt(100 * ratio, "%.1f")
         << "% | >= " << fmt(100 * rt, "%.0f") << "% " << (ratio >= rt - 1e-12 ? "met" : "missed")
         << " | " << fmt(speedup, "%.3g") << "x | >= " << fmt(st, "%.0f") << "x "
         << (speedup >= st ? "met" : "missed") << " |\n";
  }
  c.md << "\n";
}

std::vector<double> doubles(const json& a) {
  std::vector<double> v;
  for (const auto& x : a) v.push_back(x.is_number() ? x.get<double>() : kNaN);
  return v;
}

std::string draw_chart(const json& chart) {
  std::vector<ChartSeries> series;
  for (const auto& s : chart.at("series")) {
    ChartSeries cs;
    cs.label = str(s, "label");
    cs.x = doubles(s.at("x"));
    cs.y = doubles(s.at("y"));
    cs.step = s.value("step", false);
    cs.dashed = s.value("dashed", false);
    cs.colour = str(s, "colour");
    series.push_back(std::move(cs));
  }
  const json& o = chart.at("options");
  ChartOptions opt;
  opt.title = str(o, "title"), opt.xlabel = str(o, "xlabel"), opt.ylabel = str(o, "ylabel");
  opt.note = str(o, "note");
  opt.logx = o.value("logx", false), opt.logy = o.value("logy", false);
  opt.width = o.value("width", opt.width), opt.height = o.value("height", opt.height);
  opt.y_from_zero = o.value("y_from_zero", true);
  return line_chart(series, opt);
}

std::string draw_plot(const json& plot, const std::string& data_dir) {
  const json& o = plot.at("options");
  PlotOptions po;
  po.condition = o.value("condition", 0);
  po.max_paths = o.value("max_paths", 8);
  po.raw = o.value("raw", true);
  po.all_raw = o.value("all_raw", false);
  po.dedupe = o.value("dedupe", true);
  po.title = str(o, "title");
  if (plot.contains("trajectories")) {
    const Trajectories t = read_trajectories(data_dir + "/" + str(plot, "trajectories"));
    return render_svg(t.header, t.solves, po);
  }
  const std::vector<json> lines(plot.at("lines").begin(), plot.at("lines").end());
  return render_svg(plot.at("header"), lines, po);
}

/// Draws every figure into DIR/figures; returns those drawn as (file, caption).
std::vector<std::pair<std::string, std::string>> render_figures(Ctx& c, const std::string& out,
                                                                const std::string& data_dir) {
  for (const auto& n : c.r.value("figure_notes", json::array()))
    c.md << n.get<std::string>() << "\n\n";
  std::vector<std::pair<std::string, std::string>> drawn;
  for (const auto& f : c.r["figures"]) {
    const std::string file = str(f, "file");
    try {
      std::string svg;
      if (f.contains("chart"))
        svg = draw_chart(f["chart"]);
      else if (f.contains("plot"))
        svg = draw_plot(f["plot"], data_dir);
      else
        continue;  // a report of an older revision: its figures are files, not data
      ds::write_text_atomic(out + "/" + file, svg);
      drawn.emplace_back(file, str(f, "caption"));
    } catch (const std::exception& e) {
      std::string stem = file.substr(file.rfind('/') + 1);
      stem = stem.substr(0, stem.rfind('.'));
      c.md << "(figure " << stem << " not drawn: " << e.what() << ")\n\n";
    }
  }
  return drawn;
}

void render_cutoff(Ctx& c, const std::vector<std::pair<std::string, std::string>>& drawn) {
  std::ostringstream& md = c.md;
  md << "## Cut-off time\n\nWith a cut-off T, a guess costs min(t, T) and counts only when its "
        "verified solution came by T. The best T maximises verified solutions per second of "
        "wall time ("
     << c.r.value("workers", 1) << " workers).\n\n"
     << "| task | solver | method | best cut-off [s] | solutions/s at best | solutions/s without "
        "cut-off |\n|---|---|---|---|---|---|\n";
  for (const auto& k : c.r.value("cutoff", json::array()))
    md << "| " << str(k, "task") << " | " << str(k, "solver") << " | " << str(k, "method") << " | "
       << fmt(num(k, "best_cutoff_s")) << " | " << fmt(num(k, "solutions_per_s_at_best"), "%.3g")
       << " | " << fmt(num(k, "solutions_per_s_without_cutoff"), "%.3g") << " |\n";
  md << "\n## Figures\n\n";
  for (const auto& [file, caption] : drawn)
    md << "**" << caption << "**\n\n![" << file.substr(file.rfind('/') + 1) << "](" << file
       << ")\n\n";
}

void render_paper_and_provenance(Ctx& c) {
  std::ostringstream& md = c.md;
  md << "## Against the paper\n\n"
     << "The paper's numbers (" << str(c.paper, "source", "not found")
     << ") are in "
        "the *paper* rows and columns above. What differs in scale:\n\n"
     << "- **Solver**: the paper refines with SNOPT (an SQP that exploits warm starts); we use "
        "Ipopt (interior point; exact Hessian where the sweep sets it) and NLopt SLSQP, with "
        "the per-solve limit of the task's protocol. Absolute times are not comparable; the "
        "speedup over uniform and the ratios are.\n"
     << "- **Machine**: " << c.machine
     << ", CPU only; the paper's times include Python overhead "
        "and its machine is not stated in the tables.\n"
     << "- **Guesses**: the paper uses 600 per method (20 conditions x 3 seeds x 10, cr3bp 600 at "
        "one thrust); this sweep uses ";
  for (const auto& t : c.r["tasks"])
    md << t["name"].get<std::string>() << " "
       << t["samples_per_cell"].get<int>() * static_cast<int>(c.seed_count) << " ";
  md << "per method (seeds x guesses per cell).\n"
     << "- **Vendi score**: the paper's values (hundreds to 6000) are not on the scale of ours "
        "(the mean over conditions of one seed's Vendi score, at most the guesses per "
        "condition); compare the order of the methods, not the values.\n"
     << "- **Models and data**: the generators' models and solution banks are named with their "
        "SHA-256 above; data/README.md gives their sizes, training sets and training times.\n\n";
  md << "## Provenance\n\n```json\n"
     << c.prov.dump(2) << "\n```\n\nSweep:\n\n```json\n"
     << c.r["sweep"].dump(2)
     << "\n```\n\nEvery cell's records, summary and options are in "
        "`cells/<task>/<solver>/<method>/seed-<seed>/`. Regenerate: `"
     << str(c.prov, "command", "dsrun bench") << "` (finished cells are kept).\n";
}

}  // namespace

void render_report(const json& report, const std::string& out, const std::string& data_dir) {
  for (const char* key : {"provenance", "sweep", "rows", "tasks", "methods", "seeds", "paper"})
    if (!report.is_object() || !report.contains(key))
      throw InvalidInput("report: no '" + std::string(key) + "' in the report document");
  ds::make_output_dir(out + "/figures");
  Ctx c(report);
  render_intro(c);
  render_method_notes(c);
  render_headline(c);
  const std::string t1 = render_table1(c);
  const std::string t2 = render_table2(c);
  const std::string t3 = render_table3(c);
  render_failures(c);
  render_targets(c);
  const auto drawn = render_figures(c, out, data_dir.empty() ? out : data_dir);
  render_cutoff(c, drawn);
  render_paper_and_provenance(c);
  ds::write_text_atomic(out + "/report.md", c.md.str());
  ds::write_text_atomic(out + "/table1.csv", t1);
  ds::write_text_atomic(out + "/table2.csv", t2);
  ds::write_text_atomic(out + "/table3.csv", t3);
}

}  // namespace ds

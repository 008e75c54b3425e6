// dsrun data info | merge | filter — inspect and transform HDF5 solution datasets.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <unordered_set>

#include "commands.hpp"
#include "diffusolve/dataset.hpp"
#include "diffusolve/experiment/datasets.hpp"
#include "diffusolve/files.hpp"
#include "diffusolve/loader.hpp"
#include "diffusolve/metrics.hpp"
#include "diffusolve/model_file.hpp"
#include "diffusolve/provenance.hpp"
#include "diffusolve/seal.hpp"

using nlohmann::json;

namespace dsrun {
namespace {

// The task's training-data threshold (J <= threshold), from --task or the file's task name.
double task_threshold(const DataArgs& a, const std::string& file_task, bool required) {
  const std::string name = a.task.empty() ? file_task : a.task;
  try {
    auto task = ds::load_task(name);
    apply_options(*task, a.task_opts, "--task-opt");
    return task->spec().objective_threshold;
  } catch (const ds::PluginError& e) {
    if (required)
      throw ds::InvalidInput("the objective threshold comes from task '" + name +
                             "', which cannot be loaded (" + e.what() +
                             "); pass --max-objective J or --task PATH");
    return std::numeric_limits<double>::quiet_NaN();
  }
}

std::string status_name(int s) {
  return std::string(ds::to_string(static_cast<ds::SolveStatus>(s)));
}

}  // namespace

int cmd_data_info(const DataArgs& a) {
  if (a.inputs.size() != 1)
    throw ds::InvalidInput("dsrun data info needs exactly one dataset file");
  const std::string& path = a.inputs[0];
  const ds::Dataset d = ds::read_dataset(path);
  const ds::DatasetInfo& i = d.info;
  const std::size_t na = d.attempts.size();
  const std::size_t nv = d.verified_count();
  std::map<int, int> status;
  std::vector<double> obj;
  std::vector<int> per_cond_ok(d.conditions.size(), 0), per_cond_n(d.conditions.size(), 0);
  std::unordered_set<std::uint64_t> jobs;
  for (const auto& at : d.attempts) {
    ++status[at.status];
    jobs.insert(at.job);
    ++per_cond_n[static_cast<std::size_t>(at.condition)];
    if (at.verified) {
      obj.push_back(at.objective);
      ++per_cond_ok[static_cast<std::size_t>(at.condition)];
    }
  }
  const double threshold = task_threshold(a, i.task, false);
  const auto under =
      std::count_if(obj.begin(), obj.end(), [&](double v) { return v <= threshold; });
  std::vector<double> ratios;
  int empty_conditions = 0;
  for (std::size_t c = 0; c < d.conditions.size(); ++c) {
    if (per_cond_n[c] == 0) continue;
    ratios.push_back(static_cast<double>(per_cond_ok[c]) / per_cond_n[c]);
    empty_conditions += per_cond_ok[c] == 0 ? 1 : 0;
  }
  const ds::Stats os = ds::describe(obj), rs = ds::describe(ratios);
  // Solver time and, for a mixture generator, what each component proposed.
  std::vector<std::string> proposers{i.generator};
  if (is_mixture_spec(i.generator)) {
    proposers.clear();
    for (const auto& [name, w] : parse_mixture_spec(i.generator)) proposers.push_back(name);
  }
  std::vector<std::size_t> by_n(proposers.size()), by_ok(proposers.size());
  std::vector<double> by_time(proposers.size());
  double solver_s = 0;
  for (const auto& at : d.attempts) {
    const double t = std::isfinite(at.time_s) ? at.time_s : 0.0;
    solver_s += t;
    const auto p = static_cast<std::size_t>(at.proposer);
    if (p >= proposers.size()) continue;
    ++by_n[p], by_ok[p] += at.verified ? 1 : 0, by_time[p] += t;
  }
  json by_proposer = json::array();
  for (std::size_t p = 0; p < proposers.size(); ++p)
    by_proposer.push_back({{"generator", proposers[p]},
                           {"attempts", by_n[p]},
                           {"verified", by_ok[p]},
                           {"solver_time_s", by_time[p]}});

  json st = json::object();
  for (const auto& [k, v] : status) st[status_name(k)] = v;
  json j = {{"file", path},
            {"task", i.task},
            {"kind", i.kind},
            {"num_variables", i.num_variables},
            {"num_conditions", i.num_conditions},
            {"conditions", d.conditions.size()},
            {"attempts", na},
            {"distinct_jobs", jobs.size()},
            {"verified", nv},
            {"success_ratio", na ? static_cast<double>(nv) / static_cast<double>(na) : 0.0},
            {"status_counts", st},
            {"objective_verified", stats_json(os)},
            {"objective_threshold", std::isfinite(threshold) ? json(threshold) : json(nullptr)},
            {"verified_under_threshold", std::isfinite(threshold) ? json(under) : json(nullptr)},
            {"success_ratio_per_condition", stats_json(rs)},
            {"conditions_without_success", empty_conditions},
            {"seed", i.seed},
            {"guesses_per_condition", i.guesses_per_condition},
            {"solver", i.solver},
            {"solver_options", json::parse(i.solver_options, nullptr, false)},
            {"generator", i.generator},
            {"shard", std::to_string(i.shard_index) + "/" + std::to_string(i.shard_count)},
            {"git_revision", i.git_revision},
            {"created_utc", i.created_utc},
            {"command", i.command},
            {"filter", i.filter},
            {"collection_key", i.collection_key},
            {"solver_time_s", solver_s},
            {"verified_per_solver_core_hour",
             solver_s > 0 ? json(static_cast<double>(nv) / (solver_s / 3600.0)) : json(nullptr)},
            {"by_proposer", by_proposer}};
  if (!a.json_file.empty()) ds::write_text_atomic(a.json_file, j.dump(2) + "\n");
  if (a.quiet) return 0;

  std::printf("dataset %s\n", path.c_str());
  std::printf("  task %s (n = %d, k = %d), kind %s%s%s\n", i.task.c_str(), i.num_variables,
              i.num_conditions, i.kind.c_str(),
              i.filter.empty() ? "" : ", filter: ", i.filter.c_str());
  const std::string per = i.guesses_per_condition > 0
                              ? " (" + std::to_string(i.guesses_per_condition) + " guesses each)"
                              : std::string();
  std::printf("  %zu attempts over %zu conditions%s, %zu verified (%.1f%%)\n", na,
              d.conditions.size(), per.c_str(), nv,
              na ? 100.0 * static_cast<double>(nv) / static_cast<double>(na) : 0.0);
  std::string sts;
  for (const auto& [k, v] : status)
    sts += (sts.empty() ? "" : ", ") + status_name(k) + " " + std::to_string(v);
  std::printf("  status: %s\n", sts.c_str());
  std::printf("  solver %s %s, generator %s, seed %llu, shard %d/%d, cut-off %g s\n",
              i.solver.c_str(), i.solver_options.c_str(), i.generator.c_str(),
              static_cast<unsigned long long>(i.seed), i.shard_index, i.shard_count,
              i.time_limit_s);
  std::printf("  git %s, created %s\n  command: %s\n", i.git_revision.c_str(),
              i.created_utc.c_str(), i.command.c_str());
  std::printf("  solver time %.1f core-s: %.0f verified per solver core-hour\n", solver_s,
              solver_s > 0 ? static_cast<double>(nv) / (solver_s / 3600.0) : 0.0);
  if (proposers.size() > 1)
    for (std::size_t p = 0; p < proposers.size(); ++p)
      std::printf(
          "  proposed by %s: %zu attempts, %zu verified (%.1f%%), %.3f s per solve\n",
          proposers[p].c_str(), by_n[p], by_ok[p],
          by_n[p] ? 100.0 * static_cast<double>(by_ok[p]) / static_cast<double>(by_n[p]) : 0.0,
          by_n[p] ? by_time[p] / static_cast<double>(by_n[p]) : 0.0);
  if (!obj.empty()) {
    std::printf("  objective J of verified attempts: min %.6g  q25 %.6g  median %.6g  max %.6g\n",
                os.min, os.q25, os.median, os.max);
    if (std::isfinite(threshold))
      std::printf("  J <= %g (task's training threshold): %ld of %zu\n", threshold,
                  static_cast<long>(under), obj.size());
    const int bins = std::max(1, a.bins);
    const double lo = os.min, hi = os.max > os.min ? os.max : os.min + 1.0;
    std::vector<int> h(static_cast<std::size_t>(bins), 0);
    for (double v : obj) {
      const int b = std::min(bins - 1, static_cast<int>((v - lo) / (hi - lo) * bins));
      ++h[static_cast<std::size_t>(std::max(0, b))];
    }
    const int peak = *std::max_element(h.begin(), h.end());
    std::printf("  histogram of J (verified):\n");
    for (int b = 0; b < bins; ++b) {
      const double b0 = lo + (hi - lo) * b / bins, b1 = lo + (hi - lo) * (b + 1) / bins;
      const int w = peak ? static_cast<int>(std::lround(40.0 * h[b] / peak)) : 0;
      std::printf("    [%10.4g, %10.4g) %-40s %d\n", b0, b1, std::string(w, '#').c_str(), h[b]);
    }
  }
  if (!ratios.empty()) {
    std::printf(
        "  success ratio per condition: min %.2f  q25 %.2f  median %.2f  max %.2f; %d of %zu "
        "conditions without a verified optimum\n",
        rs.min, rs.q25, rs.median, rs.max, empty_conditions, ratios.size());
    if (d.conditions.size() <= 24) {
      std::printf("    %4s %9s %9s  y\n", "cond", "attempts", "verified");
      for (std::size_t c = 0; c < d.conditions.size(); ++c) {
        std::string y;
        for (int q = 0; q < d.conditions[c].size() && q < 4; ++q)
          y += (q ? ", " : "") + std::to_string(d.conditions[c][q]);
        if (d.conditions[c].size() > 4) y += ", ...";
        std::printf("    %4zu %9d %9d  %s\n", c, per_cond_n[c], per_cond_ok[c], y.c_str());
      }
    }
  }
  return 0;
}

int cmd_data_seal(const DataArgs& a) {
  if (a.inputs.empty()) throw ds::InvalidInput("dsrun data seal needs dataset or model files");
  for (const std::string& path : a.inputs) {
    std::string kind;
    if (ds::has_seal_header(path, &kind)) {
      // Sealed already: verified (a damaged sealed file is refused, never resealed).
      if (kind.empty()) kind = "dataset";
      const std::string what = (kind == "model" ? "model file " : "dataset ") + path;
      ds::check_seal(path, what, kind, 1);
      if (!a.quiet) std::printf("%s: already sealed\n", path.c_str());
      continue;
    }
    // Unsealed: a trusted file from before seals (or from another writer). Rewritten sealed.
    try {
      const ds::Dataset d = ds::read_dataset_unsealed(path);
      ds::write_dataset(path, d, {.float32 = a.float32});
      if (!a.quiet)
        std::printf("%s: dataset sealed (%zu attempts)\n", path.c_str(), d.attempts.size());
      continue;
    } catch (const ds::InvalidInput& e) {
      if (std::string(e.what()).find("not a diffusolve dataset") == std::string::npos) throw;
    }
    const ds::ModelFile m = ds::read_model_file_unsealed(path);
    ds::write_model_file(path, m);
    if (!a.quiet) std::printf("%s: model sealed (%zu arrays)\n", path.c_str(), m.arrays.size());
  }
  return 0;
}

int cmd_data_merge(const DataArgs& a, const std::string& command_line) {
  if (a.out.empty()) throw ds::InvalidInput("dsrun data merge needs --out FILE");
  ds::Dataset out = ds::merge_datasets(a.inputs, a.concat);
  out.info.created_utc = ds::utc_timestamp();
  out.info.command = command_line;
  out.info.git_revision = ds::git_revision();
  ds::write_dataset(a.out, out, {.float32 = a.float32});
  if (!a.quiet)
    std::printf("merged %zu files into %s: %zu attempts, %zu verified\n", a.inputs.size(),
                a.out.c_str(), out.attempts.size(), out.verified_count());
  return 0;
}

int cmd_data_filter(const DataArgs& a, const std::string& command_line) {
  if (a.inputs.size() != 1) throw ds::InvalidInput("dsrun data filter needs one input dataset");
  if (a.out.empty()) throw ds::InvalidInput("dsrun data filter needs --out FILE");
  if (!(a.dedupe_tol >= 0)) throw ds::InvalidInput("--dedupe-tol: expected a number >= 0");
  const std::string& in = a.inputs[0];
  ds::Dataset d = ds::read_dataset(in);
  ds::FilterOptions f;
  f.max_objective = a.has_max_objective ? a.max_objective : task_threshold(a, d.info.task, true);
  f.all_attempts = a.all_attempts;
  f.dedupe = !a.no_dedupe;
  f.dedupe_tol = a.dedupe_tol;
  ds::FilterCounts n;
  ds::Dataset out = ds::filter_dataset(std::move(d), f, &n);
  out.info.source_sha256 = ds::sha256_file(in);
  out.info.created_utc = ds::utc_timestamp();
  out.info.command = command_line;
  out.info.git_revision = ds::git_revision();
  ds::write_dataset(a.out, out, {.float32 = a.float32});
  if (!a.quiet)
    std::printf(
        "%s: %zu attempts -> %zu %s -> %zu with J <= %g -> %zu after removing %zu duplicates; "
        "wrote %s%s\n",
        in.c_str(), n.in, n.verified, a.all_attempts ? "kept" : "verified", n.below_threshold,
        f.max_objective, out.attempts.size(), n.duplicates, a.out.c_str(),
        a.float32 ? " (float32)" : "");
  return 0;
}

/// dsrun data compare BASE.h5 OTHER.h5 (ds::compare_collections): where OTHER lost a mode.
int cmd_data_compare(const DataArgs& a) {
  if (a.inputs.size() != 2)
    throw ds::InvalidInput("dsrun data compare needs two dataset files: BASE OTHER");
  const ds::Dataset base = ds::read_dataset(a.inputs[0]);
  const ds::Dataset other = ds::read_dataset(a.inputs[1], base.info.task);
  const json j = ds::compare_collections(base, other, a.dedupe_tol, a.inputs[0], a.inputs[1]);
  if (!a.json_file.empty()) ds::write_text_atomic(a.json_file, j.dump(2) + "\n");
  if (a.quiet) return 0;
  for (const char* k : {"base", "other"}) {
    const json& s = j[k];
    std::printf(
        "%-5s %s (%s): %zu attempts, %zu verified, %.0f per solver core-hour, %.2f "
        "distinct optima and Vendi %.3f per condition\n",
        k, s["file"].get<std::string>().c_str(), s["generator"].get<std::string>().c_str(),
        s["attempts"].get<std::size_t>(), s["verified"].get<std::size_t>(),
        s["verified_per_solver_core_hour"].is_null()
            ? 0.0
            : s["verified_per_solver_core_hour"].get<double>(),
        s["distinct_optima_per_condition"].get<double>(),
        s["vendi_solutions_per_condition"].get<double>());
  }
  std::printf(
      "over %d common conditions, other vs base: best J worse in %d (no optimum at all "
      "in %d), better in %d; fewer distinct optima in %d, more in %d\n",
      j["conditions_compared"].get<int>(), j["other_best_j_worse"].get<int>(),
      j["other_no_optimum_where_base_has_one"].get<int>(), j["other_best_j_better"].get<int>(),
      j["other_fewer_distinct"].get<int>(), j["other_more_distinct"].get<int>());
  return 0;
}

}  // namespace dsrun

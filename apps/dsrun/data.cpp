// dsrun data info | merge | filter — inspect and transform HDF5 solution datasets.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>

#include "commands.hpp"
#include "diffusolve/dataset.hpp"
#include "diffusolve/experiment/datasets.hpp"
#include "diffusolve/experiment/records.hpp"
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

namespace {

void print_overview(const ds::Dataset& d, const ds::DatasetDescription& r,
                    const std::string& path) {
  const ds::DatasetInfo& i = d.info;
  std::printf("dataset %s\n", path.c_str());
  std::printf("  task %s (n = %d, k = %d), kind %s%s%s\n", i.task.c_str(), i.num_variables,
              i.num_conditions, i.kind.c_str(),
              i.filter.empty() ? "" : ", filter: ", i.filter.c_str());
  const std::string per = i.guesses_per_condition > 0
                              ? " (" + std::to_string(i.guesses_per_condition) + " guesses each)"
                              : std::string();
  std::printf("  %zu attempts over %zu conditions%s, %zu verified (%.1f%%)\n", r.attempts,
              d.conditions.size(), per.c_str(), r.verified,
              r.attempts ? 100.0 * static_cast<double>(r.verified) / r.attempts : 0.0);
  std::string sts;
  for (const auto& [k, v] : r.status)
    sts += (sts.empty() ? "" : ", ") + status_name(k) + " " + std::to_string(v);
  std::printf("  status: %s\n", sts.c_str());
  std::printf("  solver %s %s, generator %s, seed %llu, shard %d/%d, cut-off %g s\n",
              i.solver.c_str(), i.solver_options.c_str(), i.generator.c_str(),
              static_cast<unsigned long long>(i.seed), i.shard_index, i.shard_count,
              i.time_limit_s);
  std::printf("  git %s, created %s\n  command: %s\n", i.git_revision.c_str(),
              i.created_utc.c_str(), i.command.c_str());
  const double rate = r.verified_per_solver_core_hour();
  std::printf("  solver time %.1f core-s: %.0f verified per solver core-hour\n", r.solver_time_s,
              std::isfinite(rate) ? rate : 0.0);
  if (r.proposers.size() > 1)
    for (std::size_t p = 0; p < r.proposers.size(); ++p) {
      const auto n = static_cast<double>(r.proposer_attempts[p]);
      std::printf("  proposed by %s: %zu attempts, %zu verified (%.1f%%), %.3f s per solve\n",
                  r.proposers[p].c_str(), r.proposer_attempts[p], r.proposer_verified[p],
                  n > 0 ? 100.0 * static_cast<double>(r.proposer_verified[p]) / n : 0.0,
                  n > 0 ? r.proposer_time_s[p] / n : 0.0);
    }
}

void print_objectives(const ds::DatasetDescription& r, int bins) {
  const std::vector<double>& obj = r.verified_objectives;
  if (obj.empty()) return;
  const ds::Stats os = ds::describe(obj);
  std::printf("  objective J of verified attempts: min %.6g  q25 %.6g  median %.6g  max %.6g\n",
              os.min, os.q25, os.median, os.max);
  if (std::isfinite(r.objective_threshold))
    std::printf("  J <= %g (task's training threshold): %zu of %zu\n", r.objective_threshold,
                r.under_threshold, obj.size());
  bins = std::max(1, bins);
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

void print_conditions(const ds::Dataset& d, const ds::DatasetDescription& r) {
  if (r.success_ratios.empty()) return;
  const ds::Stats rs = ds::describe(r.success_ratios);
  std::printf(
      "  success ratio per condition: min %.2f  q25 %.2f  median %.2f  max %.2f; %d of %zu "
      "conditions without a verified optimum\n",
      rs.min, rs.q25, rs.median, rs.max, r.conditions_without_success, r.success_ratios.size());
  if (d.conditions.size() > 24) return;
  std::printf("    %4s %9s %9s  y\n", "cond", "attempts", "verified");
  for (std::size_t c = 0; c < d.conditions.size(); ++c) {
    std::string y;
    for (int q = 0; q < d.conditions[c].size() && q < 4; ++q)
      y += (q ? ", " : "") + std::to_string(d.conditions[c][q]);
    if (d.conditions[c].size() > 4) y += ", ...";
    std::printf("    %4zu %9d %9d  %s\n", c, r.attempts_per_condition[c],
                r.verified_per_condition[c], y.c_str());
  }
}

}  // namespace

int cmd_data_info(const DataArgs& a) {
  if (a.inputs.size() != 1)
    throw ds::InvalidInput("dsrun data info needs exactly one dataset file");
  const std::string& path = a.inputs[0];
  const ds::Dataset d = ds::read_dataset(path);
  const ds::DatasetDescription r = ds::describe_dataset(d, task_threshold(a, d.info.task, false));
  if (!a.json_file.empty())
    ds::write_text_atomic(a.json_file, ds::dataset_info_json(d, r, path).dump(2) + "\n");
  if (a.quiet) return 0;
  print_overview(d, r, path);
  print_objectives(r, a.bins);
  print_conditions(d, r);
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

/// dsrun data export DATASET --out FILE: every attempt as a record (the record schema).
int cmd_data_export(const DataArgs& a) {
  if (a.inputs.size() != 1) throw ds::InvalidInput("dsrun data export needs one dataset file");
  if (a.out.empty()) throw ds::InvalidInput("dsrun data export needs --out FILE (records)");
  const ds::Dataset d = ds::read_dataset(a.inputs[0]);
  ds::RecordWriter out(a.out, ds::record_format_from_string(a.records_format, "--records-format"));
  for (const ds::Attempt& at : d.attempts)
    out.write(ds::record_from_attempt(at, d.conditions.at(static_cast<std::size_t>(at.condition)),
                                      d.info.feas_tol));
  out.close();
  if (!a.quiet)
    std::printf("%s: %zu attempts (%zu verified) -> %s\n", a.inputs[0].c_str(), d.attempts.size(),
                d.verified_count(), a.out.c_str());
  return 0;
}

}  // namespace dsrun

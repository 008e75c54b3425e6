#include "diffusolve/experiment/datasets.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <set>

#include "diffusolve/experiment/mixture.hpp"
#include "diffusolve/experiment/records.hpp"

using nlohmann::json;

namespace ds {

Dataset merge_datasets(const std::vector<std::string>& inputs, bool concat) {
  if (inputs.empty()) throw InvalidInput("dsrun data merge needs input dataset files");
  Dataset out;
  std::set<std::uint64_t> seen;
  std::string sources;
  bool same = true;
  for (std::size_t f = 0; f < inputs.size(); ++f) {
    Dataset d = read_dataset(inputs[f]);
    if (f == 0) {
      out.info = d.info;
      out.conditions = d.conditions;
    } else {
      check_dataset_dims(d.info, out.info.task, out.info.num_variables, out.info.num_conditions,
                         inputs[f]);
      same = same && d.info.collection_key == out.info.collection_key &&
             !out.info.collection_key.empty();
      if (!same && !concat)
        throw InvalidInput(inputs[f] + " holds a different collection than " + inputs[0] +
                           " (other seed, conditions, solver or options); pass --concat to "
                           "concatenate different collections");
    }
    sources += (sources.empty() ? "" : " ") + inputs[f];
    if (concat) {
      const auto offset = static_cast<std::int32_t>(f == 0 ? 0 : out.conditions.size());
      if (f > 0)
        out.conditions.insert(out.conditions.end(), d.conditions.begin(), d.conditions.end());
      for (auto& at : d.attempts) {
        at.condition += offset;
        at.job = out.attempts.size();
        out.attempts.push_back(std::move(at));
      }
    } else {
      for (auto& at : d.attempts)
        if (seen.insert(at.job).second) out.attempts.push_back(std::move(at));
    }
  }
  if (concat) {
    out.info.guesses_per_condition = 0;  // job numbers are positions, not c * M + g
    out.info.collection_key.clear();
    out.info.filter = "concatenated: " + sources;
  } else {
    std::sort(out.attempts.begin(), out.attempts.end(),
              [](const Attempt& x, const Attempt& y) { return x.job < y.job; });
  }
  out.info.shard_index = 0;
  out.info.shard_count = 1;
  return out;
}

std::size_t dedupe_optima(std::vector<Attempt>& kept, const SolutionMetric& same) {
  std::size_t n_dupes = 0;
  std::stable_sort(kept.begin(), kept.end(), [](const Attempt& x, const Attempt& y) {
    return x.condition != y.condition ? x.condition < y.condition : x.objective < y.objective;
  });
  std::vector<Attempt> unique;
  std::size_t cond_start = 0;
  for (auto& at : kept) {
    if (unique.empty() || unique.back().condition != at.condition) cond_start = unique.size();
    bool dup = false;
    for (std::size_t q = cond_start; q < unique.size() && !dup; ++q) dup = same(at.x, unique[q].x);
    if (dup)
      ++n_dupes;
    else
      unique.push_back(std::move(at));
  }
  kept = std::move(unique);
  std::sort(kept.begin(), kept.end(),
            [](const Attempt& x, const Attempt& y) { return x.job < y.job; });
  return n_dupes;
}

Dataset filter_dataset(Dataset d, const FilterOptions& o, FilterCounts* counts) {
  if (!(o.dedupe_tol >= 0)) throw InvalidInput("--dedupe-tol: expected a number >= 0");
  if (std::isnan(o.max_objective)) throw InvalidInput("--max-objective: expected a number");
  FilterCounts c;
  c.in = d.attempts.size();
  std::vector<Attempt> kept;
  for (auto& at : d.attempts) {
    if (!o.all_attempts && !at.verified) continue;
    ++c.verified;
    if (!(at.objective <= o.max_objective)) continue;
    ++c.below_threshold;
    kept.push_back(std::move(at));
  }
  if (o.dedupe)
    c.duplicates = dedupe_optima(kept, solution_metric(d.info.lower, d.info.upper, o.dedupe_tol));
  char desc[256];
  std::snprintf(
      desc, sizeof desc, "%s, J <= %.10g, %s", o.all_attempts ? "all attempts" : "verified only",
      o.max_objective,
      o.dedupe ? ("de-duplicated (normalised tol " + std::to_string(o.dedupe_tol) + ")").c_str()
               : "no de-duplication");
  Dataset out;
  out.info = std::move(d.info);
  out.info.kind = "training";
  out.info.filter = desc;
  out.conditions = std::move(d.conditions);
  out.attempts = std::move(kept);
  if (counts) *counts = c;
  return out;
}

namespace {
struct PerCondition {
  int distinct = 0;
  double best = std::numeric_limits<double>::quiet_NaN(), vendi = 0;
};
struct Side {
  std::map<std::vector<double>, PerCondition> by_y;
  std::size_t attempts = 0, verified = 0;
  double solver_s = 0;
};
Side side_of(const Dataset& d, const SolutionMetric& same, const VendiKernel& kernel) {
  Side side;
  side.attempts = d.attempts.size();
  std::vector<Attempt> ok;
  for (const auto& at : d.attempts) {
    side.solver_s += std::isfinite(at.time_s) ? at.time_s : 0.0;
    if (at.verified) ok.push_back(at);
  }
  side.verified = ok.size();
  dedupe_optima(ok, same);
  std::map<int, std::vector<const Attempt*>> per;
  for (const auto& at : ok) per[at.condition].push_back(&at);
  for (std::size_t c = 0; c < d.conditions.size(); ++c) {
    const Vec& y = d.conditions[c];
    PerCondition& pc = side.by_y[std::vector<double>(y.data(), y.data() + y.size())];
    const auto it = per.find(static_cast<int>(c));
    if (it == per.end()) continue;
    Mat xs(static_cast<Eigen::Index>(it->second.size()), d.info.num_variables);
    for (std::size_t r = 0; r < it->second.size(); ++r) {
      xs.row(static_cast<Eigen::Index>(r)) = it->second[r]->x.transpose();
      const double j = it->second[r]->objective;
      if (!(pc.best <= j)) pc.best = j;
    }
    pc.distinct = static_cast<int>(it->second.size());
    pc.vendi = vendi_score(xs, kernel);
  }
  return side;
}
}  // namespace

json compare_collections(const Dataset& base, const Dataset& other, double dedupe_tol,
                         const std::string& base_name, const std::string& other_name) {
  if (!(dedupe_tol >= 0)) throw InvalidInput("--dedupe-tol: expected a number >= 0");
  if (other.info.num_variables != base.info.num_variables)
    throw InvalidInput("dsrun data compare: " + other_name +
                       " has n = " + std::to_string(other.info.num_variables) + ", " + base_name +
                       " has " + std::to_string(base.info.num_variables));
  const SolutionMetric same = solution_metric(base.info.lower, base.info.upper, dedupe_tol);
  const VendiKernel kernel = vendi_kernel(base.info.lower, base.info.upper);
  const Side sb = side_of(base, same, kernel), so = side_of(other, same, kernel);
  int common = 0, worse_j = 0, better_j = 0, fewer = 0, more = 0, lost_all = 0;
  double sum_d[2] = {0, 0}, sum_v[2] = {0, 0};
  for (const auto& [y, pb] : sb.by_y) {
    const auto it = so.by_y.find(y);
    if (it == so.by_y.end()) continue;
    const PerCondition& po = it->second;
    ++common;
    sum_d[0] += pb.distinct, sum_d[1] += po.distinct, sum_v[0] += pb.vendi, sum_v[1] += po.vendi;
    fewer += po.distinct < pb.distinct;
    more += po.distinct > pb.distinct;
    if (std::isnan(pb.best)) continue;
    if (std::isnan(po.best)) {
      ++lost_all, ++worse_j;
      continue;
    }
    const double tol = 1e-6 * (1.0 + std::abs(pb.best));
    worse_j += po.best > pb.best + tol, better_j += po.best < pb.best - tol;
  }
  if (common == 0)
    throw InvalidInput("dsrun data compare: " + base_name + " and " + other_name +
                       " have no condition in common");
  const auto side_json = [&](const Side& s, const Dataset& d, const std::string& name, int k) {
    return json{{"file", name},
                {"generator", d.info.generator},
                {"attempts", s.attempts},
                {"verified", s.verified},
                {"solver_time_s", s.solver_s},
                {"verified_per_solver_core_hour",
                 s.solver_s > 0 ? json(static_cast<double>(s.verified) / (s.solver_s / 3600.0))
                                : json(nullptr)},
                {"distinct_optima_per_condition", sum_d[k] / common},
                {"vendi_solutions_per_condition", sum_v[k] / common}};
  };
  return {{"base", side_json(sb, base, base_name, 0)},
          {"other", side_json(so, other, other_name, 1)},
          {"conditions_compared", common},
          {"dedupe_tol", dedupe_tol},
          {"other_best_j_worse", worse_j},
          {"other_best_j_better", better_j},
          {"other_no_optimum_where_base_has_one", lost_all},
          {"other_fewer_distinct", fewer},
          {"other_more_distinct", more}};
}

DatasetDescription describe_dataset(const Dataset& d, double threshold) {
  DatasetDescription r;
  r.attempts = d.attempts.size();
  r.verified = d.verified_count();
  r.objective_threshold = threshold;
  r.attempts_per_condition.assign(d.conditions.size(), 0);
  r.verified_per_condition.assign(d.conditions.size(), 0);
  r.proposers = {d.info.generator};
  if (is_mixture_spec(d.info.generator)) {
    r.proposers.clear();
    for (const auto& [name, w] : parse_mixture_spec(d.info.generator)) r.proposers.push_back(name);
  }
  r.proposer_attempts.assign(r.proposers.size(), 0);
  r.proposer_verified.assign(r.proposers.size(), 0);
  r.proposer_time_s.assign(r.proposers.size(), 0.0);
  std::set<std::uint64_t> jobs;
  for (const auto& at : d.attempts) {
    ++r.status[at.status];
    jobs.insert(at.job);
    const auto c = static_cast<std::size_t>(at.condition);
    ++r.attempts_per_condition[c];
    if (at.verified) {
      r.verified_objectives.push_back(at.objective);
      ++r.verified_per_condition[c];
      r.under_threshold += at.objective <= threshold ? 1 : 0;
    }
    const double t = std::isfinite(at.time_s) ? at.time_s : 0.0;
    r.solver_time_s += t;
    const auto p = static_cast<std::size_t>(at.proposer);
    if (p >= r.proposers.size()) continue;
    ++r.proposer_attempts[p], r.proposer_verified[p] += at.verified ? 1 : 0;
    r.proposer_time_s[p] += t;
  }
  r.distinct_jobs = jobs.size();
  for (std::size_t c = 0; c < d.conditions.size(); ++c) {
    if (r.attempts_per_condition[c] == 0) continue;
    r.success_ratios.push_back(static_cast<double>(r.verified_per_condition[c]) /
                               r.attempts_per_condition[c]);
    r.conditions_without_success += r.verified_per_condition[c] == 0 ? 1 : 0;
  }
  return r;
}

double DatasetDescription::verified_per_solver_core_hour() const {
  return solver_time_s > 0 ? static_cast<double>(verified) / (solver_time_s / 3600.0)
                           : std::numeric_limits<double>::quiet_NaN();
}

nlohmann::json dataset_info_json(const Dataset& d, const DatasetDescription& r,
                                 const std::string& path) {
  using nlohmann::json;
  const DatasetInfo& i = d.info;
  json by_proposer = json::array();
  for (std::size_t p = 0; p < r.proposers.size(); ++p)
    by_proposer.push_back({{"generator", r.proposers[p]},
                           {"attempts", r.proposer_attempts[p]},
                           {"verified", r.proposer_verified[p]},
                           {"solver_time_s", r.proposer_time_s[p]}});
  json st = json::object();
  for (const auto& [k, v] : r.status) st[std::string(to_string(static_cast<SolveStatus>(k)))] = v;
  const bool known = std::isfinite(r.objective_threshold);
  const double rate = r.verified_per_solver_core_hour();
  return {{"file", path},
          {"task", i.task},
          {"kind", i.kind},
          {"num_variables", i.num_variables},
          {"num_conditions", i.num_conditions},
          {"conditions", d.conditions.size()},
          {"attempts", r.attempts},
          {"distinct_jobs", r.distinct_jobs},
          {"verified", r.verified},
          {"success_ratio", r.attempts ? static_cast<double>(r.verified) / r.attempts : 0.0},
          {"status_counts", st},
          {"objective_verified", stats_json(describe(r.verified_objectives))},
          {"objective_threshold", known ? json(r.objective_threshold) : json(nullptr)},
          {"verified_under_threshold", known ? json(r.under_threshold) : json(nullptr)},
          {"success_ratio_per_condition", stats_json(describe(r.success_ratios))},
          {"conditions_without_success", r.conditions_without_success},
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
          {"solver_time_s", r.solver_time_s},
          {"verified_per_solver_core_hour", std::isfinite(rate) ? json(rate) : json(nullptr)},
          {"by_proposer", by_proposer}};
}

}  // namespace ds

#include "diffusolve/experiment/statistics.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

namespace ds {

namespace {
const double kNaN = std::numeric_limits<double>::quiet_NaN();
}

double t95(int df) {
  static const double t[] = {0,     12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365,
                             2.306, 2.262,  2.228, 2.201, 2.179, 2.160, 2.145, 2.131,
                             2.120, 2.110,  2.101, 2.093, 2.086, 2.080, 2.074, 2.069,
                             2.064, 2.060,  2.056, 2.052, 2.048, 2.045, 2.042};
  if (df < 1) return kNaN;
  return df <= 30 ? t[df] : 1.96;
}

MeanCi mean_ci(const std::vector<double>& values) {
  std::vector<double> f;
  for (double x : values)
    if (std::isfinite(x)) f.push_back(x);
  MeanCi c;
  c.mean = c.half = kNaN;
  c.n = static_cast<int>(f.size());
  if (f.empty()) return c;
  double m = 0;
  for (double x : f) m += x;
  m /= static_cast<double>(f.size());
  c.mean = m;
  if (f.size() < 2) return c;
  double ss = 0;
  for (double x : f) ss += (x - m) * (x - m);
  const double sd = std::sqrt(ss / static_cast<double>(f.size() - 1));
  c.half = t95(c.n - 1) * sd / std::sqrt(static_cast<double>(f.size()));
  return c;
}

std::vector<double> matched_ratios(const std::vector<std::uint64_t>& base_seeds,
                                   const std::vector<double>& base,
                                   const std::vector<std::uint64_t>& other_seeds,
                                   const std::vector<double>& other) {
  if (base_seeds.size() != base.size() || other_seeds.size() != other.size())
    throw InvalidInput("matched_ratios: " + std::to_string(base_seeds.size()) + " seeds for " +
                       std::to_string(base.size()) + " baseline values, " +
                       std::to_string(other_seeds.size()) + " for " + std::to_string(other.size()));
  std::vector<double> ratios;
  for (std::size_t k = 0; k < other_seeds.size(); ++k)
    for (std::size_t j = 0; j < base_seeds.size(); ++j)
      if (base_seeds[j] == other_seeds[k]) ratios.push_back(base[j] / other[k]);
  return ratios;
}

double time_to_solution(const ExperimentRecord& r) {
  return r.sample_time_s + r.job.result.wall_time_s;
}

std::pair<double, double> time_range(const std::vector<const ExperimentRecord*>& records) {
  double lo = std::numeric_limits<double>::infinity(), hi = 0;
  for (const auto* r : records) {
    const double v = time_to_solution(*r);
    if (v > 0 && std::isfinite(v)) lo = std::min(lo, v), hi = std::max(hi, v);
  }
  return {lo, hi};
}

CutoffCurve cutoff_curve(const std::vector<const ExperimentRecord*>& records, int workers,
                         double t_min, double t_max, int points) {
  if (!(t_min > 0) || !(t_max >= t_min) || !std::isfinite(t_max) || points < 1 || workers < 1)
    throw InvalidInput(
        "cutoff_curve: expected 0 < t_min <= t_max (finite), points >= 1 and "
        "workers >= 1");
  CutoffCurve c;
  c.best_cutoff_s = kNaN;
  for (int k = 0; k <= points; ++k) {
    const double T = std::exp(std::log(t_min) + (std::log(t_max) - std::log(t_min)) * k / points);
    double cost = 0;
    int found = 0;
    for (const auto* r : records) {
      const double v = time_to_solution(*r);
      if (!std::isfinite(v)) continue;
      cost += std::min(v, T);
      if (r->success && v <= T) ++found;
    }
    const double rate = cost > 0 ? workers * found / cost : 0.0;
    c.cutoff_s.push_back(T);
    c.solutions_per_s.push_back(rate);
    if (rate > c.best_solutions_per_s) c.best_solutions_per_s = rate, c.best_cutoff_s = T;
    if (k == points) c.full_solutions_per_s = rate;
  }
  return c;
}

std::vector<const ExperimentRecord*> diverse_solutions(
    std::vector<const ExperimentRecord*> solutions, const SolutionMetric& same, int k) {
  std::stable_sort(solutions.begin(), solutions.end(), [](const auto* a, const auto* b) {
    return a->job.final.objective < b->job.final.objective;
  });
  std::vector<const ExperimentRecord*> out;
  if (solutions.empty() || k < 1) return out;
  out.push_back(solutions.front());
  while (static_cast<int>(out.size()) < k) {
    const ExperimentRecord* best = nullptr;
    double best_d = -1;
    for (const auto* s : solutions) {
      double dmin = std::numeric_limits<double>::infinity();
      bool duplicate = false;
      for (const auto* o : out) {
        if (same(s->job.result.x, o->job.result.x)) duplicate = true;
        dmin = std::min(dmin, same.distance(s->job.result.x, o->job.result.x));
      }
      if (!duplicate && dmin > best_d) best_d = dmin, best = s;
    }
    if (best == nullptr) break;
    out.push_back(best);
  }
  return out;
}

}  // namespace ds

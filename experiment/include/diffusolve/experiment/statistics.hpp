// diffusolve/experiment/statistics.hpp — the statistics of a benchmark report: confidence
// intervals over seeds, speedups of matched seeds, the cut-off-time curve and the choice of
// diverse solutions. `dsrun bench` builds report.json from these; they take plain numbers and
// records, so any program can compute the same figures from its own runs.
//
// Example:
//   ds::MeanCi q = ds::mean_ci({0.21, 0.25, 0.19});        // mean 0.2167, half-width 0.0758
//   std::vector<double> s = ds::matched_ratios({1, 2, 3}, {0.9, 1.0, 1.1},   // uniform q25
//                                              {1, 2, 3}, {0.3, 0.5, 0.4});  // method q25
//   ds::MeanCi speedup = ds::mean_ci(s);                   // per-seed q25 ratios, 95% CI
//   ds::CutoffCurve c = ds::cutoff_curve(records, 2, 48);  // 2 workers, 49 cut-offs
#pragma once

#include <cstdint>
#include <vector>

#include "diffusolve/experiment.hpp"
#include "diffusolve/metrics.hpp"

namespace ds {

/// Two-sided 95% Student-t quantile for `df` degrees of freedom (table to 30, 1.96 above; NaN
/// for df < 1).
double t95(int df);

/// A mean and its 95% confidence half-width over independent values (one per seed).
struct MeanCi {
  double mean = 0.0;  ///< NaN without a finite value
  double half = 0.0;  ///< t95(n - 1) * sample std / sqrt(n); NaN with fewer than 2 values
  int n = 0;          ///< finite values used (NaN and infinities are left out)
};
MeanCi mean_ci(const std::vector<double>& values);

/// Ratios base[j] / other[k] for every pair of equal seeds (base_seeds[j] == other_seeds[k]),
/// in the order of `other`: seed k of a method against seed k of the baseline, which ran the
/// same conditions. For speedups pass the baseline's q25 as `base`. Sizes must match per pair
/// (throws InvalidInput otherwise).
std::vector<double> matched_ratios(const std::vector<std::uint64_t>& base_seeds,
                                   const std::vector<double>& base,
                                   const std::vector<std::uint64_t>& other_seeds,
                                   const std::vector<double>& other);

/// Time to solution of a record: the generator's time per guess plus the solve's wall time (s).
double time_to_solution(const ExperimentRecord& r);

/// Verified solutions per second of wall time when every guess is abandoned at a cut-off T:
/// a guess costs min(t, T) and counts when it succeeded by T; with W workers,
/// rate(T) = W * found(T) / sum min(t, T). Evaluated at `points` + 1 cut-offs spaced
/// logarithmically from `t_min` to `t_max` (both > 0; the last point is the curve without a
/// cut-off when t_max is the longest time). Records without a finite time are left out.
struct CutoffCurve {
  std::vector<double> cutoff_s, solutions_per_s;
  double best_cutoff_s = 0.0;         ///< NaN when nothing was found at any cut-off
  double best_solutions_per_s = 0.0;  ///< the highest rate
  double full_solutions_per_s = 0.0;  ///< the rate at t_max
};
CutoffCurve cutoff_curve(const std::vector<const ExperimentRecord*>& records, int workers,
                         double t_min, double t_max, int points = 48);
/// The positive finite times to solution of `records`: (min, max); (inf, 0) when there is none.
std::pair<double, double> time_range(const std::vector<const ExperimentRecord*>& records);

/// Up to k verified solutions, chosen greedily to be far apart: the best (lowest J) first, then
/// each time the solution farthest (same.distance) from those chosen, never one that is the
/// same solution as a chosen one. For the report's "diverse solutions" figure.
std::vector<const ExperimentRecord*> diverse_solutions(
    std::vector<const ExperimentRecord*> solutions, const SolutionMetric& same, int k);

}  // namespace ds

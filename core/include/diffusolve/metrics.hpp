// diffusolve/metrics.hpp — the evaluation protocol's statistics.
//
// Example:
//   ds::Stats t = ds::describe({0.1, 0.2, 0.4});   // mean, std, q25, median, min, max
//   double vs = ds::vendi_score(samples);          // rows are points
//   double vk = ds::vendi_score(samples, ds::vendi_kernel(lower, upper));  // the protocol's
#pragma once

#include <vector>

#include "diffusolve/types.hpp"

namespace ds {

struct Stats {
  int count = 0;
  double mean = 0, std = 0, q25 = 0, median = 0, q75 = 0, min = 0, max = 0;
};

/// Sample statistics; std is the population standard deviation (ddof = 0, as numpy's default),
/// quantiles by linear interpolation (numpy's default). Empty input gives count = 0, zeros.
Stats describe(std::vector<double> values);

/// Vendi score (Friedman & Dieng 2023) of the rows of `points` with the kernel
/// k(x, x') = exp(-||x - x'||_2): exp of the Shannon entropy of the eigenvalues of K / n.
/// 1 for identical points, n for points infinitely far apart. Empty input gives 0.
double vendi_score(const Mat& points);

/// The kernel of the protocol's Vendi score: k(x, x') = exp(-||(x - x') ./ range||_2 / h), on x
/// range-normalised by the task's variable box (range = upper - lower), with the bandwidth h
/// fixed per task at sqrt(n / 6): the root-mean-square distance of two independent uniform
/// points in the unit n-cube. Uniform guesses then score about 7 of 10 whatever n, and guesses
/// or solutions closer together than uniform ones score lower; the unit kernel exp(-||x - x'||)
/// on raw x saturates at the number of points on every task.
/// Example:
///   const ds::VendiKernel k = ds::vendi_kernel(task.lower_bounds(), task.upper_bounds());
///   double v = ds::vendi_score(samples, k);
struct VendiKernel {
  Vec inverse_range;  ///< 1 / (upper - lower) per variable (empty: no normalisation)
  double bandwidth = 1.0;
};
VendiKernel vendi_kernel(const Vec& lower, const Vec& upper);

/// Vendi score with `kernel` (see VendiKernel).
double vendi_score(const Mat& points, const VendiKernel& kernel);

/// The default tolerance of "the same solution" (SolutionMetric): 1e-4 of each variable's range.
inline constexpr double kSameSolutionTol = 1e-4;

/// "The same solution", the one definition diffusolve uses everywhere: the distinct solutions
/// of a run's summary and of the bench report, the de-duplication of a training set
/// (`dsrun data filter`), the comparison of two collections (`dsrun data compare`) and the
/// report's choice of diverse solutions. Two points x, x' of a task are the same solution when
/// every variable differs by at most `tol` of its range:
///   distance(x, x') = max_i |x_i - x'_i| / (upper_i - lower_i) <= tol,
/// so the verdict does not depend on the variables' units. A variable whose range is not finite
/// and positive is compared in its own units (range 1). NaN in either point: never the same.
/// Example:
///   const ds::SolutionMetric same = ds::solution_metric(task.lower_bounds(), task.upper_bounds());
///   if (same(x, x_other)) { /* one optimum found twice */ }
///   ds::Mat unique = ds::distinct_rows(solutions, same);  // rows are points
struct SolutionMetric {
  Vec inverse_range;  ///< 1 / (upper - lower) per variable
  double tol = kSameSolutionTol;
  /// Range-normalised max-norm distance (NaN when a coordinate is NaN); sizes must match.
  double distance(const Vec& a, const Vec& b) const;
  /// True when distance(a, b) <= tol.
  bool operator()(const Vec& a, const Vec& b) const;
};
/// The metric of a task's variable box. Throws InvalidInput when the sizes differ or tol < 0.
SolutionMetric solution_metric(const Vec& lower, const Vec& upper, double tol = kSameSolutionTol);

/// The tolerance of "the same condition" (same_condition): 1e-9 relative.
inline constexpr double kSameConditionTol = 1e-9;

/// "The same condition", used wherever guesses or optima are matched to a condition by value
/// (the `file` and `perturbed` generators): the same size, and every entry within
/// tol x max(1, |a_i|, |b_i|), which absorbs the round-off of y written as text or computed
/// elsewhere. NaN: never the same. Example: ds::same_condition(row_y, y) picks a file's rows.
bool same_condition(const Vec& a, const Vec& b, double tol = kSameConditionTol);

/// Indices of the rows of `points` kept when every row that is the same solution as an earlier
/// kept row is dropped (the first of each group is kept; order preserved).
std::vector<Eigen::Index> distinct_indices(const Mat& points, const SolutionMetric& same);
/// Those rows.
Mat distinct_rows(const Mat& points, const SolutionMetric& same);

}  // namespace ds

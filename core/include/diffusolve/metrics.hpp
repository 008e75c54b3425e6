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

/// Rows of `points` that differ from every earlier kept row by more than `tol` in the max norm.
Mat distinct_rows(const Mat& points, double tol);

}  // namespace ds

#include "diffusolve/metrics.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

namespace ds {
namespace {
double quantile(const std::vector<double>& sorted, double q) {
  if (sorted.empty()) return 0.0;
  const double pos = q * static_cast<double>(sorted.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(pos));
  const std::size_t hi = std::min(lo + 1, sorted.size() - 1);
  const double frac = pos - static_cast<double>(lo);
  return sorted[lo] + frac * (sorted[hi] - sorted[lo]);
}
}  // namespace

Stats describe(std::vector<double> values) {
  Stats s;
  s.count = static_cast<int>(values.size());
  if (values.empty()) return s;
  std::sort(values.begin(), values.end());
  double sum = 0;
  for (double v : values) sum += v;
  s.mean = sum / s.count;
  double ss = 0;
  for (double v : values) ss += (v - s.mean) * (v - s.mean);
  s.std = std::sqrt(ss / s.count);
  s.q25 = quantile(values, 0.25);
  s.median = quantile(values, 0.5);
  s.q75 = quantile(values, 0.75);
  s.min = values.front();
  s.max = values.back();
  return s;
}

double vendi_score(const Mat& points) {
  return vendi_score(points, VendiKernel{});
}

VendiKernel vendi_kernel(const Vec& lower, const Vec& upper) {
  VendiKernel k;
  k.inverse_range = (upper - lower).cwiseMax(1e-300).cwiseInverse();
  k.bandwidth = std::sqrt(std::max<double>(static_cast<double>(lower.size()), 1.0) / 6.0);
  return k;
}

double vendi_score(const Mat& points, const VendiKernel& kernel) {
  const Eigen::Index n = points.rows();
  if (n == 0) return 0.0;
  const bool scaled = kernel.inverse_range.size() == points.cols();
  Mat k(n, n);
  for (Eigen::Index i = 0; i < n; ++i) {
    k(i, i) = 1.0;
    for (Eigen::Index j = 0; j < i; ++j) {
      const double d = scaled ? (points.row(i) - points.row(j))
                                    .cwiseProduct(kernel.inverse_range.transpose())
                                    .norm()
                              : (points.row(i) - points.row(j)).norm();
      k(i, j) = k(j, i) = std::exp(-d / kernel.bandwidth);
    }
  }
  k /= static_cast<double>(n);
  Eigen::SelfAdjointEigenSolver<Mat> es(k, Eigen::EigenvaluesOnly);
  double entropy = 0.0;
  for (Eigen::Index i = 0; i < n; ++i) {
    const double l = es.eigenvalues()[i];
    if (l > 1e-15) entropy -= l * std::log(l);
  }
  return std::exp(entropy);
}

bool same_condition(const Vec& a, const Vec& b, double tol) {
  if (a.size() != b.size()) return false;
  for (Eigen::Index i = 0; i < a.size(); ++i)
    if (!(std::abs(a[i] - b[i]) <= tol * std::max({1.0, std::abs(a[i]), std::abs(b[i])})))
      return false;
  return true;
}

SolutionMetric solution_metric(const Vec& lower, const Vec& upper, double tol) {
  if (lower.size() != upper.size())
    throw InvalidInput("solution_metric: lower has " + std::to_string(lower.size()) +
                       " entries, upper " + std::to_string(upper.size()));
  if (!(tol >= 0)) throw InvalidInput("solution_metric: expected a tolerance >= 0");
  SolutionMetric m;
  m.tol = tol;
  m.inverse_range.resize(lower.size());
  for (Eigen::Index i = 0; i < lower.size(); ++i) {
    const double r = upper[i] - lower[i];
    m.inverse_range[i] = std::isfinite(r) && r > 0 ? 1.0 / r : 1.0;
  }
  return m;
}

double SolutionMetric::distance(const Vec& a, const Vec& b) const {
  if (a.size() != b.size() || a.size() != inverse_range.size())
    throw InvalidInput("SolutionMetric: points of " + std::to_string(a.size()) + " and " +
                       std::to_string(b.size()) + " variables, metric of " +
                       std::to_string(inverse_range.size()));
  double d = 0.0;
  for (Eigen::Index i = 0; i < a.size(); ++i) {
    const double di = std::abs(a[i] - b[i]) * inverse_range[i];
    if (std::isnan(di)) return std::numeric_limits<double>::quiet_NaN();
    d = std::max(d, di);
  }
  return d;
}

bool SolutionMetric::operator()(const Vec& a, const Vec& b) const {
  return distance(a, b) <= tol;  // NaN compares false: never the same
}

std::vector<Eigen::Index> distinct_indices(const Mat& points, const SolutionMetric& same) {
  std::vector<Eigen::Index> keep;
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    const Vec p = points.row(i).transpose();
    bool dup = false;
    for (Eigen::Index j : keep)
      if (same(p, points.row(j).transpose())) {
        dup = true;
        break;
      }
    if (!dup) keep.push_back(i);
  }
  return keep;
}

Mat distinct_rows(const Mat& points, const SolutionMetric& same) {
  const std::vector<Eigen::Index> keep = distinct_indices(points, same);
  Mat out(static_cast<Eigen::Index>(keep.size()), points.cols());
  for (std::size_t r = 0; r < keep.size(); ++r)
    out.row(static_cast<Eigen::Index>(r)) = points.row(keep[r]);
  return out;
}

}  // namespace ds

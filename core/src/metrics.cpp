#include "diffusolve/metrics.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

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

Mat distinct_rows(const Mat& points, double tol) {
  std::vector<Eigen::Index> keep;
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    bool dup = false;
    for (Eigen::Index j : keep) {
      if ((points.row(i) - points.row(j)).cwiseAbs().maxCoeff() <= tol) {
        dup = true;
        break;
      }
    }
    if (!dup) keep.push_back(i);
  }
  Mat out(static_cast<Eigen::Index>(keep.size()), points.cols());
  for (std::size_t r = 0; r < keep.size(); ++r)
    out.row(static_cast<Eigen::Index>(r)) = points.row(keep[r]);
  return out;
}

}  // namespace ds

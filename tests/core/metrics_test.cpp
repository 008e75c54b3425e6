#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <set>

#include "diffusolve/metrics.hpp"
#include "diffusolve/provenance.hpp"
#include "diffusolve/rng.hpp"

namespace {

TEST(Metrics, DescribeMatchesNumpyConventions) {
  // numpy: mean 2.5, std(ddof=0) 1.118034, percentile 25 -> 1.75, median 2.5
  const ds::Stats s = ds::describe({4, 1, 3, 2});
  EXPECT_EQ(s.count, 4);
  EXPECT_DOUBLE_EQ(s.mean, 2.5);
  EXPECT_NEAR(s.std, 1.118033988749895, 1e-12);
  EXPECT_DOUBLE_EQ(s.q25, 1.75);
  EXPECT_DOUBLE_EQ(s.median, 2.5);
  EXPECT_EQ(ds::describe({}).count, 0);
}

TEST(Metrics, VendiScoreLimits) {
  ds::Mat same = ds::Mat::Ones(5, 3);
  EXPECT_NEAR(ds::vendi_score(same), 1.0, 1e-9);
  ds::Mat far(4, 1);
  far << 0, 1e3, 2e3, 3e3;
  EXPECT_NEAR(ds::vendi_score(far), 4.0, 1e-9);
  // Two points at distance d: K/2 has eigenvalues (1 +- e^-d)/2.
  ds::Mat two(2, 1);
  two << 0, 1;
  const double l1 = (1 + std::exp(-1.0)) / 2, l2 = (1 - std::exp(-1.0)) / 2;
  EXPECT_NEAR(ds::vendi_score(two), std::exp(-l1 * std::log(l1) - l2 * std::log(l2)), 1e-12);
  EXPECT_EQ(ds::vendi_score(ds::Mat(0, 3)), 0.0);
}

// The protocol's kernel: range-normalised, bandwidth sqrt(n / 6). Ten uniform points of a box
// score about 7 whatever the box and n, where the unit kernel on raw x saturates at 10; points
// drawn from a tenth of the box score far lower.
TEST(Metrics, VendiKernelDiscriminatesWhereTheUnitKernelSaturates) {
  for (int n : {4, 81, 241}) {
    const ds::Vec lower = ds::Vec::Constant(n, -50.0), upper = ds::Vec::Constant(n, 150.0);
    const ds::VendiKernel k = ds::vendi_kernel(lower, upper);
    EXPECT_NEAR(k.bandwidth, std::sqrt(n / 6.0), 1e-12);
    ds::Rng rng(3);
    ds::Mat wide(10, n), narrow(10, n);
    for (int r = 0; r < 10; ++r)
      for (int c = 0; c < n; ++c) {
        wide(r, c) = rng.uniform(-50.0, 150.0);
        narrow(r, c) = rng.uniform(40.0, 60.0);
      }
    EXPECT_GT(ds::vendi_score(wide), 9.99) << "n = " << n;  // the unit kernel: saturated
    const double vw = ds::vendi_score(wide, k), vn = ds::vendi_score(narrow, k);
    EXPECT_GT(vw, 5.5) << "n = " << n;
    EXPECT_LT(vw, 8.5) << "n = " << n;
    EXPECT_LT(vn, 2.0) << "n = " << n;
  }
  // Normalisation: scaling one variable's box and its values leaves the score unchanged.
  ds::Mat p(3, 2), q(3, 2);
  p << 0, 0, 1, 0.5, 0.2, 1;
  q = p;
  q.col(0) *= 1000.0;
  ds::Vec lo = ds::Vec::Zero(2), hi = ds::Vec::Ones(2), hi_q = hi;
  hi_q[0] = 1000.0;
  EXPECT_NEAR(ds::vendi_score(p, ds::vendi_kernel(lo, hi)),
              ds::vendi_score(q, ds::vendi_kernel(lo, hi_q)), 1e-12);
}

TEST(Metrics, DistinctRowsByTheSameSolutionMetric) {
  ds::Mat m(4, 2);
  m << 0, 0, 1e-5, 0, 1, 1, 1, 1.0005;
  const ds::Vec lo = ds::Vec::Zero(2), hi = ds::Vec::Ones(2);
  EXPECT_EQ(ds::distinct_rows(m, ds::solution_metric(lo, hi, 1e-3)).rows(), 2);
  EXPECT_EQ(ds::distinct_rows(m, ds::solution_metric(lo, hi, 1e-4)).rows(), 3);
  EXPECT_EQ(ds::distinct_rows(m, ds::solution_metric(lo, hi, 1e-6)).rows(), 4);
  const std::vector<Eigen::Index> kept = ds::distinct_indices(m, ds::solution_metric(lo, hi));
  EXPECT_EQ(kept, (std::vector<Eigen::Index>{0, 2, 3}));  // the first of each group, in order
}

TEST(Metrics, TheSameSolutionIsRangeNormalised) {
  // Variable 0 spans 1000 units, variable 1 one unit: 0.05 apart in variable 0 is 5e-5 of its
  // range (the same), 0.05 apart in variable 1 is not.
  const ds::Vec lo = ds::Vec::Zero(2), hi = (ds::Vec(2) << 1000.0, 1.0).finished();
  const ds::SolutionMetric same = ds::solution_metric(lo, hi);
  EXPECT_DOUBLE_EQ(same.tol, ds::kSameSolutionTol);
  const ds::Vec a = (ds::Vec(2) << 500.0, 0.5).finished();
  EXPECT_TRUE(same(a, (ds::Vec(2) << 500.05, 0.5).finished()));
  EXPECT_FALSE(same(a, (ds::Vec(2) << 500.0, 0.55).finished()));
  EXPECT_NEAR(same.distance(a, (ds::Vec(2) << 500.0, 0.55).finished()), 0.05, 1e-12);
  // NaN is never the same; an unbounded variable is compared in its own units.
  EXPECT_FALSE(same(a, (ds::Vec(2) << std::nan(""), 0.5).finished()));
  const ds::Vec inf_hi = (ds::Vec(2) << std::numeric_limits<double>::infinity(), 1.0).finished();
  const ds::SolutionMetric open = ds::solution_metric(lo, inf_hi);
  EXPECT_FALSE(open(a, (ds::Vec(2) << 501.0, 0.5).finished()));
  EXPECT_TRUE(open(a, (ds::Vec(2) << 500.00005, 0.5).finished()));
  EXPECT_THROW(ds::solution_metric(lo, ds::Vec::Ones(3)), ds::InvalidInput);
  EXPECT_THROW(ds::solution_metric(lo, hi, -1.0), ds::InvalidInput);
  EXPECT_THROW(same.distance(a, ds::Vec::Zero(3)), ds::InvalidInput);
}

TEST(Rng, DeterministicAndInRange) {
  ds::Rng a(42), b(42), c(43);
  bool differs = false;
  double sum = 0;
  for (int i = 0; i < 10000; ++i) {
    const double x = a.uniform(-2.0, 3.0);
    EXPECT_EQ(x, b.uniform(-2.0, 3.0));
    differs = differs || x != c.uniform(-2.0, 3.0);
    EXPECT_GE(x, -2.0);
    EXPECT_LT(x, 3.0);
    sum += x;
  }
  EXPECT_TRUE(differs);
  EXPECT_NEAR(sum / 10000, 0.5, 0.05);
  EXPECT_NE(ds::derive_seed(1, 0), ds::derive_seed(1, 1));
  EXPECT_NE(ds::derive_seed(1, 0), ds::derive_seed(2, 0));
  std::set<std::uint64_t> seen;
  for (int i = 0; i < 1000; ++i) seen.insert(a.below(10));
  EXPECT_EQ(seen.size(), 10u);
}

TEST(Provenance, Sha256KnownVectors) {
  EXPECT_EQ(ds::sha256_hex("abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(ds::sha256_hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(ds::sha256_hex(std::string(1000, 'a')).size(), 64u);
  EXPECT_THROW(ds::sha256_file("/nonexistent/file"), std::runtime_error);
}

}  // namespace

// The report's statistics (diffusolve/experiment/statistics.hpp).
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "diffusolve/experiment/statistics.hpp"

namespace {

const double kInf = std::numeric_limits<double>::infinity();

ds::ExperimentRecord timed(double sample_s, double solve_s, bool success, double objective = 0,
                           ds::Vec x = ds::Vec()) {
  ds::ExperimentRecord r;
  r.sample_time_s = sample_s;
  r.job.result.wall_time_s = solve_s;
  r.success = success;
  r.job.final.objective = objective;
  r.job.result.x = std::move(x);
  return r;
}

// The Student t distribution computed here, independently of the table in statistics.cpp: the
// CDF from the regularized incomplete beta function (continued fraction, modified Lentz), and
// the quantile by bisection on it.
double incomplete_beta_fraction(double a, double b, double x) {
  const double tiny = 1e-300;
  double c = 1.0, d = 1.0 - (a + b) * x / (a + 1.0);
  d = 1.0 / (std::abs(d) < tiny ? tiny : d);
  double h = d;
  for (int m = 1; m <= 10000; ++m) {
    for (int odd = 0; odd < 2; ++odd) {
      const double num = odd == 0 ? m * (b - m) * x / ((a + 2 * m - 1) * (a + 2 * m))
                                  : -(a + m) * (a + b + m) * x / ((a + 2 * m) * (a + 2 * m + 1));
      d = 1.0 + num * d;
      d = 1.0 / (std::abs(d) < tiny ? tiny : d);
      c = 1.0 + num / c;
      if (std::abs(c) < tiny) c = tiny;
      h *= d * c;
      if (odd == 1 && std::abs(d * c - 1.0) < 1e-16) return h;
    }
  }
  return h;
}

/// I_x(a, b), the regularized incomplete beta function.
double regularized_beta(double a, double b, double x) {
  if (x <= 0) return 0;
  if (x >= 1) return 1;
  const double front = std::exp(std::lgamma(a + b) - std::lgamma(a) - std::lgamma(b) +
                                a * std::log(x) + b * std::log1p(-x));
  if (x < (a + 1) / (a + b + 2)) return front * incomplete_beta_fraction(a, b, x) / a;
  return 1.0 - front * incomplete_beta_fraction(b, a, 1.0 - x) / b;
}

/// P(T <= t) for Student's t with df degrees of freedom, t >= 0.
double student_cdf(double t, double df) {
  return 1.0 - 0.5 * regularized_beta(df / 2, 0.5, df / (df + t * t));
}

/// The quantile of probability p (> 0.5) of Student's t with df degrees of freedom.
double student_quantile(double p, double df) {
  double lo = 0, hi = 1e4;
  for (int i = 0; i < 200 && hi - lo > 1e-13 * hi; ++i) {
    const double mid = 0.5 * (lo + hi);
    (student_cdf(mid, df) < p ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

TEST(Statistics, IndependentStudentTQuantilesMatchPublishedValues) {
  // The computation above against closed forms (df 1: tan(0.475 pi); df 2: (2p - 1) /
  // sqrt(2p(1 - p))) and against published values (R's qt(0.975, df) and qnorm(0.975)).
  const double pi = std::acos(-1.0);
  EXPECT_NEAR(student_quantile(0.975, 1), std::tan(0.475 * pi), 1e-9);
  EXPECT_NEAR(student_quantile(0.975, 2), 0.95 / std::sqrt(2 * 0.975 * 0.025), 1e-10);
  EXPECT_NEAR(student_quantile(0.975, 1), 12.70620473617471, 1e-9);
  EXPECT_NEAR(student_quantile(0.975, 5), 2.570581835636314, 1e-10);
  EXPECT_NEAR(student_quantile(0.975, 10), 2.228138851986273, 1e-10);
  EXPECT_NEAR(student_quantile(0.975, 30), 2.042272456301238, 1e-10);
  EXPECT_NEAR(student_quantile(0.975, 1e7), 1.959963984540054, 1e-6);
}

TEST(Statistics, StudentTQuantilesAgainstIndependentlyComputedOnes) {
  // The table holds three decimals: each entry within half a unit of its last place.
  for (int df = 1; df <= 30; ++df)
    EXPECT_NEAR(ds::t95(df), student_quantile(0.975, df), 5e-4) << "df " << df;
  // Above 30 the documented normal limit (statistics.hpp): 1.96, the df -> infinity quantile
  // to three decimals, and at most 4% below the exact one (df 31: 2.0395).
  EXPECT_NEAR(ds::t95(31), student_quantile(0.975, 1e7), 5e-4);
  for (int df : {31, 40, 60, 120, 1000, 100000}) {
    const double exact = student_quantile(0.975, df);
    EXPECT_EQ(ds::t95(df), ds::t95(31)) << "df " << df;
    EXPECT_LE(ds::t95(df), exact + 5e-4) << "df " << df;
    EXPECT_GT(ds::t95(df), 0.96 * exact) << "df " << df;
  }
  EXPECT_TRUE(std::isnan(ds::t95(0)));
  EXPECT_TRUE(std::isnan(ds::t95(-3)));
}

TEST(Statistics, MeanAndConfidenceIntervalOverSeeds) {
  const ds::MeanCi c = ds::mean_ci({0.21, 0.25, 0.19});
  EXPECT_EQ(c.n, 3);
  EXPECT_NEAR(c.mean, 0.21666666666666665, 1e-15);
  // t(0.975, 2) * stdev / sqrt(3), t to the table's three decimals
  const double se = 0.03055050463303893 / std::sqrt(3.0);
  EXPECT_NEAR(c.half, student_quantile(0.975, 2) * se, 5e-4 * se);
  // Non-finite values (a seed without a success) are left out.
  const ds::MeanCi d = ds::mean_ci({0.21, std::nan(""), 0.25, kInf, 0.19});
  EXPECT_EQ(d.n, 3);
  EXPECT_NEAR(d.half, c.half, 1e-15);
  const ds::MeanCi one = ds::mean_ci({2.0});
  EXPECT_DOUBLE_EQ(one.mean, 2.0);
  EXPECT_TRUE(std::isnan(one.half));
  EXPECT_TRUE(std::isnan(ds::mean_ci({}).mean));
}

TEST(Statistics, SpeedupsPairSeedsByTheirNumberNotTheirPosition) {
  const std::vector<double> r =
      ds::matched_ratios({1, 2, 3}, {1.0, 2.0, 3.0}, {3, 1, 9}, {1.5, 0.5, 7});
  EXPECT_EQ(r, (std::vector<double>{2.0, 2.0}));  // seed 9 has no baseline
  EXPECT_THROW(ds::matched_ratios({1, 2}, {1.0}, {1}, {1.0}), ds::InvalidInput);
}

TEST(Statistics, CutoffCurveCountsOnlyWhatFinishedByTheCutoff) {
  const std::vector<ds::ExperimentRecord> recs = {
      timed(0.5, 0.5, true), timed(1, 1, true), timed(0, 10, false), timed(0, std::nan(""), false)};
  std::vector<const ds::ExperimentRecord*> ptr;
  for (const auto& r : recs) ptr.push_back(&r);
  const auto [lo, hi] = ds::time_range(ptr);
  EXPECT_DOUBLE_EQ(lo, 1.0);
  EXPECT_DOUBLE_EQ(hi, 10.0);
  const ds::CutoffCurve c = ds::cutoff_curve(ptr, 2, lo, hi, 1);
  ASSERT_EQ(c.cutoff_s.size(), 2u);
  EXPECT_DOUBLE_EQ(c.cutoff_s[0], 1.0);
  EXPECT_NEAR(c.cutoff_s[1], 10.0, 1e-12);
  EXPECT_NEAR(c.solutions_per_s[0], 2.0 * 1 / 3.0, 1e-12);   // costs 1 + 1 + 1, one found
  EXPECT_NEAR(c.solutions_per_s[1], 2.0 * 2 / 13.0, 1e-12);  // costs 1 + 2 + 10, two found
  EXPECT_NEAR(c.best_solutions_per_s, 2.0 / 3.0, 1e-12);
  EXPECT_DOUBLE_EQ(c.best_cutoff_s, 1.0);
  EXPECT_NEAR(c.full_solutions_per_s, 4.0 / 13.0, 1e-12);
  EXPECT_THROW(ds::cutoff_curve(ptr, 2, 0.0, 1.0), ds::InvalidInput);
  const auto none = ds::time_range({});
  EXPECT_EQ(none.first, kInf);
  EXPECT_EQ(none.second, 0.0);
}

TEST(Statistics, DiverseSolutionsStartFromTheBestAndSkipTheSameSolution) {
  const ds::SolutionMetric same = ds::solution_metric(ds::Vec::Zero(2), ds::Vec::Ones(2));
  const auto pt = [](double a, double b) { return (ds::Vec(2) << a, b).finished(); };
  const std::vector<ds::ExperimentRecord> recs = {
      timed(0, 1, true, 3.0, pt(0.9, 0.9)), timed(0, 1, true, 1.0, pt(0.1, 0.1)),
      timed(0, 1, true, 1.0, pt(0.10001, 0.1)),  // the same solution as the best
      timed(0, 1, true, 2.0, pt(0.5, 0.5))};
  std::vector<const ds::ExperimentRecord*> ptr;
  for (const auto& r : recs) ptr.push_back(&r);
  const auto four = ds::diverse_solutions(ptr, same, 4);
  ASSERT_EQ(four.size(), 3u);
  EXPECT_EQ(four[0], &recs[1]);  // the best J
  EXPECT_EQ(four[1], &recs[0]);  // the farthest from it
  EXPECT_EQ(four[2], &recs[3]);
  EXPECT_TRUE(ds::diverse_solutions({}, same, 4).empty());
  EXPECT_EQ(ds::diverse_solutions(ptr, same, 1).size(), 1u);
}

}  // namespace

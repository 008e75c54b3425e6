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

TEST(Statistics, StudentTQuantiles) {
  EXPECT_DOUBLE_EQ(ds::t95(1), 12.706);
  EXPECT_DOUBLE_EQ(ds::t95(2), 4.303);
  EXPECT_DOUBLE_EQ(ds::t95(30), 2.042);
  EXPECT_DOUBLE_EQ(ds::t95(31), 1.96);
  EXPECT_TRUE(std::isnan(ds::t95(0)));
}

TEST(Statistics, MeanAndConfidenceIntervalOverSeeds) {
  const ds::MeanCi c = ds::mean_ci({0.21, 0.25, 0.19});
  EXPECT_EQ(c.n, 3);
  EXPECT_NEAR(c.mean, 0.21666666666666665, 1e-15);
  EXPECT_NEAR(c.half, 0.07589778594340622, 1e-12);  // 4.303 * stdev / sqrt(3)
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

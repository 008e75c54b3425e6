#include <gtest/gtest.h>

#include <cstdlib>

#include "diffusolve/loader.hpp"
#include "diffusolve/verify.hpp"
#include "test_support.hpp"

namespace {

std::shared_ptr<ds::Task> toy() {
  return ds::load_task(ds::test::test_plugin_path("libtoy.so"));
}

TEST(Verify, FeasibleInfeasibleAndBounds) {
  auto task = toy();
  const ds::Vec y = ds::Vec::Constant(1, 0.5);
  ds::Vec x(2);
  x << 0.5, 0.5;  // g = -2
  auto v = ds::verify(*task, y, x);
  EXPECT_TRUE(v.feasible);
  EXPECT_DOUBLE_EQ(v.violation, 0.0);
  x << 2.0, 1.5;  // g = 0.5
  v = ds::verify(*task, y, x);
  EXPECT_FALSE(v.feasible);
  EXPECT_DOUBLE_EQ(v.violation, 0.5);
  EXPECT_DOUBLE_EQ(v.max_violation, 0.5);
  x << -0.1, 0.5;  // outside the box
  v = ds::verify(*task, y, x);
  EXPECT_FALSE(v.in_bounds);
  EXPECT_FALSE(v.feasible);
  EXPECT_NEAR(v.max_bound_violation, 0.1, 1e-15);
  x << -1e-9, 0.5;  // within bound_tol * range
  EXPECT_TRUE(ds::verify(*task, y, x).feasible);
  x << NAN, 0.5;
  v = ds::verify(*task, y, x);
  EXPECT_FALSE(v.finite);
  EXPECT_FALSE(v.feasible);
  EXPECT_FALSE(ds::verify(*task, y, ds::Vec::Zero(3)).feasible);  // wrong size
}

TEST(Verify, SuccessNeedsConvergenceAndFeasibility) {
  ds::Verification v;
  v.feasible = true;
  EXPECT_TRUE(ds::is_success(ds::SolveStatus::kConverged, v));
  EXPECT_FALSE(ds::is_success(ds::SolveStatus::kAcceptable, v));
  EXPECT_FALSE(ds::is_success(ds::SolveStatus::kIterationLimit, v));
  v.feasible = false;
  EXPECT_FALSE(ds::is_success(ds::SolveStatus::kConverged, v));
}

TEST(Task, CheckConditionMessages) {
  auto task = toy();
  try {
    task->check_condition(ds::Vec::Zero(2));
    FAIL();
  } catch (const ds::InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("has 2 values, expected 1"), std::string::npos);
  }
  EXPECT_THROW(task->check_condition(ds::Vec::Constant(1, NAN)), ds::InvalidInput);
  EXPECT_THROW(task->check_condition(ds::Vec::Constant(1, 5.0)), ds::InvalidInput);
  EXPECT_NO_THROW(task->check_condition(ds::Vec::Constant(1, 1.0)));
}

}  // namespace

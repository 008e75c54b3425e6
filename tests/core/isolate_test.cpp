#include "diffusolve/isolate.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <csignal>
#include <cstdlib>
#include <stdexcept>
#include <thread>

#include "diffusolve/loader.hpp"
#include "test_support.hpp"

namespace {

TEST(Isolate, RunsInAChildWhoseMemoryIsDiscarded) {
  int touched = 0;
  const ds::IsolatedOutcome out = ds::run_isolated([&] { touched = 1; }, 10.0);
  EXPECT_TRUE(out.ok) << out.what;
  EXPECT_EQ(touched, 0);  // the child's write stayed in the child
}

TEST(Isolate, ReportsThrowsCrashesAndHangs) {
  ds::IsolatedOutcome out = ds::run_isolated([] { throw std::runtime_error("boom"); }, 10.0);
  EXPECT_FALSE(out.ok);
  EXPECT_EQ(out.what, "threw: boom");
  out = ds::run_isolated([] { std::raise(SIGKILL); }, 10.0);
  EXPECT_FALSE(out.ok);
  EXPECT_EQ(out.what, "killed by signal 9");
  // The child dies of its crash at once, not through a crash handler of the caller's (under the
  // sanitizers: no report, no abort), so the signal is the crash's own.
  out = ds::run_isolated([] { std::raise(SIGSEGV); }, 10.0);
  EXPECT_FALSE(out.ok);
  EXPECT_EQ(out.what, "killed by signal 11");
  out = ds::run_isolated([] { std::abort(); }, 10.0);
  EXPECT_FALSE(out.ok);
  EXPECT_EQ(out.what.rfind("killed by signal", 0), 0u) << out.what;
  out = ds::run_isolated([] { std::this_thread::sleep_for(std::chrono::hours(1)); }, 0.3);
  EXPECT_FALSE(out.ok);
  EXPECT_EQ(out.what.rfind("timed out", 0), 0u) << out.what;
}

// The sparsity probes try each test condition in a child first: a task that segfaults on some
// conditions (y0 >= 1) still gets the clean task's structure, and the caller survives.
TEST(Isolate, SparsityProbeSkipsConditionsWhereTheTaskCrashes) {
  auto clean = ds::load_task(ds::test::test_plugin_path("libtoy.so"));
  auto segv = ds::load_task(ds::test::test_plugin_path("libfaulty_segv.so"));
  bool crashes_somewhere = false;
  for (const ds::Vec& y : segv->test_conditions(12)) crashes_somewhere |= y[0] >= 1.0;
  ASSERT_TRUE(crashes_somewhere) << "no probe condition of faulty_segv crashes: the test is void";
  EXPECT_EQ(segv->jacobian_sparsity(), clean->jacobian_sparsity());
  EXPECT_EQ(segv->hessian_sparsity(), clean->hessian_sparsity());
}

}  // namespace

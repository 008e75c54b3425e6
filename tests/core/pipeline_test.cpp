// Worker-process pool: deterministic whatever the number of workers; crashes and hangs are
// confined to their own jobs.
#include <gtest/gtest.h>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <stdexcept>

#include "diffusolve/experiment.hpp"
#include "diffusolve/loader.hpp"
#include "diffusolve/pipeline.hpp"
#include "test_support.hpp"

namespace {

std::string tp(const std::string& file) {
  return ds::test::test_plugin_path(file);
}

class UniformForTest : public ds::Generator {
 public:
  std::string name() const override { return "uniform-test"; }
  ds::Mat generate(const ds::Task& task, const ds::Vec&, int count, std::uint64_t seed) override {
    ds::Rng rng(seed);
    ds::Mat m(count, task.num_variables());
    for (int r = 0; r < count; ++r)
      for (int c = 0; c < task.num_variables(); ++c)
        m(r, c) = rng.uniform(task.lower_bounds()[c], task.upper_bounds()[c]);
    return m;
  }
};

ds::ExperimentResult run(const std::string& fault, int workers, double hard_timeout = 0,
                         bool in_process = false, const std::string& fault_on = "x") {
  auto task = ds::load_task(tp("libtoy.so"));
  task->set_option("fault", fault);
  task->set_option("fault_on", fault_on);
  auto solver = ds::load_solver(tp("libsolver_toy.so"));
  UniformForTest gen;
  ds::ExperimentRequest req;
  req.conditions = task->test_conditions();
  req.samples = 12;
  req.seed = 7;
  req.pool.workers = workers;
  req.pool.hard_timeout_s = hard_timeout;
  req.pool.in_process = in_process;
  return ds::run_experiment(*task, gen, *solver, req, nullptr);
}

TEST(Pipeline, IdenticalResultsWhateverTheWorkerCount) {
  const auto a = run("none", 1);
  const auto b = run("none", 2);
  const auto c = run("none", 1, 0, true);
  ASSERT_EQ(a.records.size(), 12u);
  ASSERT_EQ(b.records.size(), 12u);
  for (std::size_t i = 0; i < a.records.size(); ++i) {
    EXPECT_EQ(a.records[i].x0, b.records[i].x0);
    EXPECT_EQ(a.records[i].job.result.x, b.records[i].job.result.x);
    EXPECT_EQ(a.records[i].job.result.x, c.records[i].job.result.x);
    EXPECT_EQ(a.records[i].success, b.records[i].success);
    EXPECT_EQ(a.records[i].job.result.iterations, b.records[i].job.result.iterations);
  }
  EXPECT_EQ(a.summary.successes, b.summary.successes);
  EXPECT_GT(a.summary.successes, 0);
}

int count_status(const ds::ExperimentResult& r, ds::SolveStatus s) {
  int n = 0;
  for (const auto& rec : r.records) n += rec.job.result.status == s;
  return n;
}

TEST(Pipeline, CrashingSolvesAreRecordedAndTheRestCarryOn) {
  const auto clean = run("none", 2);
  const auto crashing = run("segv", 2);
  const int crashed = count_status(crashing, ds::SolveStatus::kCrashed);
  EXPECT_GT(crashed, 0);
  EXPECT_LT(crashed, 12);
  for (std::size_t i = 0; i < crashing.records.size(); ++i) {
    const auto& rec = crashing.records[i];
    if (rec.job.result.status == ds::SolveStatus::kCrashed) {
      EXPECT_NE(rec.job.error.find("signal"), std::string::npos) << rec.job.error;
    } else {
      // Unaffected jobs give exactly the clean results.
      EXPECT_EQ(rec.job.result.x, clean.records[i].job.result.x);
    }
  }
}

TEST(Pipeline, ThrowingTaskBecomesErrorStatus) {
  const auto r = run("throw", 2);
  const int errors = count_status(r, ds::SolveStatus::kError);
  EXPECT_GT(errors, 0);
  for (const auto& rec : r.records) {
    if (rec.job.result.status == ds::SolveStatus::kError) {
      EXPECT_NE(rec.job.error.find("failed on purpose"), std::string::npos) << rec.job.error;
    }
  }
}

// With fault_on = condition, every solve of a condition with y0 >= 1 hangs and no other does:
// exactly those are killed at the cut-off, and every other solve gives the clean result.
TEST(Pipeline, HangingSolveIsKilledAtTheHardCutOff) {
  const auto clean = run("none", 2);
  const auto r = run("hang", 2, 0.5, false, "condition");
  ASSERT_EQ(r.records.size(), clean.records.size());
  int hung = 0, other = 0;
  for (std::size_t i = 0; i < r.records.size(); ++i) {
    const auto& rec = r.records[i];
    EXPECT_EQ(rec.index, static_cast<int>(i));
    if (rec.y[0] >= 1.0) {
      ++hung;
      EXPECT_EQ(rec.job.result.status, ds::SolveStatus::kTimedOut) << "record " << i;
      EXPECT_FALSE(rec.success) << "record " << i;
    } else {
      ++other;
      EXPECT_EQ(rec.job.result.status, clean.records[i].job.result.status) << "record " << i;
      EXPECT_EQ(rec.job.result.x, clean.records[i].job.result.x) << "record " << i;
      EXPECT_EQ(rec.success, clean.records[i].success) << "record " << i;
    }
  }
  EXPECT_GT(hung, 0) << "the test conditions have no y0 >= 1: the check would be empty";
  EXPECT_GT(other, 0) << "the test conditions have no y0 < 1: the check would be empty";
  EXPECT_EQ(count_status(r, ds::SolveStatus::kTimedOut), hung);
}

TEST(Pipeline, RejectsBadRequests) {
  auto task = ds::load_task(tp("libtoy.so"));
  auto solver = ds::load_solver(tp("libsolver_toy.so"));
  UniformForTest gen;
  ds::ExperimentRequest req;
  EXPECT_THROW(ds::run_experiment(*task, gen, *solver, req, nullptr), ds::InvalidInput);
  req.conditions = {ds::Vec::Constant(1, 10.0)};  // outside the condition box
  EXPECT_THROW(ds::run_experiment(*task, gen, *solver, req, nullptr), ds::InvalidInput);
  req.conditions = {ds::Vec::Constant(1, 1.0)};
  req.samples = 0;
  EXPECT_THROW(ds::run_experiment(*task, gen, *solver, req, nullptr), ds::InvalidInput);
}

// An exception out of run() (here from the caller's on_result, while a worker is still
// solving a hanging job) leaves no worker process behind and restores the SIGPIPE handler.
TEST(Pipeline, AnExceptionOutOfRunLeavesNoWorkerAndRestoresSigpipe) {
  struct sigaction before {};
  ::sigaction(SIGPIPE, nullptr, &before);
  std::vector<ds::Job> jobs(4);
  for (int i = 0; i < 4; ++i) {
    jobs[i].index = i;
    jobs[i].x0 = ds::Vec::Constant(1, i);
  }
  ds::PoolOptions o;
  o.workers = 2;
  ds::WorkerPool pool(
      [](const ds::Job& j) {
        if (j.index == 1) ::pause();  // hangs until killed
        ds::JobResult r;
        r.result.x = j.x0;
        return r;
      },
      o);
  EXPECT_THROW(pool.run(jobs, [](const ds::JobResult&,
                                 std::size_t) { throw std::runtime_error("the caller gave up"); }),
               std::runtime_error);
  // Every child was reaped: none is left running or as a zombie.
  errno = 0;
  EXPECT_EQ(::waitpid(-1, nullptr, WNOHANG), -1);
  EXPECT_EQ(errno, ECHILD);
  struct sigaction after {};
  ::sigaction(SIGPIPE, nullptr, &after);
  EXPECT_EQ(after.sa_handler, before.sa_handler);
}

}  // namespace

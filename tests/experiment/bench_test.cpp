// Sweep cells (diffusolve/experiment/bench.hpp): planning, keys, running, resume, the oracle's
// reference. On the test plugins toy + solver_toy, solved in process.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <string>

#include "diffusolve/experiment/bench.hpp"
#include "test_support.hpp"

namespace {

struct Fixture {
  ds::BenchTask task;
  std::shared_ptr<ds::Solver> solver;
  std::shared_ptr<ds::Generator> generator;
  ds::PluginDescription solver_info, generator_info;
  ds::Sweep sweep;
  std::string out;

  Fixture() {
    task.task = ds::load_task(ds::test::test_plugin_path("libtoy.so"), &task.info);
    task.name = task.task->name();
    task.conditions = task.task->test_conditions(0);
    task.solvers = {"toy"};
    solver = ds::load_solver(ds::test::test_plugin_path("libsolver_toy.so"), &solver_info);
    generator = ds::load_generator("uniform", &generator_info);
    generator->prepare(*task.task);
    sweep.tasks = {task.name};
    sweep.generators = {"uniform"};
    sweep.solvers = {"toy"};
    sweep.samples = 7;
    sweep.seeds = 2;
    sweep.oracle = false;
    out = ::testing::TempDir() + "/ds_bench_test_" + std::to_string(::getpid()) + "_" +
          ::testing::UnitTest::GetInstance()->current_test_info()->name();
    std::filesystem::remove_all(out);
  }
  ~Fixture() { std::filesystem::remove_all(out); }

  std::string key_of(const ds::BenchCell& c) const {
    return ds::cell_key(
        ds::cell_key_json(c, task, *solver, solver_info, *generator, generator_info, 1e-5));
  }

  /// Runs every cell that is not done, in one pool (in process).
  int run(std::vector<ds::BenchCell>& cells) {
    std::vector<std::unique_ptr<ds::PendingCell>> group;
    for (auto& c : cells) {
      if (ds::load_done_cell(c)) continue;
      auto p = std::make_unique<ds::PendingCell>();
      p->cell = &c;
      p->task = &task;
      p->solver = solver.get();
      p->solver_info = &solver_info;
      p->generator_info = &generator_info;
      p->generator = generator.get();
      for (std::size_t i = 0; i < task.conditions.size(); ++i) {
        p->condition_map.push_back(static_cast<int>(i));
        p->req.conditions.push_back(task.conditions[i]);
      }
      p->req.samples = c.samples;
      p->req.seed = c.seed;
      p->req.pool.in_process = true;
      ds::PreparedGenerator prepared(*generator);
      p->plan = ds::plan_experiment(*task.task, prepared, p->req);
      group.push_back(std::move(p));
    }
    int finished = 0, results = 0;
    ds::run_cells(
        group, 1, true, 0.0, [&](const ds::PendingCell&) { ++finished; }, [&](int) { ++results; });
    EXPECT_EQ(results, finished * 7);
    return finished;
  }
};

TEST(BenchCells, PlanCoversEveryCellInRunOrder) {
  Fixture f;
  f.sweep.generators = {"uniform", "dm"};
  f.sweep.oracle = true;
  f.task.baseline_solvers = {"toy-lbfgs"};
  int keyed = 0;
  const auto cells = ds::plan_cells(f.sweep, {f.task}, "OUT", [&](const ds::BenchCell& c) {
    ++keyed;
    return c.solver + "/" + c.generator + "/" + std::to_string(c.seed);
  });
  std::vector<std::string> got;
  for (const auto& c : cells) {
    got.push_back(c.solver + " " + c.generator + " " + std::to_string(c.seed));
    EXPECT_EQ(c.dir, ds::cell_dir("OUT", c));
    EXPECT_EQ(c.samples, 7);
    EXPECT_EQ(c.key.empty(), c.generator == ds::kOracle);
  }
  EXPECT_EQ(got, (std::vector<std::string>{"toy uniform 1", "toy uniform 2", "toy dm 1", "toy dm 2",
                                           "toy oracle 1", "toy oracle 2", "toy-lbfgs uniform 1",
                                           "toy-lbfgs uniform 2"}));
  EXPECT_EQ(keyed, 6);
  EXPECT_EQ(cells.front().dir, "OUT/cells/toy/toy/uniform/seed-1");
  // Without uniform in the sweep there are no baseline cells.
  f.sweep.generators = {"dm"};
  EXPECT_EQ(
      ds::plan_cells(f.sweep, {f.task}, "OUT", [](const ds::BenchCell&) { return "k"; }).size(),
      4u);
}

TEST(BenchCells, KeysChangeWithWhatTheResultDependsOn) {
  Fixture f;
  auto cells =
      ds::plan_cells(f.sweep, {f.task}, f.out, [&](const ds::BenchCell& c) { return f.key_of(c); });
  ASSERT_EQ(cells.size(), 2u);
  EXPECT_NE(cells[0].key, cells[1].key);  // another seed
  const std::string before = f.key_of(cells[0]);
  EXPECT_EQ(before, cells[0].key);  // deterministic
  ds::BenchCell more = cells[0];
  more.samples = 8;
  EXPECT_NE(f.key_of(more), before);
  ds::BenchCell limited = cells[0];
  limited.time_limit = 5.0;
  EXPECT_NE(f.key_of(limited), before);
  EXPECT_NE(ds::cell_key(ds::cell_key_json(cells[0], f.task, *f.solver, f.solver_info, *f.generator,
                                           f.generator_info, 1e-6)),
            before);  // another verification tolerance
}

TEST(BenchCells, FinishedCellsResumeAndStaleOnesRunAgain) {
  Fixture f;
  auto cells =
      ds::plan_cells(f.sweep, {f.task}, f.out, [&](const ds::BenchCell& c) { return f.key_of(c); });
  EXPECT_EQ(f.run(cells), 2);
  for (const auto& c : cells) {
    EXPECT_TRUE(c.done);
    EXPECT_TRUE(std::filesystem::exists(c.dir + "/records.jsonl"));
    EXPECT_FALSE(std::filesystem::exists(c.dir + "/records.jsonl.part"));
    EXPECT_EQ(c.summary.at("cell_key").get<std::string>(), c.key);
    EXPECT_EQ(c.summary.at("samples").get<int>(), 7);
    EXPECT_TRUE(c.summary.at("provenance").contains("git_revision"));
  }
  // A second run of the same plan runs nothing and reads the same records back.
  auto again =
      ds::plan_cells(f.sweep, {f.task}, f.out, [&](const ds::BenchCell& c) { return f.key_of(c); });
  EXPECT_EQ(f.run(again), 0);
  ASSERT_EQ(again[0].records.size(), cells[0].records.size());
  for (std::size_t i = 0; i < again[0].records.size(); ++i)
    EXPECT_EQ(ds::record_json(again[0].records[i]).dump(),
              ds::record_json(cells[0].records[i]).dump());
  // The oracle reference is the same text whether the cells ran now or were read back, and
  // whatever order the records completed in (read back: the file's order).
  EXPECT_EQ(ds::oracle_reference_text(f.task, again), ds::oracle_reference_text(f.task, cells));
  std::reverse(again[0].records.begin(), again[0].records.end());
  EXPECT_EQ(ds::oracle_reference_text(f.task, again), ds::oracle_reference_text(f.task, cells));
  // A changed key, a lost records file or a broken summary: the cell runs again.
  ds::BenchCell stale = again[0];
  stale.done = false;
  stale.key = "another";
  EXPECT_FALSE(ds::load_done_cell(stale));
  std::filesystem::remove(again[1].dir + "/records.jsonl");
  ds::BenchCell lost = again[1];
  lost.done = false;
  EXPECT_FALSE(ds::load_done_cell(lost));
  std::ofstream(again[0].dir + "/summary.json") << "{\"cell_key\": ";
  ds::BenchCell broken = again[0];
  broken.done = false;
  EXPECT_FALSE(ds::load_done_cell(broken));
  auto third =
      ds::plan_cells(f.sweep, {f.task}, f.out, [&](const ds::BenchCell& c) { return f.key_of(c); });
  EXPECT_EQ(f.run(third), 2);
}

TEST(BenchCells, SkippedCellsResumeAsSkipped) {
  Fixture f;
  auto cells =
      ds::plan_cells(f.sweep, {f.task}, f.out, [&](const ds::BenchCell& c) { return f.key_of(c); });
  ds::write_skipped_cell(cells[0], "no reference optimum");
  ds::BenchCell back = cells[0];
  back.done = false;
  back.skipped.clear();
  ASSERT_TRUE(ds::load_done_cell(back));
  EXPECT_EQ(back.skipped, "no reference optimum");
  EXPECT_TRUE(back.records.empty());
}

TEST(BenchCells, TheOracleReferenceHoldsTheVerifiedUniformOptimaOnly) {
  Fixture f;
  f.sweep.generators = {"uniform", "dm"};
  auto cells =
      ds::plan_cells(f.sweep, {f.task}, f.out, [&](const ds::BenchCell& c) { return f.key_of(c); });
  cells.resize(2);  // the uniform cells; the dm cells are not run here
  f.run(cells);
  // The toy solves them all: take two as failed, as a real multi-start would have some.
  ASSERT_GE(cells[0].records.size(), 2u);
  cells[0].records[0].success = cells[0].records[1].success = false;
  int successes = 0;
  for (const auto& c : cells)
    for (const auto& r : c.records) successes += r.success ? 1 : 0;
  ASSERT_GT(successes, 0);
  ASSERT_LT(successes, 14);
  const std::string text = ds::oracle_reference_text(f.task, cells);
  EXPECT_EQ(static_cast<int>(std::count(text.begin(), text.end(), '\n')), successes);
  EXPECT_EQ(text.find("\"success\":false"), std::string::npos);
  // Per covered condition, as many guesses as the other cells gave it: 7 over 3 conditions is
  // 3, 2, 2.
  EXPECT_EQ(ds::oracle_cell_samples(7, 3, {0, 1, 2}), 7);
  EXPECT_EQ(ds::oracle_cell_samples(7, 3, {0, 2}), 5);
  EXPECT_EQ(ds::oracle_cell_samples(7, 3, {}), 0);
}

}  // namespace

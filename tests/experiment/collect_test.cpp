// Collections (diffusolve/experiment/collect.hpp): resume after a stop, shards, refusals. On the
// test plugins toy + solver_toy, solved in process.
#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <string>

#include "diffusolve/experiment/collect.hpp"
#include "diffusolve/journal.hpp"
#include "diffusolve/provenance.hpp"
#include "test_support.hpp"

namespace {

struct Fixture {
  ds::Plugins plugins;
  ds::CollectSettings settings;
  std::string dir;

  explicit Fixture(const std::string& name = "a") {
    ds::PluginChoice c;
    c.task = ds::test::test_plugin_path("libtoy.so");
    c.solver = ds::test::test_plugin_path("libsolver_toy.so");
    plugins = ds::load_plugins(c);
    dir = ::testing::TempDir() + "/ds_collect_test_" + std::to_string(::getpid()) + "_" +
          ::testing::UnitTest::GetInstance()->current_test_info()->name() + "_" + name;
    std::filesystem::remove_all(dir);
    std::filesystem::create_directories(dir);
    settings.conditions = ds::sampled_conditions(*plugins.task, 3, 3);
    settings.guesses = 4;
    settings.seed = 3;
    settings.in_process = true;
    settings.out = dir + "/toy.h5";
  }
  ~Fixture() { std::filesystem::remove_all(dir); }
};

/// job -> (verified, x0 of the solve's final x) of a dataset file.
std::map<std::uint64_t, std::pair<bool, double>> attempts_of(const std::string& path) {
  std::map<std::uint64_t, std::pair<bool, double>> out;
  for (const auto& a : ds::read_dataset(path).attempts) out[a.job] = {a.verified, a.x[0]};
  return out;
}

TEST(Collect, ARunStoppedHalfwayContinuesToTheSameFile) {
  Fixture whole("whole");
  const ds::CollectReport all = ds::collect(whole.plugins, whole.settings);
  EXPECT_TRUE(all.complete);
  EXPECT_EQ(all.new_attempts, 12u);
  EXPECT_EQ(all.attempts, 12u);
  EXPECT_FALSE(std::filesystem::exists(whole.settings.out + ".journal"));

  Fixture f;
  std::atomic<bool> stop{false};
  f.settings.stop = &stop;
  const ds::CollectReport first =
      ds::collect(f.plugins, f.settings, [&](std::size_t done, std::size_t, int) {
        if (done == 5) stop.store(true);
      });
  EXPECT_TRUE(first.interrupted);
  EXPECT_FALSE(first.complete);
  EXPECT_GE(first.new_attempts, 5u);
  EXPECT_LT(first.new_attempts, 12u);
  stop.store(false);
  std::size_t started_with = 0;
  const ds::CollectReport second =
      ds::collect(f.plugins, f.settings, nullptr,
                  [&](const ds::CollectReport& r) { started_with = r.recovered; });
  EXPECT_EQ(started_with, first.new_attempts);
  EXPECT_TRUE(second.complete);
  EXPECT_EQ(second.new_attempts, 12u - first.new_attempts);
  EXPECT_EQ(attempts_of(f.settings.out), attempts_of(whole.settings.out));

  // A rerun of a complete collection solves nothing and leaves the file as it is.
  const std::string sha = ds::sha256_file(f.settings.out);
  const ds::CollectReport third = ds::collect(f.plugins, f.settings);
  EXPECT_EQ(third.new_attempts, 0u);
  EXPECT_EQ(third.recovered, 12u);
  EXPECT_EQ(ds::sha256_file(f.settings.out), sha);
}

// Interleaved rounds: a stopped collection has covered every condition; resumed condition by
// condition, it ends with the same attempts as a collection that never interleaved.
TEST(Collect, InterleavedRoundsCoverEveryConditionAndGiveTheSameAttempts) {
  Fixture whole("whole");
  ds::collect(whole.plugins, whole.settings);
  Fixture f;
  f.settings.interleave = 1;
  std::atomic<bool> stop{false};
  f.settings.stop = &stop;
  ds::collect(f.plugins, f.settings, [&](std::size_t done, std::size_t, int) {
    if (done == 3) stop.store(true);
  });
  std::set<int> covered;
  for (const auto& a : ds::read_dataset(f.settings.out).attempts) covered.insert(a.condition);
  EXPECT_EQ(covered.size(), 3u);  // one guess of each of the 3 conditions
  stop.store(false);
  f.settings.interleave = 0;
  const ds::CollectReport rest = ds::collect(f.plugins, f.settings);
  EXPECT_TRUE(rest.complete);
  EXPECT_EQ(attempts_of(f.settings.out), attempts_of(whole.settings.out));
  f.settings.interleave = -1;
  EXPECT_THROW(ds::check(f.settings), ds::InvalidInput);
}

TEST(Collect, AttemptsOnlyInTheJournalAreAdopted) {
  // A run killed before its checkpoint leaves its attempts in FILE.journal only.
  Fixture whole("whole");
  const ds::CollectReport all = ds::collect(whole.plugins, whole.settings);
  const ds::Dataset done = ds::read_dataset(whole.settings.out);
  Fixture f;
  {
    std::vector<ds::Attempt> none;
    ds::AttemptJournal journal(f.settings.out + ".journal", all.key,
                               f.plugins.task->num_variables(), &none);
    for (std::size_t i = 0; i < 5; ++i) journal.append(done.attempts[i]);
    journal.sync();
  }
  // A checkpoint cut short by SIGKILL leaves its temporary file: removed when its writer is gone.
  std::ofstream(f.settings.out + ".rank0-of-2.tmp-999999999") << "partial";
  const std::string live = f.settings.out + ".rank1-of-2.tmp-" + std::to_string(::getpid());
  std::ofstream(live) << "being written";
  const ds::CollectReport r = ds::collect(f.plugins, f.settings);
  EXPECT_FALSE(std::filesystem::exists(f.settings.out + ".rank0-of-2.tmp-999999999"));
  EXPECT_TRUE(std::filesystem::exists(live));  // its writer (this process) is alive
  std::filesystem::remove(live);
  EXPECT_EQ(r.recovered, 5u);
  EXPECT_EQ(r.new_attempts, 7u);
  EXPECT_TRUE(r.complete);
  EXPECT_EQ(attempts_of(f.settings.out), attempts_of(whole.settings.out));
  EXPECT_FALSE(std::filesystem::exists(f.settings.out + ".journal"));
}

TEST(Collect, ShardsSplitTheJobsAndMergeToTheWholeRun) {
  Fixture whole("whole");
  ds::collect(whole.plugins, whole.settings);
  Fixture f;
  std::map<std::uint64_t, std::pair<bool, double>> merged;
  for (int i = 0; i < 2; ++i) {
    ds::CollectSettings s = f.settings;
    s.shard = {i, 2};
    s.out = f.dir + "/shard" + std::to_string(i) + ".h5";
    const ds::CollectReport r = ds::collect(f.plugins, s);
    EXPECT_EQ(r.share_jobs, 6u);
    EXPECT_TRUE(r.complete);
    for (const auto& [job, v] : attempts_of(s.out)) {
      EXPECT_EQ(static_cast<int>(job % 2), i);
      merged[job] = v;
    }
  }
  EXPECT_EQ(merged, attempts_of(whole.settings.out));
}

TEST(Collect, AnotherCollectionOnTheSameFileIsRefused) {
  Fixture f;
  ds::collect(f.plugins, f.settings);
  ds::CollectSettings other = f.settings;
  other.seed = 4;
  try {
    ds::collect(f.plugins, other);
    FAIL() << "another collection was appended";
  } catch (const ds::InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("holds a different collection"), std::string::npos)
        << e.what();
    // It says what differs.
    EXPECT_NE(std::string(e.what()).find("seed 3 there, 4 here"), std::string::npos) << e.what();
  }
  other = f.settings;
  other.guesses = 5;
  try {
    ds::collect(f.plugins, other);
    FAIL() << "another collection was appended";
  } catch (const ds::InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("guesses per condition 4 there, 5 here"),
              std::string::npos)
        << e.what();
  }
  other = f.settings;
  other.guesses = 0;
  EXPECT_THROW(ds::check(other), ds::InvalidInput);
  EXPECT_THROW(ds::parse_shard("2/2"), ds::InvalidInput);
  EXPECT_THROW(ds::parse_shard("1"), ds::InvalidInput);
  EXPECT_EQ(ds::parse_shard("1/4").index, 1);
  EXPECT_EQ(ds::parse_shard("").count, 1);
}

// A mixture's guesses are solved with their own proposer's start hint: the toy solver reports
// the hint it was given as its iteration count (0 unknown, uniform; 1 near-optimal, toy_near).
TEST(Collect, AMixtureSolvesEachGuessWithItsProposersHint) {
  Fixture f;
  ds::PluginChoice c;
  c.task = ds::test::test_plugin_path("libtoy.so");
  c.solver = ds::test::test_plugin_path("libsolver_toy.so");
  c.solver_options = {"report_hint=1"};
  c.generator = "uniform:0.5," + ds::test::test_plugin_path("libgenerator_toy_near.so") + ":0.5";
  f.plugins = ds::load_plugins(c);
  for (const bool in_process : {true, false}) {  // in this process, then in worker processes
    f.settings.in_process = in_process;
    f.settings.workers = 2;
    f.settings.out = f.dir + (in_process ? "/in.h5" : "/workers.h5");
    ds::collect(f.plugins, f.settings);
    const ds::Dataset d = ds::read_dataset(f.settings.out);
    ASSERT_EQ(d.attempts.size(), 12u);
    std::set<int> proposers;
    for (const auto& a : d.attempts) {
      proposers.insert(a.proposer);
      EXPECT_EQ(a.iterations, a.proposer)
          << "job " << a.job << " proposed by " << int(a.proposer) << ", in process " << in_process;
    }
    EXPECT_EQ(proposers, (std::set<int>{0, 1}));
  }
}

TEST(Collect, SampledConditionsAreAFunctionOfTheSeed) {
  Fixture f;
  const auto a = ds::sampled_conditions(*f.plugins.task, 7, 4);
  const auto b = ds::sampled_conditions(*f.plugins.task, 7, 4);
  const auto c = ds::sampled_conditions(*f.plugins.task, 8, 4);
  ASSERT_EQ(a.size(), 4u);
  for (std::size_t i = 0; i < a.size(); ++i) EXPECT_EQ(a[i], b[i]);
  EXPECT_NE(a[0], c[0]);
}

}  // namespace

// Mixtures of generators (diffusolve/experiment/mixture.hpp).
#include <gtest/gtest.h>

#include <numeric>
#include <string>

#include "diffusolve/experiment.hpp"
#include "diffusolve/experiment/mixture.hpp"
#include "diffusolve/loader.hpp"
#include "test_support.hpp"

namespace {

TEST(Mixture, SpecsAreParsedAndNormalised) {
  EXPECT_FALSE(ds::is_mixture_spec("uniform"));
  EXPECT_TRUE(ds::is_mixture_spec("uniform:0.3,dm:0.7"));
  EXPECT_TRUE(ds::is_mixture_spec("uniform,dm"));
  const auto parts = ds::parse_mixture_spec("uniform:1,dm:3");
  ASSERT_EQ(parts.size(), 2u);
  EXPECT_EQ(parts[0].first, "uniform");
  EXPECT_DOUBLE_EQ(parts[0].second, 0.25);
  EXPECT_DOUBLE_EQ(parts[1].second, 0.75);
  for (const char* bad :
       {"uniform:0", "uniform:-1,dm", "uniform:x", ":1", "uniform,uniform", "uniform:nan"})
    EXPECT_THROW(ds::parse_mixture_spec(bad), ds::InvalidInput) << bad;
}

TEST(Mixture, EveryGuessHasOneComponentWhateverTheCount) {
  ds::MixtureGenerator mix("uniform:0.3,perturbed:0.7");
  ASSERT_EQ(mix.components().size(), 2u);
  for (int count : {0, 1, 7, 10, 64}) {
    const std::vector<int> alloc = mix.allocation(count);
    EXPECT_EQ(std::accumulate(alloc.begin(), alloc.end(), 0), count) << count;
    std::vector<int> seen(2, 0);
    for (int row = 0; row < count; ++row)
      ++seen[static_cast<std::size_t>(mix.component_of(count, row))];
    EXPECT_EQ(seen, alloc) << count;
  }
  EXPECT_EQ(mix.allocation(10), (std::vector<int>{3, 7}));
  // The components' options are the mixture's, prefixed by the component's name.
  EXPECT_TRUE(mix.options().has("perturbed.sigma"));
  EXPECT_THROW(ds::MixtureGenerator("uniform:1,no-such-generator:1"), ds::PluginError);
}

// run_experiment (dsrun run; bench plans its cells the same way) solves each guess with its own
// component's start hint: the toy solver reports the hint it was given as its iteration count
// (0 unknown: uniform; 1 near-optimal: toy_near).
TEST(Mixture, ARunSolvesEachGuessWithItsProposersHint) {
  auto task = ds::load_task(ds::test::test_plugin_path("libtoy.so"));
  auto solver = ds::load_solver(ds::test::test_plugin_path("libsolver_toy.so"));
  solver->set_option("report_hint", "1");
  ds::MixtureGenerator mix("uniform:0.5," + ds::test::test_plugin_path("libgenerator_toy_near.so") +
                           ":0.5");
  EXPECT_EQ(mix.hint(), ds::StartHint::kUnknown);
  EXPECT_EQ(mix.hint_of_row(4, 0), ds::StartHint::kUnknown);
  EXPECT_EQ(mix.hint_of_row(4, 3), ds::StartHint::kNearOptimal);
  for (const bool in_process : {true, false}) {
    ds::ExperimentRequest req;
    req.conditions = task->test_conditions();
    req.samples = 4 * static_cast<int>(req.conditions.size());
    req.pool.workers = 2;
    req.pool.in_process = in_process;
    const ds::ExperimentResult r = ds::run_experiment(*task, mix, *solver, req, nullptr);
    int near = 0;
    for (const auto& rec : r.records) {
      const int expected = rec.sample < 2 ? 0 : 1;  // rows 0-1 uniform, 2-3 toy_near
      EXPECT_EQ(rec.job.result.iterations, expected) << "condition " << rec.condition << " guess "
                                                     << rec.sample << ", in process " << in_process;
      near += expected;
    }
    EXPECT_EQ(near, 2 * static_cast<int>(req.conditions.size()));
  }
}

}  // namespace

// Mixtures of generators (diffusolve/experiment/mixture.hpp).
#include <gtest/gtest.h>

#include <numeric>
#include <string>

#include "diffusolve/experiment/mixture.hpp"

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

}  // namespace

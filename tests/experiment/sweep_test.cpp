// Sweep files (diffusolve/experiment/sweep.hpp): defaults, both formats, overrides, refusals.
#include <gtest/gtest.h>

#include <string>

#include "diffusolve/experiment/sweep.hpp"

namespace {

std::string error_of(const std::string& text, const std::string& format) {
  try {
    ds::parse_sweep_text(text, format, "test.sweep");
  } catch (const ds::InvalidInput& e) {
    return e.what();
  }
  return "";
}

TEST(Sweep, AnEmptyFileIsTheBuiltInDefaults) {
  const ds::Sweep s = ds::parse_sweep_text("", "toml", "empty.toml");
  const ds::Sweep d;
  EXPECT_EQ(s.tasks, d.tasks);
  EXPECT_EQ(s.generators, d.generators);
  EXPECT_EQ(s.solvers, d.solvers);
  EXPECT_EQ(s.samples, d.samples);
  EXPECT_EQ(s.seeds, d.seeds);
  EXPECT_TRUE(s.oracle);
  EXPECT_EQ(s.source, "empty.toml");
  EXPECT_LT(s.time_limit_for("two_car"), 0);  // the task's protocol limit
}

TEST(Sweep, TomlAndJsonReadTheSameSweep) {
  const std::string toml = R"(
tasks = ["two_car", "cr3bp"]
generators = ["uniform", "dm"]
samples = 20
seeds = 2
first_seed = 5
oracle = false
time_limit = 3.5
[per_task.cr3bp]
samples = 4
time_limit = 60
[solver_options.ipopt]
hessian_approximation = "exact"
[baseline_solvers.ipopt-lbfgs]
solver = "ipopt"
tasks = ["two_car"]
options = { hessian_approximation = "limited-memory" }
)";
  const std::string json = R"({"tasks": ["two_car", "cr3bp"], "generators": ["uniform", "dm"],
    "samples": 20, "seeds": 2, "first_seed": 5, "oracle": false, "time_limit": 3.5,
    "per_task": {"cr3bp": {"samples": 4, "time_limit": 60}},
    "solver_options": {"ipopt": {"hessian_approximation": "exact"}},
    "baseline_solvers": {"ipopt-lbfgs": {"solver": "ipopt", "tasks": ["two_car"],
                         "options": {"hessian_approximation": "limited-memory"}}}})";
  ds::Sweep a = ds::parse_sweep_text(toml, "toml", "a.toml");
  ds::Sweep b = ds::parse_sweep_text(json, "json", "b.json");
  a.source = b.source = "";
  EXPECT_EQ(a.to_json(), b.to_json());
  EXPECT_EQ(a.samples_for("two_car"), 20);
  EXPECT_EQ(a.samples_for("cr3bp"), 4);
  EXPECT_DOUBLE_EQ(a.time_limit_for("two_car"), 3.5);
  EXPECT_DOUBLE_EQ(a.time_limit_for("cr3bp"), 60.0);
  EXPECT_EQ(a.seed_list(), (std::vector<std::uint64_t>{5, 6}));
  ASSERT_EQ(a.baseline_solvers.size(), 1u);
  EXPECT_TRUE(a.baseline_solvers[0].applies_to("two_car"));
  EXPECT_FALSE(a.baseline_solvers[0].applies_to("cr3bp"));
  EXPECT_EQ(a.baseline_solvers[0].options.at("hessian_approximation"), "limited-memory");
  EXPECT_EQ(a.solver_options.at("ipopt").at("hessian_approximation"), "exact");
}

TEST(Sweep, RefusalsNameTheSourceAndTheKey) {
  std::string m = error_of("sample = 3", "toml");
  EXPECT_NE(m.find("test.sweep"), std::string::npos) << m;
  EXPECT_NE(m.find("'sample'"), std::string::npos) << m;
  m = error_of(R"({"samples": 0})", "json");
  EXPECT_NE(m.find("'samples'"), std::string::npos) << m;
  m = error_of(R"({"sweep_version": 2})", "json");
  EXPECT_NE(m.find("sweep version 1"), std::string::npos) << m;
  m = error_of(R"({"generators": ["uniform", "oracle"]})", "json");
  EXPECT_NE(m.find("oracle"), std::string::npos) << m;
  m = error_of(R"({"per_task": {"two_car": {"seeds": 2}}})", "json");
  EXPECT_NE(m.find("per_task.two_car.seeds"), std::string::npos) << m;
  m = error_of(R"({"baseline_solvers": {"x": {"tasks": ["two_car"]}}})", "json");
  EXPECT_NE(m.find("needs a 'solver'"), std::string::npos) << m;
  EXPECT_FALSE(error_of("tasks = [", "toml").empty());
  EXPECT_FALSE(error_of("{", "json").empty());
  EXPECT_FALSE(error_of("when = 1979-05-27", "toml").empty());
}

TEST(Sweep, TheShippedSweepsLoad) {
  for (const char* name : {"default", "quick"}) {
    const ds::Sweep s = ds::load_sweep(name);
    EXPECT_FALSE(s.tasks.empty()) << name;
    EXPECT_GE(s.samples, 1) << name;
  }
  EXPECT_THROW(ds::load_sweep("no-such-sweep"), ds::InvalidInput);
}

}  // namespace

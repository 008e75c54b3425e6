// The Task base: the default condition distribution (uniform in the box, rejection by the
// task's ConditionRules), check_condition with those rules, and capabilities detected from the
// interfaces a task derives from, in process and across dlopen.
#include <gtest/gtest.h>

#include <string>

#include "diffusolve/loader.hpp"
#include "diffusolve/task.hpp"
#include "test_support.hpp"

namespace {

ds::TaskSpec box_spec(const std::string& name) {
  ds::TaskSpec s;
  s.name = name;
  s.num_variables = 1;
  s.num_conditions = 2;
  s.lower = ds::Vec::Constant(1, -1.0);
  s.upper = ds::Vec::Constant(1, 1.0);
  s.condition_lower = (ds::Vec(2) << 0.0, 10.0).finished();
  s.condition_upper = (ds::Vec(2) << 1.0, 20.0).finished();
  return s;
}

/// The NLP alone: no capability.
class Plain : public ds::Task {
 public:
  explicit Plain(const std::string& name = "plain") : spec_(box_spec(name)) {}
  const ds::TaskSpec& spec() const override { return spec_; }
  double objective(const ds::Vec& x, const ds::Vec&) const override { return x[0]; }
  double objective_gradient(const ds::Vec& x, const ds::Vec&, ds::Vec& g) const override {
    g = ds::Vec::Ones(1);
    return x[0];
  }
  void constraints(const ds::Vec&, const ds::Vec&, ds::Vec& g, ds::Vec& h) const override {
    g.resize(0);
    h.resize(0);
  }
  void constraint_jacobian(const ds::Vec&, const ds::Vec&, ds::Vec& g, ds::Vec& h,
                           ds::RowMat& jac) const override {
    g.resize(0);
    h.resize(0);
    jac.resize(0, 1);
  }

 private:
  ds::TaskSpec spec_;
};

/// With a rollout and rules: y0 must be below 0.5.
class Ruled final : public Plain, public ds::Rollout, public ds::ConditionRules {
 public:
  Ruled() : Plain("ruled") {}
  ds::Trajectory rollout(const ds::Vec& x, const ds::Vec&) const override {
    ds::Trajectory t;
    t.state_names = {"x"};
    t.states = ds::Mat::Constant(1, 1, x[0]);
    return t;
  }
  std::string condition_violation(const ds::Vec& y) const override {
    return y[0] < 0.5 ? "" : "y0 = " + std::to_string(y[0]) + ", expected < 0.5";
  }
};

TEST(Task, ConditionsAreUniformInTheBoxByDefault) {
  const Plain t;
  ds::Rng a(3), b(3);
  for (int i = 0; i < 50; ++i) {
    const ds::Vec y = t.sample_condition(a);
    // The same draws, in order, as a uniform sampler written by hand.
    EXPECT_EQ(y[0], b.uniform(0.0, 1.0));
    EXPECT_EQ(y[1], b.uniform(10.0, 20.0));
    EXPECT_NO_THROW(t.check_condition(y));
  }
}

TEST(Task, ConditionRulesAreSampledAroundAndChecked) {
  const Ruled t;
  ds::Rng rng(5);
  for (int i = 0; i < 50; ++i) EXPECT_LT(t.sample_condition(rng)[0], 0.5);
  try {
    t.check_condition((ds::Vec(2) << 0.7, 15.0).finished());
    FAIL() << "a condition the rules refuse was accepted";
  } catch (const ds::InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("task 'ruled' is invalid: y0 = 0.7"), std::string::npos)
        << e.what();
  }
  EXPECT_THROW(t.check_condition((ds::Vec(2) << 0.2, 25.0).finished()), ds::InvalidInput);  // box
  EXPECT_NO_THROW(t.check_condition((ds::Vec(2) << 0.2, 15.0).finished()));
}

TEST(Task, CapabilitiesAreDetected) {
  const Plain plain;
  const Ruled ruled;
  EXPECT_TRUE(plain.capabilities().names().empty());
  EXPECT_EQ(ds::capability<ds::Rollout>(plain), nullptr);
  EXPECT_EQ(plain.rollout(ds::Vec::Zero(1), ds::Vec::Zero(2)).states.size(), 0);
  EXPECT_TRUE(plain.diagnostics(ds::Vec::Zero(1), ds::Vec::Zero(2)).empty());
  EXPECT_EQ(ruled.capabilities().names(), (std::vector<std::string>{"rollout", "condition_rules"}));
  const ds::Task& as_task = ruled;
  EXPECT_EQ(as_task.rollout(ds::Vec::Constant(1, 0.25), ds::Vec::Zero(2)).states(0, 0), 0.25);
}

TEST(Task, NoCapabilityIsDetectedInAPluginWithout) {
  const auto toy = ds::load_task(ds::test::test_plugin_path("libtoy.so"));
  // An AutoDiffTask: exact Hessians, nothing else.
  EXPECT_EQ(toy->capabilities().names(), (std::vector<std::string>{"exact_hessian"}));
  EXPECT_EQ(ds::capability<ds::Rollout>(*toy), nullptr);
}

}  // namespace

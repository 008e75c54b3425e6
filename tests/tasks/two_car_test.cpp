// two_car task and uniform generator: hand-checked dynamics and constraints, sampler guarantees,
// the substeps option, diagnostics, and the generator's determinism.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <limits>
#include <map>
#include <string>
#include <vector>

#include "diffusolve/autodiff_task.hpp"
#include "diffusolve/loader.hpp"
#include "test_support.hpp"

namespace {

constexpr int kSteps = 20;
constexpr int kN = 81;

using ds::test::plugin_path;
using ds::test::random_point;

std::shared_ptr<ds::Task> load_two_car() {
  return ds::load_task(plugin_path("libtwo_car.so"));
}

/// x with final time tf and per-interval controls (a1, omega1, a2, omega2) = u(i).
ds::Vec make_x(double tf, const std::function<std::array<double, 4>(int)>& u) {
  ds::Vec x(kN);
  x[0] = tf;
  for (int i = 0; i < kSteps; ++i) {
    const std::array<double, 4> ui = u(i);
    for (int j = 0; j < 4; ++j) x[1 + 4 * i + j] = ui[j];
  }
  return x;
}

ds::Vec make_y(double ox1, double oy1, double ox2, double oy2, double r1, double r2) {
  ds::Vec y(6);
  y << ox1, oy1, ox2, oy2, r1, r2;
  return y;
}

/// Reference: the classical RK4 tableau on the full 8-dimensional state, written plainly, and
/// the constraints in the documented order.
ds::Vec reference_constraints(const ds::Vec& x, const ds::Vec& y, int substeps) {
  using State = std::array<double, 8>;  // px1, py1, v1, th1, px2, py2, v2, th2
  auto f = [](const State& s, const std::array<double, 4>& u) {
    State d{};
    for (int c = 0; c < 2; ++c) {
      const int o = 4 * c;
      d[o + 0] = s[o + 2] * std::cos(s[o + 3]);
      d[o + 1] = s[o + 2] * std::sin(s[o + 3]);
      d[o + 2] = u[2 * c];
      d[o + 3] = u[2 * c + 1];
    }
    return d;
  };
  auto axpy = [](const State& s, double a, const State& k) {
    State r;
    for (int i = 0; i < 8; ++i) r[i] = s[i] + a * k[i];
    return r;
  };
  const int points = kSteps * substeps;
  ds::Vec g(2 + 7 * points);
  State s = {0, 10, 0, 0, 10, 10, 0, 0};
  const double h = x[0] / points;
  int p = 0;
  for (int i = 0; i < kSteps; ++i) {
    const std::array<double, 4> u = {x[1 + 4 * i], x[2 + 4 * i], x[3 + 4 * i], x[4 + 4 * i]};
    for (int j = 0; j < substeps; ++j, ++p) {
      const State k1 = f(s, u), k2 = f(axpy(s, h / 2, k1), u), k3 = f(axpy(s, h / 2, k2), u),
                  k4 = f(axpy(s, h, k3), u);
      for (int q = 0; q < 8; ++q) s[q] += h / 6 * (k1[q] + 2 * k2[q] + 2 * k3[q] + k4[q]);
      for (int c = 0; c < 2; ++c) {
        for (int o = 0; o < 2; ++o) {
          const double dx = s[4 * c] - y[2 * o], dy = s[4 * c + 1] - y[2 * o + 1];
          g[2 + 4 * p + 2 * c + o] = std::pow(y[4 + o] + 0.2, 2) - (dx * dx + dy * dy);
        }
        g[2 + 5 * points + 2 * p + c] = s[4 * c + 2] * s[4 * c + 2] - 4.0;
      }
      g[2 + 4 * points + p] = 0.16 - (std::pow(s[0] - s[4], 2) + std::pow(s[1] - s[5], 2));
    }
  }
  g[0] = std::pow(s[0] - 10, 2) + std::pow(s[1] - 0, 2) - 0.04;
  g[1] = std::pow(s[4] - 0, 2) + std::pow(s[5] - 0, 2) - 0.04;
  return g;
}

/// Max over the rows of g of |jac - central FD| / tolerance (<= 1 passes).
double jacobian_fd_ratio(const ds::Task& t, const ds::Vec& x, const ds::Vec& y) {
  ds::Vec g, h;
  ds::RowMat jac;
  t.constraint_jacobian(x, y, g, h, jac);
  return ds::test::jacobian_fd_ratio(t, x, y, jac, g, [](int, int, double) {});
}

class TwoCarTest : public ::testing::Test {
 protected:
  void SetUp() override { task_ = load_two_car(); }
  std::shared_ptr<ds::Task> task_;
};

TEST_F(TwoCarTest, SpecMatchesTheDefinition) {
  const ds::Task& t = *task_;
  EXPECT_EQ(t.name(), "two_car");
  // Detected across dlopen, from the capability interfaces the plugin's class derives from.
  EXPECT_EQ(t.capabilities().names(),
            (std::vector<std::string>{"rollout", "scene", "diagnostics", "condition_rules",
                                      "exact_hessian", "sequence_layout"}));
  EXPECT_EQ(t.num_variables(), 81);
  EXPECT_EQ(t.num_conditions(), 6);
  EXPECT_EQ(t.num_inequalities(), 142);
  EXPECT_EQ(t.num_equalities(), 0);
  EXPECT_EQ(t.lower_bounds()[0], 5.0);
  EXPECT_EQ(t.upper_bounds()[0], 20.0);
  for (int i = 1; i < kN; ++i) {
    EXPECT_EQ(t.lower_bounds()[i], -1.0);
    EXPECT_EQ(t.upper_bounds()[i], 1.0);
  }
  const auto& vn = t.spec().variable_names;
  ASSERT_EQ(vn.size(), 81u);
  EXPECT_EQ(vn[0], "t_f");
  EXPECT_EQ(vn[1], "a1_0");
  EXPECT_EQ(vn[2], "omega1_0");
  EXPECT_EQ(vn[3], "a2_0");
  EXPECT_EQ(vn[4], "omega2_0");
  EXPECT_EQ(vn[80], "omega2_19");
  EXPECT_EQ(t.spec().condition_names,
            (std::vector<std::string>{"ox1", "oy1", "ox2", "oy2", "r1", "r2"}));
  EXPECT_EQ(t.spec().protocol_conditions, 20);
  EXPECT_EQ(t.spec().objective_threshold, 12.0);
  const ds::Vec x = make_x(7.5, [](int) { return std::array<double, 4>{0.3, -0.2, 0.1, 0.4}; });
  EXPECT_EQ(t.objective(x, make_y(3, 5, 7, 5, 1, 1)), 7.5);
}

// Constant acceleration along the heading from rest: RK4 integrates the quadratic exactly.
TEST_F(TwoCarTest, StraightLineFromRestIsExact) {
  const ds::Task& t = *task_;
  const ds::Vec x = make_x(10.0, [](int) { return std::array<double, 4>{1, 0, -1, 0}; });
  const ds::Vec y = make_y(3, 5, 7, 5, 1, 1);
  const ds::Trajectory tr = t.rollout(x, y);
  ASSERT_EQ(tr.states.rows(), 201);
  ASSERT_EQ(tr.states.cols(), 8);
  ASSERT_EQ(tr.times.size(), 201);
  EXPECT_EQ(tr.state_names[0], "car1.px");
  EXPECT_EQ(tr.state_names[7], "car2.theta");
  for (int k = 0; k <= 200; ++k) {
    const double tk = 10.0 * k / 200;
    EXPECT_NEAR(tr.times[k], tk, 1e-12);
    EXPECT_NEAR(tr.states(k, 0), tk * tk / 2, 1e-10) << k;         // car1.px
    EXPECT_NEAR(tr.states(k, 1), 10.0, 1e-12);                     // car1.py
    EXPECT_NEAR(tr.states(k, 2), tk, 1e-12);                       // car1.v
    EXPECT_NEAR(tr.states(k, 3), 0.0, 1e-12);                      // car1.theta
    EXPECT_NEAR(tr.states(k, 4), 10.0 - tk * tk / 2, 1e-10) << k;  // car2.px
    EXPECT_NEAR(tr.states(k, 5), 10.0, 1e-12);
    EXPECT_NEAR(tr.states(k, 6), -tk, 1e-12);
  }

  // Constraints (one RK4 step per interval, dt = 0.5), also exact: p1 = (t^2/2, 10),
  // p2 = (10 - t^2/2, 10), v1 = t, v2 = -t at t = s / 2.
  ds::Vec g, h;
  t.constraints(x, y, g, h);
  ASSERT_EQ(g.size(), 142);
  EXPECT_EQ(h.size(), 0);
  EXPECT_NEAR(g[0], 1699.96, 1e-9);  // (50 - 10)^2 + 10^2 - 0.04
  EXPECT_NEAR(g[1], 1699.96, 1e-9);  // (-40 - 0)^2 + 10^2 - 0.04
  // Step s = 4 (t = 2, point index 3): p1 = (2, 10), p2 = (8, 10), |v| = 2.
  EXPECT_NEAR(g[2 + 12 + 0], 1.44 - 26.0, 1e-10);  // car 1 vs obstacle 1 at (3, 5)
  EXPECT_NEAR(g[2 + 12 + 1], 1.44 - 50.0, 1e-10);  // car 1 vs obstacle 2 at (7, 5)
  EXPECT_NEAR(g[2 + 12 + 2], 1.44 - 50.0, 1e-10);  // car 2 vs obstacle 1
  EXPECT_NEAR(g[2 + 12 + 3], 1.44 - 26.0, 1e-10);  // car 2 vs obstacle 2
  EXPECT_NEAR(g[82 + 3], 0.16 - 36.0, 1e-10);      // car-car
  EXPECT_NEAR(g[102 + 6], 0.0, 1e-12);             // speed car 1: 2^2 - 4
  EXPECT_NEAR(g[102 + 7], 0.0, 1e-12);             // speed car 2
  for (int s = 1; s <= 20; ++s) {
    const double ts = 0.5 * s, p1 = ts * ts / 2, p2 = 10 - ts * ts / 2;
    const int p = s - 1;
    EXPECT_NEAR(g[2 + 4 * p + 0], 1.44 - ((p1 - 3) * (p1 - 3) + 25), 1e-9) << s;
    EXPECT_NEAR(g[2 + 4 * p + 3], 1.44 - ((p2 - 7) * (p2 - 7) + 25), 1e-9) << s;
    EXPECT_NEAR(g[82 + p], 0.16 - (p1 - p2) * (p1 - p2), 1e-9) << s;
    EXPECT_NEAR(g[102 + 2 * p], ts * ts - 4, 1e-10) << s;
    EXPECT_NEAR(g[102 + 2 * p + 1], ts * ts - 4, 1e-10) << s;
  }
}

// Turning on the spot: v stays 0, theta = omega t exactly.
TEST_F(TwoCarTest, TurningAtRestIsExact) {
  const ds::Task& t = *task_;
  const ds::Vec x = make_x(8.0, [](int) { return std::array<double, 4>{0, 1, 0, -0.5}; });
  const ds::Trajectory tr = t.rollout(x, make_y(3, 5, 7, 5, 1, 1));
  const int last = static_cast<int>(tr.times.size()) - 1;
  EXPECT_NEAR(tr.states(last, 0), 0.0, 1e-12);
  EXPECT_NEAR(tr.states(last, 1), 10.0, 1e-12);
  EXPECT_NEAR(tr.states(last, 3), 8.0, 1e-12);
  EXPECT_NEAR(tr.states(last, 4), 10.0, 1e-12);
  EXPECT_NEAR(tr.states(last, 7), -4.0, 1e-12);
}

// Accelerate for 5 s along +x, then drive a circle of radius v / omega = 5: closed form.
TEST_F(TwoCarTest, CircleMatchesClosedForm) {
  const ds::Task& t = *task_;
  const ds::Vec x = make_x(10.0, [](int i) {
    return i < 10 ? std::array<double, 4>{1, 0, 0, 0} : std::array<double, 4>{0, 1, 0, 0};
  });
  const ds::Trajectory tr = t.rollout(x, make_y(3, 5, 7, 5, 1, 1));
  for (int k = 100; k <= 200; k += 10) {
    const double tau = tr.times[k] - 5.0;
    EXPECT_NEAR(tr.states(k, 0), 12.5 + 5 * std::sin(tau), 1e-5) << k;
    EXPECT_NEAR(tr.states(k, 1), 10 + 5 * (1 - std::cos(tau)), 1e-5) << k;
    EXPECT_NEAR(tr.states(k, 2), 5.0, 1e-12);
    EXPECT_NEAR(tr.states(k, 3), tau, 1e-12);
  }
}

// The implementation's simplified RK4 equals the classical tableau, in the documented order.
TEST_F(TwoCarTest, ConstraintsMatchClassicalRk4Reference) {
  ds::Rng rng(3);
  for (int substeps : {1, 3}) {
    task_->set_option("substeps", std::to_string(substeps));
    for (int trial = 0; trial < 5; ++trial) {
      const ds::Vec y = task_->sample_condition(rng);
      const ds::Vec x = random_point(*task_, rng);
      ds::Vec g, h;
      task_->constraints(x, y, g, h);
      const ds::Vec ref = reference_constraints(x, y, substeps);
      ASSERT_EQ(g.size(), ref.size());
      for (int r = 0; r < g.size(); ++r)
        EXPECT_NEAR(g[r], ref[r], 1e-10 * (1 + std::abs(ref[r]))) << "row " << r;
    }
  }
}

TEST_F(TwoCarTest, SamplerGuarantees) {
  ds::Rng rng(99);
  const std::array<std::array<double, 2>, 4> pts = {{{0, 10}, {10, 0}, {10, 10}, {0, 0}}};
  for (int i = 0; i < 2000; ++i) {
    const ds::Vec y = task_->sample_condition(rng);
    ASSERT_EQ(y.size(), 6);
    for (int j = 0; j < 4; ++j) {
      EXPECT_GE(y[j], 2.0);
      EXPECT_LE(y[j], 8.0);
    }
    for (int j = 4; j < 6; ++j) {
      EXPECT_GE(y[j], 0.5);
      EXPECT_LE(y[j], 1.5);
    }
    EXPECT_GE(std::hypot(y[0] - y[2], y[1] - y[3]), y[4] + y[5]) << "obstacles overlap";
    for (int o = 0; o < 2; ++o)
      for (const auto& p : pts)
        EXPECT_GE(std::hypot(y[2 * o] - p[0], y[2 * o + 1] - p[1]), y[4 + o] + 0.4);
    EXPECT_NO_THROW(task_->check_condition(y));
  }
}

TEST_F(TwoCarTest, CheckConditionRejectsOverlappingObstacles) {
  EXPECT_NO_THROW(task_->check_condition(make_y(3, 5, 7, 5, 1, 1)));
  EXPECT_NO_THROW(task_->check_condition(make_y(3, 5, 5, 5, 1, 1)));  // touching is allowed
  try {
    task_->check_condition(make_y(5, 5, 5.5, 5, 1, 1));
    FAIL() << "overlapping obstacles accepted";
  } catch (const ds::InvalidInput& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("two_car"), std::string::npos) << msg;
    EXPECT_NE(msg.find("overlap"), std::string::npos) << msg;
    EXPECT_NE(msg.find("r1 + r2 = 2"), std::string::npos) << msg;
  }
  EXPECT_THROW(task_->check_condition(make_y(1, 5, 7, 5, 1, 1)), ds::InvalidInput);  // box
}

TEST_F(TwoCarTest, SubstepsOptionEnforcesConstraintsAtSubsteps) {
  ds::Rng rng(17);
  const ds::Vec y = task_->sample_condition(rng);
  const ds::Vec x = random_point(*task_, rng);
  task_->set_option("substeps", "3");
  EXPECT_EQ(task_->num_inequalities(), 2 + 140 * 3);
  ds::Vec g, h;
  task_->constraints(x, y, g, h);
  EXPECT_EQ(g.size(), 422);
  EXPECT_LE(jacobian_fd_ratio(*task_, x, y), 1.0);
  EXPECT_THROW(task_->set_option("substeps", "0"), ds::InvalidInput);
  task_->set_option("substeps", "1");
  EXPECT_EQ(task_->num_inequalities(), 142);
  EXPECT_LE(jacobian_fd_ratio(*task_, x, y), 1.0);
}

TEST_F(TwoCarTest, DiagnosticsReportInterstepClearance) {
  const ds::Vec y = make_y(3, 5, 7, 5, 1, 1);
  // Standing still: the cars stay at their starts.
  const ds::Vec still = make_x(10.0, [](int) { return std::array<double, 4>{0, 0, 0, 0}; });
  std::map<std::string, double> d = task_->diagnostics(still, y);
  ASSERT_EQ(d.count("interstep_min_obstacle_margin"), 1u);
  ASSERT_EQ(d.count("interstep_min_car_margin"), 1u);
  ASSERT_EQ(d.count("interstep_clear"), 1u);
  EXPECT_NEAR(d["interstep_min_obstacle_margin"], std::hypot(3.0, 5.0) - 1.2, 1e-12);
  EXPECT_NEAR(d["interstep_min_car_margin"], 10.0 - 0.4, 1e-12);
  EXPECT_EQ(d["interstep_clear"], 1.0);
  // Head-on along y = 10: they pass through each other between sample points.
  const ds::Vec x = make_x(10.0, [](int) { return std::array<double, 4>{1, 0, -1, 0}; });
  d = task_->diagnostics(x, y);
  double min_gap = 1e300;
  for (int k = 0; k <= 200; ++k) {
    const double tk = 10.0 * k / 200;
    min_gap = std::min(min_gap, std::abs(tk * tk - 10.0));
  }
  EXPECT_NEAR(d["interstep_min_car_margin"], min_gap - 0.4, 1e-9);
  EXPECT_NEAR(d["interstep_min_obstacle_margin"], 5.0 - 1.2, 1e-3);
  EXPECT_EQ(d["interstep_clear"], 0.0);
}

TEST_F(TwoCarTest, RolloutAndDiagnosticsRejectWrongSizes) {
  const ds::Vec y = make_y(3, 5, 7, 5, 1, 1);
  EXPECT_THROW(task_->rollout(ds::Vec::Zero(80), y), ds::InvalidInput);
  EXPECT_THROW(task_->diagnostics(ds::Vec::Constant(81, 6.0), ds::Vec::Zero(5)), ds::InvalidInput);
}

// ---- uniform generator -------------------------------------------------------------------------

/// A task with an infinite bound on its second variable "b".
class InfiniteBoxTask final : public ds::AutoDiffTask<InfiniteBoxTask> {
 public:
  using AutoDiffTask::constraints;
  using AutoDiffTask::objective;
  InfiniteBoxTask() : AutoDiffTask(make_spec()) {}
  template <typename T, typename P>
  T objective(const T* x, const P*) const {
    return x[0] + x[1];
  }
  template <typename T, typename P>
  void constraints(const T* x, const P*, T* g, T*) const {
    g[0] = x[0] * x[0] - 1.0;
  }
  ds::Vec sample_condition(ds::Rng&) const override { return {}; }

 private:
  static ds::TaskSpec make_spec() {
    ds::TaskSpec s;
    s.name = "infinite_box";
    s.num_variables = 2;
    s.num_inequalities = 1;
    s.lower = ds::Vec::Constant(2, -1.0);
    s.upper = ds::Vec::Constant(2, 1.0);
    s.upper[1] = std::numeric_limits<double>::infinity();
    s.variable_names = {"a", "b"};
    return s;
  }
};

class UniformTest : public ::testing::Test {
 protected:
  void SetUp() override {
    task_ = load_two_car();
    gen_ = ds::load_generator(plugin_path("libgenerator_uniform.so"));
  }
  std::shared_ptr<ds::Task> task_;
  std::shared_ptr<ds::Generator> gen_;
};

TEST_F(UniformTest, DeterministicInsideTheBox) {
  EXPECT_EQ(gen_->name(), "uniform");
  EXPECT_EQ(gen_->hint(), ds::StartHint::kUnknown);
  gen_->prepare(*task_);
  const ds::Vec y = make_y(3, 5, 7, 5, 1, 1);
  const ds::Mat a = gen_->generate(*task_, y, 50, 123);
  const ds::Mat b = gen_->generate(*task_, y, 50, 123);
  const ds::Mat c = gen_->generate(*task_, y, 50, 124);
  ASSERT_EQ(a.rows(), 50);
  ASSERT_EQ(a.cols(), 81);
  EXPECT_EQ(a, b);
  EXPECT_NE(a, c);
  for (int r = 0; r < a.rows(); ++r)
    for (int i = 0; i < a.cols(); ++i) {
      EXPECT_GE(a(r, i), task_->lower_bounds()[i]);
      EXPECT_LE(a(r, i), task_->upper_bounds()[i]);
    }
  // Row by row, variable by variable from ds::Rng(seed).
  ds::Rng rng(123);
  for (int r = 0; r < 2; ++r)
    for (int i = 0; i < 81; ++i)
      EXPECT_EQ(a(r, i), rng.uniform(task_->lower_bounds()[i], task_->upper_bounds()[i]));
  // A prefix of a larger batch equals the smaller batch.
  EXPECT_EQ(gen_->generate(*task_, y, 10, 123), a.topRows(10));
  EXPECT_EQ(gen_->generate(*task_, y, 0, 123).rows(), 0);
}

TEST_F(UniformTest, RejectsBadInput) {
  const ds::Vec y = make_y(3, 5, 7, 5, 1, 1);
  EXPECT_THROW(gen_->generate(*task_, y, -1, 1), ds::InvalidInput);
  InfiniteBoxTask inf;
  try {
    gen_->generate(inf, ds::Vec(), 3, 1);
    FAIL() << "infinite bound accepted";
  } catch (const ds::InvalidInput& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("variable b"), std::string::npos) << msg;
  }
  EXPECT_THROW(gen_->prepare(inf), ds::InvalidInput);
}

}  // namespace

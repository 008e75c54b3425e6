// quadrotor task: hand-checked dynamics and constraints, an independent RK4 reference, the fast
// sensitivity Jacobian against the Jet path, sampler guarantees, check_condition, rollout, scene
// and diagnostics.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <map>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "diffusolve/loader.hpp"
#include "test_support.hpp"

namespace {

constexpr int kSteps = 80;
constexpr int kN = 241;
constexpr int kM = 321;
constexpr double kG = 9.81, kKT = 0.91;
constexpr double kPi = 3.14159265358979323846;

using ds::test::plugin_path;
using ds::test::random_point;

std::shared_ptr<ds::Task> load_quadrotor() {
  return ds::load_task(plugin_path("libquadrotor.so"));
}

/// x with final time tf and per-interval controls (ax, ay, az) = u(i).
ds::Vec make_x(double tf, const std::function<std::array<double, 3>(int)>& u) {
  ds::Vec x(kN);
  x[0] = tf;
  for (int i = 0; i < kSteps; ++i) {
    const std::array<double, 3> ui = u(i);
    x[1 + i] = ui[0];
    x[81 + i] = ui[1];
    x[161 + i] = ui[2];
  }
  return x;
}

/// A valid condition: d = 0 (goal (12, 0, 0)), obstacle 4 at s = 0.5 on the line, i.e. (0,0,0).
ds::Vec hand_y() {
  ds::Vec y(17);
  y << 0.0,                // d
      0.0, 3.0, 0.0,       // obstacle 1
      -3.0, -3.0, 2.0,     // obstacle 2
      4.0, 0.0, -3.0,      // obstacle 3
      0.0, 0.0, 0.0,       // obstacle 4 (on the line, s = 0.5)
      1.5, 2.0, 2.5, 3.0;  // radii
  return y;
}

/// Reference: the classical RK4 tableau on the full 10-dimensional state, written plainly, and
/// the constraints in the documented order.
ds::Vec reference_constraints(const ds::Vec& x, const ds::Vec& y) {
  using State = std::array<double, 10>;  // x, vx, thx, wx, y, vy, thy, wy, z, vz
  auto f = [](const State& s, const std::array<double, 3>& u) {
    State d{};
    for (int c = 0; c < 2; ++c) {
      const int o = 4 * c;
      d[o + 0] = s[o + 1];
      d[o + 1] = 9.81 * std::tan(s[o + 2]);
      d[o + 2] = -8.0 * s[o + 2] + s[o + 3];
      d[o + 3] = -10.0 * s[o + 2] + 10.0 * u[c];
    }
    d[8] = s[9];
    d[9] = 0.91 * u[2] - 9.81;
    return d;
  };
  auto axpy = [](const State& s, double a, const State& k) {
    State r;
    for (int i = 0; i < 10; ++i) r[i] = s[i] + a * k[i];
    return r;
  };
  ds::Vec g(kM);
  State s = {-12, 0, 0, 0, 0, 0, 0, 0, 0, 0};
  const double h = x[0] / kSteps;
  for (int i = 0; i < kSteps; ++i) {
    const std::array<double, 3> u = {x[1 + i], x[81 + i], x[161 + i]};
    const State k1 = f(s, u), k2 = f(axpy(s, h / 2, k1), u), k3 = f(axpy(s, h / 2, k2), u),
                k4 = f(axpy(s, h, k3), u);
    for (int q = 0; q < 10; ++q) s[q] += h / 6 * (k1[q] + 2 * k2[q] + 2 * k3[q] + k4[q]);
    for (int o = 0; o < 4; ++o) {
      const double dx = s[0] - y[1 + 3 * o], dy = s[4] - y[2 + 3 * o], dz = s[8] - y[3 + 3 * o];
      g[1 + 4 * i + o] = std::pow(y[13 + o] + 0.5, 2) - (dx * dx + dy * dy + dz * dz);
    }
  }
  g[0] = std::pow(s[0] - 12 - y[0], 2) + std::pow(s[4] - y[0], 2) + std::pow(s[8] - y[0], 2) - 0.25;
  return g;
}

class QuadrotorTest : public ::testing::Test {
 protected:
  void SetUp() override { task_ = load_quadrotor(); }
  std::shared_ptr<ds::Task> task_;
};

TEST_F(QuadrotorTest, SpecMatchesTheDefinition) {
  const ds::Task& t = *task_;
  EXPECT_EQ(t.name(), "quadrotor");
  EXPECT_EQ(t.capabilities().names(),
            (std::vector<std::string>{"rollout", "scene", "diagnostics", "condition_rules",
                                      "exact_hessian", "sequence_layout"}));
  EXPECT_EQ(t.num_variables(), 241);
  EXPECT_EQ(t.num_conditions(), 17);
  EXPECT_EQ(t.num_inequalities(), 321);
  EXPECT_EQ(t.num_equalities(), 0);
  EXPECT_EQ(t.lower_bounds()[0], 1.0);
  EXPECT_EQ(t.upper_bounds()[0], 10.0);
  for (int i = 0; i < kSteps; ++i) {
    for (int b : {1, 81}) {
      EXPECT_DOUBLE_EQ(t.lower_bounds()[b + i], -kPi / 9);
      EXPECT_DOUBLE_EQ(t.upper_bounds()[b + i], kPi / 9);
    }
    EXPECT_EQ(t.lower_bounds()[161 + i], 0.0);
    EXPECT_DOUBLE_EQ(t.upper_bounds()[161 + i], 1.5 * kG);
  }
  const auto& vn = t.spec().variable_names;
  ASSERT_EQ(vn.size(), 241u);
  EXPECT_EQ(vn[0], "t_f");
  EXPECT_EQ(vn[1], "ax_0");
  EXPECT_EQ(vn[80], "ax_79");
  EXPECT_EQ(vn[81], "ay_0");
  EXPECT_EQ(vn[161], "az_0");
  EXPECT_EQ(vn[240], "az_79");
  const auto& cn = t.spec().condition_names;
  ASSERT_EQ(cn.size(), 17u);
  EXPECT_EQ(cn[0], "d");
  EXPECT_EQ(cn[1], "ox1");
  EXPECT_EQ(cn[12], "oz4");
  EXPECT_EQ(cn[13], "r1");
  EXPECT_EQ(cn[16], "r4");
  const ds::TaskSpec& s = t.spec();
  EXPECT_EQ(s.condition_lower[0], -2.0);
  EXPECT_EQ(s.condition_upper[0], 2.0);
  for (int o = 0; o < 4; ++o) {
    EXPECT_EQ(s.condition_lower[1 + 3 * o], -6.0);
    EXPECT_DOUBLE_EQ(s.condition_upper[1 + 3 * o], 6.2);
    for (int a = 1; a < 3; ++a) {
      EXPECT_EQ(s.condition_lower[1 + 3 * o + a], -3.0);
      EXPECT_EQ(s.condition_upper[1 + 3 * o + a], 3.0);
    }
    EXPECT_EQ(s.condition_lower[13 + o], 1.5);
    EXPECT_EQ(s.condition_upper[13 + o], 3.5);
  }
  EXPECT_EQ(s.protocol_conditions, 20);
  EXPECT_EQ(s.objective_threshold, 4.57);
  const ds::Vec x = make_x(4.2, [](int) { return std::array<double, 3>{0.1, -0.1, 10.0}; });
  EXPECT_EQ(t.objective(x, hand_y()), 4.2);
}

// Hover: zero attitude commands, az = g / kT: the quadrotor stays at the start.
TEST_F(QuadrotorTest, HoverStaysAtRest) {
  const ds::Task& t = *task_;
  const ds::Vec y = hand_y();
  const ds::Vec x = make_x(5.0, [](int) { return std::array<double, 3>{0, 0, kG / kKT}; });
  const ds::Trajectory tr = t.rollout(x, y);
  ASSERT_EQ(tr.states.rows(), 801);
  ASSERT_EQ(tr.states.cols(), 10);
  for (int k = 0; k <= 800; ++k) {
    EXPECT_NEAR(tr.times[k], 5.0 * k / 800, 1e-12);
    EXPECT_EQ(tr.states(k, 0), -12.0);
    for (int c = 1; c < 10; ++c) EXPECT_NEAR(tr.states(k, c), 0.0, 1e-12) << k << " " << c;
  }
  // Constraint values, by hand: the position is (-12, 0, 0) at every step.
  ds::Vec g, h;
  t.constraints(x, y, g, h);
  ASSERT_EQ(g.size(), kM);
  EXPECT_EQ(h.size(), 0);
  EXPECT_NEAR(g[0], 24.0 * 24.0 - 0.25, 1e-9);
  const double dist2[4] = {144.0 + 9.0, 81.0 + 9.0 + 4.0, 256.0 + 9.0, 144.0};
  const double rr[4] = {2.0 * 2.0, 2.5 * 2.5, 3.0 * 3.0, 3.5 * 3.5};  // (r + 0.5)^2
  for (int k = 0; k < kSteps; ++k)
    for (int o = 0; o < 4; ++o)
      EXPECT_NEAR(g[1 + 4 * k + o], rr[o] - dist2[o], 1e-9) << k << " " << o;
  const std::map<std::string, double> d = t.diagnostics(x, y);
  ASSERT_EQ(d.count("interstep_min_obstacle_margin"), 1u);
  EXPECT_NEAR(d.at("interstep_min_obstacle_margin"), std::sqrt(94.0) - 2.5, 1e-9);  // obstacle 2
  EXPECT_EQ(d.at("interstep_clear"), 1.0);
}

// Constant thrust, zero attitude: z(t) = (kT az - g) t^2 / 2 (RK4 is exact on the quadratic).
TEST_F(QuadrotorTest, ConstantThrustMatchesClosedForm) {
  const ds::Task& t = *task_;
  const ds::Vec y = hand_y();
  const double az = 12.0, acc = kKT * az - kG, tf = 4.0;
  const ds::Vec x = make_x(tf, [&](int) { return std::array<double, 3>{0, 0, az}; });
  const ds::Trajectory tr = t.rollout(x, y);
  for (int k = 0; k <= 800; ++k) {
    const double tk = tf * k / 800;
    EXPECT_NEAR(tr.states(k, 8), 0.5 * acc * tk * tk, 1e-11) << k;
    EXPECT_NEAR(tr.states(k, 9), acc * tk, 1e-11) << k;
    EXPECT_EQ(tr.states(k, 0), -12.0);
    EXPECT_EQ(tr.states(k, 4), 0.0);
  }
  ds::Vec g, h;
  t.constraints(x, y, g, h);
  for (int k = 1; k <= kSteps; ++k) {
    const double tk = tf * k / kSteps, z = 0.5 * acc * tk * tk;
    // obstacle 4 at the origin, radius 3: 3.5^2 - (144 + z^2)
    EXPECT_NEAR(g[4 * k], 12.25 - (144.0 + z * z), 1e-9) << k;
    if (k == kSteps) {
      EXPECT_NEAR(g[0], 576.0 + z * z - 0.25, 1e-9);
    }
  }
}

// Lateral channel: the attitude loop th'' + 8 th' + 10 th = 10 ax has DC gain 1 and poles
// -4 +- sqrt(6) (overdamped), so under a constant command thx -> ax and wx -> 8 ax; the x
// channel is independent of the y and z channels.
TEST_F(QuadrotorTest, AttitudeLoopSettlesToTheCommand) {
  const ds::Task& t = *task_;
  const double ax = 0.2, ay = -0.1;
  const ds::Vec x = make_x(10.0, [&](int) { return std::array<double, 3>{ax, ay, kG / kKT}; });
  const ds::Trajectory tr = t.rollout(x, hand_y());
  const int last = 800;
  const double slow = std::exp(-(4.0 - std::sqrt(6.0)) * 10.0);  // ~2e-7
  EXPECT_NEAR(tr.states(last, 2), ax, 10 * slow);
  EXPECT_NEAR(tr.states(last, 3), 8 * ax, 100 * slow);
  EXPECT_NEAR(tr.states(last, 6), ay, 10 * slow);
  EXPECT_NEAR(tr.states(last, 7), 8 * ay, 100 * slow);
  EXPECT_GT(tr.states(last, 0), -12.0);  // tilting +x accelerates +x
  EXPECT_LT(tr.states(last, 4), 0.0);
  EXPECT_NEAR(tr.states(last, 8), 0.0, 1e-10);
  // Monotone (overdamped) and bounded by the command: |thx| <= ax all along.
  for (int k = 1; k <= last; ++k) {
    EXPECT_LE(tr.states(k, 2), ax + 1e-12);
    EXPECT_GE(tr.states(k, 2), tr.states(k - 1, 2) - 1e-12);
  }
}

// The implementation equals the plain classical RK4 tableau on the 10-state system, in the
// documented constraint order (also with small angles, where tan is nearly linear).
TEST_F(QuadrotorTest, ConstraintsMatchClassicalRk4Reference) {
  ds::Rng rng(3);
  for (int trial = 0; trial < 8; ++trial) {
    const ds::Vec y = task_->sample_condition(rng);
    ds::Vec x = random_point(*task_, rng);
    if (trial % 2 == 1)
      for (int i = 1; i < 161; ++i) x[i] *= 1e-3;  // small-angle regime
    ds::Vec g, h;
    task_->constraints(x, y, g, h);
    const ds::Vec ref = reference_constraints(x, y);
    ASSERT_EQ(g.size(), ref.size());
    for (int r = 0; r < g.size(); ++r)
      EXPECT_NEAR(g[r], ref[r], 1e-10 * (1 + std::abs(ref[r]))) << "row " << r;
  }
}

// The fast forward-sensitivity Jacobian equals the chunked-Jet Jacobian of the templates.
TEST_F(QuadrotorTest, SensitivityJacobianEqualsJetJacobian) {
  ds::Rng rng(21);
  for (int trial = 0; trial < 6; ++trial) {
    const ds::Vec y = task_->sample_condition(rng);
    const ds::Vec x = random_point(*task_, rng);
    ds::Vec g1, h1, g2, h2;
    ds::RowMat j1, j2;
    task_->set_option("jacobian", "sensitivity");
    task_->constraint_jacobian(x, y, g1, h1, j1);
    task_->set_option("jacobian", "autodiff");
    task_->constraint_jacobian(x, y, g2, h2, j2);
    ASSERT_EQ(j1.rows(), kM);
    ASSERT_EQ(j1.cols(), kN);
    ASSERT_EQ(j2.rows(), kM);
    ASSERT_EQ(j2.cols(), kN);
    EXPECT_EQ(h1.size(), 0);
    for (int r = 0; r < kM; ++r) {
      EXPECT_NEAR(g1[r], g2[r], 1e-12 * (1 + std::abs(g2[r]))) << r;
      for (int c = 0; c < kN; ++c)
        ASSERT_NEAR(j1(r, c), j2(r, c), 1e-10 * (1 + std::abs(j2(r, c)))) << r << ", " << c;
    }
  }
  task_->set_option("jacobian", "sensitivity");
  EXPECT_THROW(task_->set_option("jacobian", "finite"), ds::InvalidInput);
}

// Clearance row at step k depends on t_f and the controls of intervals 0..k only; the goal row
// on everything. Probing finds exactly that structure.
TEST_F(QuadrotorTest, SparsityIsLowerTriangular) {
  const std::vector<std::pair<int, int>> nz = task_->jacobian_sparsity();
  std::set<std::pair<int, int>> expected;
  for (int c = 0; c < kN; ++c) expected.insert({0, c});
  for (int k = 0; k < kSteps; ++k)
    for (int o = 0; o < 4; ++o) {
      const int r = 1 + 4 * k + o;
      expected.insert({r, 0});
      for (int j = 0; j <= k; ++j)
        for (int b : {1, 81, 161}) expected.insert({r, b + j});
    }
  const std::set<std::pair<int, int>> found(nz.begin(), nz.end());
  EXPECT_EQ(found, expected);
  EXPECT_EQ(nz.size(), 241u + 320u * 1u + 4u * 3u * (80u * 81u / 2u));
}

TEST_F(QuadrotorTest, SamplerGuarantees) {
  ds::Rng rng(99);
  const std::array<double, 3> start = {-12, 0, 0};
  std::vector<double> line_s;
  int overlapping = 0;
  for (int i = 0; i < 1000; ++i) {
    const ds::Vec y = task_->sample_condition(rng);
    ASSERT_EQ(y.size(), 17);
    EXPECT_NO_THROW(task_->check_condition(y));
    const double d = y[0];
    EXPECT_GE(d, -2.0);
    EXPECT_LE(d, 2.0);
    const std::array<double, 3> goal = {12 + d, d, d};
    for (int o = 0; o < 4; ++o) {
      const double* c = y.data() + 1 + 3 * o;
      const double r = y[13 + o];
      EXPECT_GE(r, 1.5);
      EXPECT_LE(r, 3.5);
      if (o < 3) {
        EXPECT_GE(c[0], -6.0);
        EXPECT_LE(c[0], 6.0);
        for (int a = 1; a < 3; ++a) {
          EXPECT_GE(c[a], -3.0);
          EXPECT_LE(c[a], 3.0);
        }
      }
      for (const auto& p : {start, goal})
        EXPECT_GE(std::hypot(c[0] - p[0], c[1] - p[1], c[2] - p[2]), r + 1.0) << i << " " << o;
      for (int q = o + 1; q < 4; ++q) {
        const double* c2 = y.data() + 1 + 3 * q;
        if (std::hypot(c[0] - c2[0], c[1] - c2[1], c[2] - c2[2]) < r + y[13 + q]) ++overlapping;
      }
    }
    // Obstacle 4 on the segment at s in [0.3, 0.7].
    const double s = (y[10] - start[0]) / (goal[0] - start[0]);
    EXPECT_GE(s, 0.3 - 1e-12);
    EXPECT_LE(s, 0.7 + 1e-12);
    for (int a = 0; a < 3; ++a) EXPECT_NEAR(y[10 + a], start[a] + s * (goal[a] - start[a]), 1e-12);
    line_s.push_back(s);
  }
  // Overlap is allowed (documented): it happens, and s covers its range.
  EXPECT_GT(overlapping, 0);
  EXPECT_LT(*std::min_element(line_s.begin(), line_s.end()), 0.31);
  EXPECT_GT(*std::max_element(line_s.begin(), line_s.end()), 0.69);
}

void expect_rejected(const ds::Task& t, const ds::Vec& y, const std::vector<std::string>& needles) {
  try {
    t.check_condition(y);
    ADD_FAILURE() << "condition accepted";
  } catch (const ds::InvalidInput& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("quadrotor"), std::string::npos) << msg;
    for (const std::string& n : needles) EXPECT_NE(msg.find(n), std::string::npos) << msg;
  }
}

TEST_F(QuadrotorTest, CheckConditionRejectsViolations) {
  const ds::Task& t = *task_;
  EXPECT_NO_THROW(t.check_condition(hand_y()));
  ds::Vec y = hand_y();
  y[1] = 6.1;  // free obstacle outside [-6, 6] (inside the common box)
  expect_rejected(t, y, {"obstacle 1", "[-6, 6]"});
  y = hand_y();
  y[11] = 0.5;  // obstacle 4 off the line
  expect_rejected(t, y, {"obstacle 4", "not on the start-goal line"});
  y = hand_y();
  y[10] = -12.0 + 0.75 * 24.0;  // on the line, but at s = 0.75
  expect_rejected(t, y, {"obstacle 4", "s = 0.75", "[0.3, 0.7]"});
  y = hand_y();
  // Goal (10, -2, -2) (d = -2), obstacle 4 moved with it to s = 0.5: (-1, -1, -1).
  y[0] = -2.0;
  y[10] = y[11] = y[12] = -1.0;
  y[7] = 6.0;  // obstacle 3 at (6, 0, 0), radius 3.5: sqrt(16 + 4 + 4) = 4.90 >= 4.5 from the goal
  y[9] = 0.0;
  y[15] = 3.5;
  EXPECT_NO_THROW(t.check_condition(y));
  y[8] = y[9] = -1.0;  // at (6, -1, -1): sqrt(16 + 1 + 1) = 4.24 < 4.5
  expect_rejected(t, y, {"obstacle 3", "too close to the goal", "expected >= r + 1 = 4.5"});
  EXPECT_THROW(t.check_condition(ds::Vec::Zero(16)), ds::InvalidInput);
  y = hand_y();
  y[13] = 4.0;  // radius out of the box
  EXPECT_THROW(t.check_condition(y), ds::InvalidInput);
}

TEST_F(QuadrotorTest, RolloutAndSceneShapes) {
  const ds::Vec y = hand_y();
  ds::Rng rng(5);
  const ds::Vec x = random_point(*task_, rng);
  const ds::Trajectory tr = task_->rollout(x, y);
  EXPECT_EQ(tr.times.size(), 801);
  EXPECT_EQ(tr.states.rows(), 801);
  EXPECT_EQ(tr.states.cols(), 10);
  EXPECT_EQ(tr.state_names,
            (std::vector<std::string>{"x", "vx", "thx", "wx", "y", "vy", "thy", "wy", "z", "vz"}));
  ASSERT_EQ(tr.paths.size(), 1u);
  EXPECT_EQ(tr.paths[0].label, "quadrotor");
  EXPECT_EQ(tr.paths[0].columns, (std::vector<int>{0, 4, 8}));
  EXPECT_NEAR(tr.times[800], x[0], 1e-12);

  const ds::Scene sc = task_->scene(y);
  EXPECT_EQ(sc.dims, 3);
  ASSERT_EQ(sc.items.size(), 7u);
  for (int o = 0; o < 4; ++o) {
    EXPECT_EQ(sc.items[o].kind, ds::SceneItem::Kind::kSphere);
    EXPECT_EQ(sc.items[o].role, "obstacle");
    EXPECT_EQ(sc.items[o].centre, y.segment(1 + 3 * o, 3));
    EXPECT_EQ(sc.items[o].radius, y[13 + o]);
  }
  EXPECT_EQ(sc.items[4].kind, ds::SceneItem::Kind::kPoint);
  EXPECT_EQ(sc.items[4].role, "start");
  EXPECT_EQ(sc.items[4].centre, Eigen::Vector3d(-12, 0, 0));
  EXPECT_EQ(sc.items[5].kind, ds::SceneItem::Kind::kPoint);
  EXPECT_EQ(sc.items[5].role, "goal");
  EXPECT_EQ(sc.items[5].centre, Eigen::Vector3d(12, 0, 0));
  EXPECT_EQ(sc.items[6].kind, ds::SceneItem::Kind::kSphere);
  EXPECT_EQ(sc.items[6].role, "goal");
  EXPECT_EQ(sc.items[6].radius, 0.5);

  EXPECT_THROW(task_->rollout(ds::Vec::Zero(240), y), ds::InvalidInput);
  EXPECT_THROW(task_->diagnostics(x, ds::Vec::Zero(16)), ds::InvalidInput);
  EXPECT_THROW(task_->scene(ds::Vec::Zero(16)), ds::InvalidInput);
}

// Flying straight through obstacle 4 (at the origin) is caught by the diagnostics.
TEST_F(QuadrotorTest, DiagnosticsSeeTheInterstepPath) {
  const ds::Vec y = hand_y();
  const ds::Vec x = make_x(5.0, [](int) { return std::array<double, 3>{0.3, 0, kG / kKT}; });
  const std::map<std::string, double> d = task_->diagnostics(x, y);
  EXPECT_LT(d.at("interstep_min_obstacle_margin"), 0.0);
  EXPECT_EQ(d.at("interstep_clear"), 0.0);
}

}  // namespace

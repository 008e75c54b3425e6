// quadrotor — a quadrotor flies from (-12, 0, 0) to a shifted goal around four spheres in
// minimum time.
//
// See README.md next to this file for the full definition (variables, constraint order, units).
//
// Layout of x (241 values), block order:
//   x[0]          t_f, the final time (J = t_f)
//   x[1 + i]      ax_i   attitude command about x on interval i (i = 0..79)
//   x[81 + i]     ay_i   attitude command about y
//   x[161 + i]    az_i   thrust command
//
// Layout of y (17 values):
//   y[0]                  d: the goal is (12 + d, d, d)
//   y[1 + 3 o + (0,1,2)]  centre of obstacle o = 0..3 (obstacle 3 lies on the start-goal line)
//   y[13 + o]             radius of obstacle o
//
// Constraints (all g <= 0), 321 in all:
//   g[0]              goal: ||p(t_f) - goal||^2 - 0.5^2
//   g[1 + 4 k + o]    clearance: (r_o + 0.5)^2 - ||p_k - c_o||^2, point k = 0..79 (the state
//                     after step k + 1), obstacle o = 0..3
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <map>
#include <numbers>
#include <string>
#include <utility>
#include <vector>

#include "diffusolve/autodiff_task.hpp"
#include "diffusolve/plugin.hpp"

namespace {

// ---- constants of the formulation -------------------------------------------------------------
constexpr int kSteps = 80;                                      // RK4 steps = control intervals
constexpr int kNumVariables = 1 + 3 * kSteps;                   // 241
constexpr int kObstacles = 4;                                   // three free + one on the line
constexpr int kNumConditions = 1 + 4 * kObstacles;              // 17
constexpr int kNumInequalities = 1 + kObstacles * kSteps;       // 321
constexpr int kAx = 1, kAy = 1 + kSteps, kAz = 1 + 2 * kSteps;  // block offsets in x
constexpr int kRadiusIndex = 1 + 3 * kObstacles;                // y[13 + o]

constexpr double kG = 9.81;  // gravity
constexpr double kD0 = 10.0, kD1 = 8.0, kN0 = 10.0, kKT = 0.91;
constexpr double kTiltMax = std::numbers::pi / 9.0;  // |ax|, |ay| <= pi/9
constexpr double kThrustMax = 1.5 * kG;              // az in [0, 1.5 g]
constexpr double kTfMin = 1.0, kTfMax = 10.0;        // bounds of t_f (change here)
constexpr double kAgentRadius = 0.5;
constexpr double kGoalRadius = 0.5;
constexpr double kClearMargin = 0.5;  // sampler: start/goal at >= r + 0.5 + margin from centres
constexpr double kShiftMax = 2.0;     // d in [-2, 2]
constexpr double kFreeXMax = 6.0;     // free centres: x in [-6, 6], y, z in [-3, 3]
constexpr double kFreeYZMax = 3.0;
constexpr double kLineMin = 0.3, kLineMax = 0.7;  // on-line obstacle at start + s (goal - start)
constexpr double kRadiusMin = 1.5, kRadiusMax = 3.5;
// Box of all centres: covers the free box and the on-line obstacle, whose x is
// -12 + s (24 + d) in [-5.4, 6.2] and whose y = z = s d in [-1.4, 1.4].
constexpr double kCentreXMin = -kFreeXMax;
constexpr double kCentreXMax = -12.0 + kLineMax * (24.0 + kShiftMax);  // 6.2
constexpr double kLineTolerance = 1e-6;  // check_condition: distance of obstacle 4 from the line
constexpr int kDiagnosticSubsteps = 10;  // re-integration for rollout/diagnostics
constexpr std::array<double, 3> kStart = {-12.0, 0.0, 0.0};

template <typename U>
U sq(const U& u) {
  return u * u;
}

/// One lateral channel (x or y): position, velocity, tilt angle, tilt rate.
template <typename T>
struct Lateral {
  T p, v, th, w;
};
/// The vertical channel: position and velocity.
template <typename T>
struct Vertical {
  T p, v;
};

/// One classical RK4 step of length h for p' = v, v' = g tan(th), th' = -d1 th + w,
/// w' = -d0 th + n0 u with u held constant. Straight-line in T.
template <typename T>
void lateral_step(Lateral<T>& s, const T& u, const T& h) {
  using std::tan;
  const T half = 0.5 * h, sixth = h * (1.0 / 6.0);
  const T f = kN0 * u;
  // stage 1 (at s)
  const T a1 = kG * tan(s.th), t1 = s.w - kD1 * s.th, w1 = f - kD0 * s.th;
  // stage 2 (at s + h/2 k1)
  const T v2 = s.v + half * a1, th2 = s.th + half * t1, wv2 = s.w + half * w1;
  const T a2 = kG * tan(th2), t2 = wv2 - kD1 * th2, w2 = f - kD0 * th2;
  // stage 3 (at s + h/2 k2)
  const T v3 = s.v + half * a2, th3 = s.th + half * t2, wv3 = s.w + half * w2;
  const T a3 = kG * tan(th3), t3 = wv3 - kD1 * th3, w3 = f - kD0 * th3;
  // stage 4 (at s + h k3)
  const T v4 = s.v + h * a3, th4 = s.th + h * t3, wv4 = s.w + h * w3;
  const T a4 = kG * tan(th4), t4 = wv4 - kD1 * th4, w4 = f - kD0 * th4;
  s.p = s.p + sixth * (s.v + 2.0 * (v2 + v3) + v4);
  s.v = s.v + sixth * (a1 + 2.0 * (a2 + a3) + a4);
  s.th = s.th + sixth * (t1 + 2.0 * (t2 + t3) + t4);
  s.w = s.w + sixth * (w1 + 2.0 * (w2 + w3) + w4);
}

/// One classical RK4 step for z' = vz, vz' = kT az - g with az held constant. The acceleration
/// is constant on the step, so the RK4 stages reduce exactly to the Taylor step below
/// (z += h vz + h^2/2 a, vz += h a); tested against the plain tableau.
template <typename T>
void vertical_step(Vertical<T>& s, const T& az, const T& h) {
  const T a = kKT * az - kG;
  s.p = s.p + h * s.v + (0.5 * h) * (h * a);
  s.v = s.v + h * a;
}

/// Integrates the three channels over the kSteps control intervals with `substeps` RK4
/// sub-steps each and calls visit(k, x_channel, y_channel, z_channel) for every state point
/// k = 0 .. kSteps * substeps (k = 0 is the initial state, point k is at time
/// k * t_f / (kSteps * substeps)). Straight-line in T.
template <typename T, typename Visit>
void simulate(const T* x, int substeps, Visit&& visit) {
  const T zero = ds::constant(0.0, x[0]);  // shaped like x[0] (batched tensors later)
  const T h = x[0] * (1.0 / (kSteps * substeps));
  Lateral<T> cx{ds::constant(kStart[0], x[0]), zero, zero, zero};
  Lateral<T> cy{ds::constant(kStart[1], x[0]), zero, zero, zero};
  Vertical<T> cz{ds::constant(kStart[2], x[0]), zero};
  int k = 0;
  visit(k, cx, cy, cz);
  for (int i = 0; i < kSteps; ++i) {
    for (int j = 0; j < substeps; ++j) {
      lateral_step(cx, x[kAx + i], h);
      lateral_step(cy, x[kAy + i], h);
      vertical_step(cz, x[kAz + i], h);
      visit(++k, cx, cy, cz);
    }
  }
}

/// Clearance row: (r_o + 0.5)^2 - ||p - c_o||^2.
template <typename T, typename P>
T clearance(const T& px, const T& py, const T& pz, const P* y, int o) {
  const P* c = y + 1 + 3 * o;
  return sq(y[kRadiusIndex + o] + kAgentRadius) - (sq(px - c[0]) + sq(py - c[1]) + sq(pz - c[2]));
}

/// Goal row: ||p - (12 + d, d, d)||^2 - 0.5^2.
template <typename T, typename P>
T goal_residual(const T& px, const T& py, const T& pz, const P* y) {
  return sq(px - (y[0] + 12.0)) + sq(py - y[0]) + sq(pz - y[0]) - sq(kGoalRadius);
}

std::array<double, 3> goal_of(const double* y) {
  return {12.0 + y[0], y[0], y[0]};
}

std::string point_str(const double* p) {
  return "(" + ds::format_number(p[0]) + ", " + ds::format_number(p[1]) + ", " +
         ds::format_number(p[2]) + ")";
}

/// Empty when y (finite, right size, inside the box) meets the sampler's guarantees, else what
/// is violated.
std::string condition_violation(const double* y) {
  for (int o = 0; o < 3; ++o) {
    const double cx = y[1 + 3 * o];
    if (cx < -kFreeXMax || cx > kFreeXMax)
      return "obstacle " + std::to_string(o + 1) + " has centre x = " + ds::format_number(cx) +
             ", expected in [-6, 6] for the three free obstacles";
  }
  const std::array<double, 3> goal = goal_of(y);
  // Obstacle 4 lies on the start-goal segment at s in [0.3, 0.7].
  {
    const double* c = y + 1 + 9;
    std::array<double, 3> dir{}, rel{};
    double dd = 0.0, dr = 0.0;
    for (int a = 0; a < 3; ++a) {
      dir[a] = goal[a] - kStart[a];
      rel[a] = c[a] - kStart[a];
      dd += dir[a] * dir[a];
      dr += dir[a] * rel[a];
    }
    const double s = dr / dd;
    double off = 0.0;
    for (int a = 0; a < 3; ++a) off += sq(rel[a] - s * dir[a]);
    off = std::sqrt(off);
    if (off > kLineTolerance)
      return "obstacle 4 (centre " + point_str(c) +
             ") is not on the start-goal line: distance from the line " + ds::format_number(off) +
             ", expected <= 1e-6 (centre = start + s (goal - start))";
    if (s < kLineMin - 1e-9 || s > kLineMax + 1e-9)
      return "obstacle 4 (centre " + point_str(c) +
             ") is on the start-goal line at s = " + ds::format_number(s) +
             ", expected s in [0.3, 0.7]";
  }
  for (int o = 0; o < kObstacles; ++o) {
    const double* c = y + 1 + 3 * o;
    const double r = y[kRadiusIndex + o];
    for (int which = 0; which < 2; ++which) {
      const double* p = which == 0 ? kStart.data() : goal.data();
      const double d = std::sqrt(sq(c[0] - p[0]) + sq(c[1] - p[1]) + sq(c[2] - p[2]));
      const double need = r + kAgentRadius + kClearMargin;
      if (d < need)
        return "obstacle " + std::to_string(o + 1) + " (centre " + point_str(c) + ", radius " +
               ds::format_number(r) + ") is too close to the " + (which == 0 ? "start " : "goal ") +
               point_str(p) + ": distance " + ds::format_number(d) +
               ", expected >= r + 1 = " + ds::format_number(need);
    }
  }
  return {};
}

ds::TaskSpec make_spec() {
  ds::TaskSpec s;
  s.name = "quadrotor";
  s.description =
      "Quadrotor (10 states: x, vx, thx, wx, y, vy, thy, wy, z, vz; controls ax, ay in "
      "[-pi/9, pi/9], az in [0, 1.5 g]) flies from (-12, 0, 0) at rest to within 0.5 of "
      "(12 + d, d, d) around four spheres in minimum time t_f; 80 zero-order-hold RK4 steps; "
      "x = (t_f, ax(80), ay(80), az(80)); y = (d, 4 centres, 4 radii)";
  s.num_variables = kNumVariables;
  s.num_conditions = kNumConditions;
  s.num_inequalities = kNumInequalities;
  s.num_equalities = 0;
  s.lower.resize(kNumVariables);
  s.upper.resize(kNumVariables);
  s.lower[0] = kTfMin;
  s.upper[0] = kTfMax;
  for (int i = 0; i < kSteps; ++i) {
    s.lower[kAx + i] = s.lower[kAy + i] = -kTiltMax;
    s.upper[kAx + i] = s.upper[kAy + i] = kTiltMax;
    s.lower[kAz + i] = 0.0;
    s.upper[kAz + i] = kThrustMax;
  }
  s.condition_lower.resize(kNumConditions);
  s.condition_upper.resize(kNumConditions);
  s.condition_lower[0] = -kShiftMax;
  s.condition_upper[0] = kShiftMax;
  for (int o = 0; o < kObstacles; ++o) {
    s.condition_lower[1 + 3 * o] = kCentreXMin;
    s.condition_upper[1 + 3 * o] = kCentreXMax;
    for (int a = 1; a < 3; ++a) {
      s.condition_lower[1 + 3 * o + a] = -kFreeYZMax;
      s.condition_upper[1 + 3 * o + a] = kFreeYZMax;
    }
    s.condition_lower[kRadiusIndex + o] = kRadiusMin;
    s.condition_upper[kRadiusIndex + o] = kRadiusMax;
  }
  s.variable_names.resize(kNumVariables);
  s.variable_names[0] = "t_f";
  for (int i = 0; i < kSteps; ++i) {
    const std::string n = std::to_string(i);
    s.variable_names[kAx + i] = "ax_" + n;
    s.variable_names[kAy + i] = "ay_" + n;
    s.variable_names[kAz + i] = "az_" + n;
  }
  s.condition_names = {"d"};
  for (int o = 1; o <= kObstacles; ++o)
    for (const char* a : {"ox", "oy", "oz"}) s.condition_names.push_back(a + std::to_string(o));
  for (int o = 1; o <= kObstacles; ++o) s.condition_names.push_back("r" + std::to_string(o));
  s.protocol_conditions = 20;
  s.objective_threshold = 4.57;
  // The protocol (docs/protocol.md): Ipopt with the task's exact second derivatives, the setting
  // of every quadrotor sweep (L-BFGS is the plugin's default).
  s.protocol_solver = "ipopt";
  s.protocol_solver_options = {"hessian_approximation=exact"};
  s.sequence_offset = 1;  // t_f
  s.sequence_steps = kSteps;
  s.sequence_width = 3;
  s.sequence_step_stride = 1;          // x stores the controls in blocks: ax_i at kAx + i,
  s.sequence_control_stride = kSteps;  // ay_i at kAy + i, az_i at kAz + i
  return s;
}

class Quadrotor final : public ds::AutoDiffTask<Quadrotor>,
                        public ds::Rollout,
                        public ds::SceneView,
                        public ds::Diagnostics,
                        public ds::ConditionRules {
 public:
  using AutoDiffTask::constraints;
  using AutoDiffTask::objective;

  Quadrotor() : AutoDiffTask(make_spec()) {
    options_ = ds::OptionSet(
        {{"jacobian",
          ds::OptionType::kString,
          "sensitivity",
          "how constraint_jacobian is computed: sensitivity = forward sensitivities of the RK4 "
          "recursion (per-step Jacobians by small Jets of the same templated step, chained in "
          "double; fast); autodiff = chunked 16-wide Jets over all 241 variables (reference)",
          {"sensitivity", "autodiff"}}});
  }

  void options_changed() override {
    autodiff_jacobian_ = options_.get_string("jacobian") == "autodiff";
  }

  template <typename T, typename P>
  T objective(const T* x, const P* /*y*/) const {
    return x[0];
  }

  template <typename T, typename P>
  void constraints(const T* x, const P* y, T* g, T* /*h*/) const {
    simulate(x, 1, [&](int k, const Lateral<T>& cx, const Lateral<T>& cy, const Vertical<T>& cz) {
      if (k == 0) return;  // initial state: fixed, not constrained
      T* row = g + 1 + kObstacles * (k - 1);
      for (int o = 0; o < kObstacles; ++o) row[o] = clearance(cx.p, cy.p, cz.p, y, o);
      if (k == kSteps) g[0] = goal_residual(cx.p, cy.p, cz.p, y);
    });
  }

  void constraint_jacobian(const ds::Vec& x, const ds::Vec& y, ds::Vec& g, ds::Vec& h,
                           ds::RowMat& jac) const override {
    if (autodiff_jacobian_) {
      AutoDiffTask::constraint_jacobian(x, y, g, h, jac);
      return;
    }
    sensitivity_jacobian(x, y, g, h, jac);
  }

  /// Not uniform in the box: obstacle 4 is drawn on the start-goal line (at s), the three free
  /// centres in a narrower x range. Rejected while condition_violation refuses the draw.
  ds::Vec sample_condition(ds::Rng& rng) const override {
    return ds::sample_by_rejection(*this, rng, [](ds::Rng& r, ds::Vec& y) {
      y[0] = r.uniform(-kShiftMax, kShiftMax);
      for (int o = 0; o < 3; ++o) {
        y[1 + 3 * o] = r.uniform(-kFreeXMax, kFreeXMax);
        y[2 + 3 * o] = r.uniform(-kFreeYZMax, kFreeYZMax);
        y[3 + 3 * o] = r.uniform(-kFreeYZMax, kFreeYZMax);
      }
      const double s = r.uniform(kLineMin, kLineMax);
      const std::array<double, 3> goal = goal_of(y.data());
      for (int a = 0; a < 3; ++a) y[10 + a] = kStart[a] + s * (goal[a] - kStart[a]);
      for (int o = 0; o < kObstacles; ++o) y[kRadiusIndex + o] = r.uniform(kRadiusMin, kRadiusMax);
    });
  }

  std::string condition_violation(const ds::Vec& y) const override {
    return ::condition_violation(y.data());
  }

  ds::Trajectory rollout(const ds::Vec& x, const ds::Vec& y) const override {
    ds::check_inputs(*this, x, y, "rollout");
    const int points = kSteps * kDiagnosticSubsteps;
    ds::Trajectory t;
    t.state_names = {"x", "vx", "thx", "wx", "y", "vy", "thy", "wy", "z", "vz"};
    t.paths = {{"quadrotor", {0, 4, 8}}};
    t.times.resize(points + 1);
    t.states.resize(points + 1, 10);
    simulate(x.data(), kDiagnosticSubsteps,
             [&](int k, const Lateral<double>& cx, const Lateral<double>& cy,
                 const Vertical<double>& cz) {
               t.times[k] = x[0] * k / points;
               t.states.row(k) << cx.p, cx.v, cx.th, cx.w, cy.p, cy.v, cy.th, cy.w, cz.p, cz.v;
             });
    return t;
  }

  ds::Scene scene(const ds::Vec& y) const override {
    ds::check_condition_size(*this, y, "scene");
    ds::Scene sc;
    sc.dims = 3;
    sc.title = "quadrotor, d = " + ds::format_number(y[0]);
    sc.axis_unit = "m";
    for (int o = 0; o < kObstacles; ++o)
      sc.items.push_back(ds::SceneItem::sphere("obstacle " + std::to_string(o + 1), "obstacle",
                                               y.segment(1 + 3 * o, 3), y[kRadiusIndex + o]));
    const std::array<double, 3> goal = goal_of(y.data());
    const ds::Vec goal_point = Eigen::Vector3d(goal[0], goal[1], goal[2]);
    sc.items.push_back(
        ds::SceneItem::point("start", "start", Eigen::Vector3d(kStart[0], kStart[1], kStart[2])));
    sc.items.push_back(ds::SceneItem::point("goal", "goal", goal_point));
    sc.items.push_back(ds::SceneItem::sphere("goal region", "goal", goal_point, kGoalRadius));
    return sc;
  }

  std::map<std::string, double> diagnostics(const ds::Vec& x, const ds::Vec& y) const override {
    ds::check_inputs(*this, x, y, "diagnostics");
    double min_margin = std::numeric_limits<double>::infinity();
    simulate(
        x.data(), kDiagnosticSubsteps,
        [&](int, const Lateral<double>& cx, const Lateral<double>& cy, const Vertical<double>& cz) {
          for (int o = 0; o < kObstacles; ++o) {
            const double* c = y.data() + 1 + 3 * o;
            const double d = std::sqrt(sq(cx.p - c[0]) + sq(cy.p - c[1]) + sq(cz.p - c[2]));
            min_margin = std::min(min_margin, d - (y[kRadiusIndex + o] + kAgentRadius));
          }
        });
    return {{"interstep_min_obstacle_margin", min_margin},
            {"interstep_clear", min_margin >= -1e-6 ? 1.0 : 0.0}};
  }

 private:
  /// Exact Jacobian by forward sensitivities of the RK4 recursion. The per-step Jacobians
  /// d(state_{k+1}) / d(state_k, u_k, h) come from small Jets through the same templated
  /// lateral_step / vertical_step as constraints(); they are chained in double. Row k of the
  /// clearance block depends on t_f and the controls of intervals 0..k only.
  // Flattened: its small Jet kernels are otherwise left out of line once the translation unit's
  // inline budget is spent by the Hessian's tape instantiation (41 -> 111 us).
  [[gnu::flatten]] void sensitivity_jacobian(const ds::Vec& x, const ds::Vec& y, ds::Vec& g,
                                             ds::Vec& h, ds::RowMat& jac) const {
    using J6 = ceres::Jet<double, 6>;  // seeds: p, v, th, w, u, h
    using J4 = ceres::Jet<double, 4>;  // seeds: p, v, az, h
    g.resize(kNumInequalities);
    h.resize(0);
    jac.setZero(kNumInequalities, kNumVariables);
    const double step = x[0] * (1.0 / kSteps), dstep = 1.0 / kSteps;  // h, dh/dt_f (as simulate)
    // Sensitivities of each channel's state to its controls (columns 0..i-1 in use) and t_f.
    Eigen::Matrix<double, 4, kSteps> su[2];
    Eigen::Vector4d st[2];
    Eigen::Matrix<double, 2, kSteps> szu;
    Eigen::Vector2d szt = Eigen::Vector2d::Zero();
    Lateral<double> lat[2] = {{kStart[0], 0.0, 0.0, 0.0}, {kStart[1], 0.0, 0.0, 0.0}};
    Vertical<double> ver{kStart[2], 0.0};
    for (int a = 0; a < 2; ++a) {
      su[a].setZero();
      st[a].setZero();
    }
    szu.setZero();
    const double* yd = y.data();
    for (int i = 0; i < kSteps; ++i) {
      for (int a = 0; a < 2; ++a) {
        Lateral<J6> s{J6(lat[a].p, 0), J6(lat[a].v, 1), J6(lat[a].th, 2), J6(lat[a].w, 3)};
        const J6 u(x[(a == 0 ? kAx : kAy) + i], 4), hj(step, 5);
        lateral_step(s, u, hj);
        Eigen::Matrix4d A;
        Eigen::Vector4d b, c;
        const J6* rows[4] = {&s.p, &s.v, &s.th, &s.w};
        for (int r = 0; r < 4; ++r) {
          for (int q = 0; q < 4; ++q) A(r, q) = rows[r]->v[q];
          b[r] = rows[r]->v[4];
          c[r] = rows[r]->v[5];
        }
        if (i > 0) su[a].leftCols(i) = A * su[a].leftCols(i);
        su[a].col(i) = b;
        st[a] = A * st[a] + c * dstep;
        lat[a] = {s.p.a, s.v.a, s.th.a, s.w.a};
      }
      {
        Vertical<J4> s{J4(ver.p, 0), J4(ver.v, 1)};
        const J4 az(x[kAz + i], 2), hj(step, 3);
        vertical_step(s, az, hj);
        Eigen::Matrix2d A;
        Eigen::Vector2d b, c;
        const J4* rows[2] = {&s.p, &s.v};
        for (int r = 0; r < 2; ++r) {
          for (int q = 0; q < 2; ++q) A(r, q) = rows[r]->v[q];
          b[r] = rows[r]->v[2];
          c[r] = rows[r]->v[3];
        }
        if (i > 0) szu.leftCols(i) = A * szu.leftCols(i);
        szu.col(i) = b;
        szt = A * szt + c * dstep;
        ver = {s.p.a, s.v.a};
      }
      const double px = lat[0].p, py = lat[1].p, pz = ver.p;
      for (int o = 0; o < kObstacles; ++o) {
        const int row = 1 + kObstacles * i + o;
        g[row] = clearance(px, py, pz, yd, o);
        const double* cc = yd + 1 + 3 * o;
        const double ex = -2.0 * (px - cc[0]), ey = -2.0 * (py - cc[1]), ez = -2.0 * (pz - cc[2]);
        write_row(jac, row, i, ex, ey, ez, su, st, szu, szt);
      }
      if (i == kSteps - 1) {
        g[0] = goal_residual(px, py, pz, yd);
        const std::array<double, 3> goal = goal_of(yd);
        write_row(jac, 0, i, 2.0 * (px - goal[0]), 2.0 * (py - goal[1]), 2.0 * (pz - goal[2]), su,
                  st, szu, szt);
      }
    }
  }

  /// Jacobian row of a function of the position with gradient (ex, ey, ez) at point i.
  static void write_row(ds::RowMat& jac, int row, int i, double ex, double ey, double ez,
                        const Eigen::Matrix<double, 4, kSteps> (&su)[2],
                        const Eigen::Vector4d (&st)[2], const Eigen::Matrix<double, 2, kSteps>& szu,
                        const Eigen::Vector2d& szt) {
    double* r = jac.row(row).data();
    r[0] = ex * st[0][0] + ey * st[1][0] + ez * szt[0];
    for (int j = 0; j <= i; ++j) {
      r[kAx + j] = ex * su[0](0, j);
      r[kAy + j] = ey * su[1](0, j);
      r[kAz + j] = ez * szu(0, j);
    }
  }

  bool autodiff_jacobian_ = false;
};

}  // namespace

DS_TASK_PLUGIN(Quadrotor, "quadrotor",
               "Quadrotor flies from (-12, 0, 0) to a shifted goal around four spheres in minimum "
               "time (241 variables, y = goal shift, 4 obstacle centres and radii)")

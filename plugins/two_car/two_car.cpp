// two_car — two cars swap corners around two circular obstacles in minimum time.
//
// See README.md next to this file for the full definition (variables, constraint order, units).
//
// Layout of x (81 values with the default 20 control intervals):
//   x[0]                 t_f, the shared final time
//   x[1 + 4*i + 0]       a1_i      acceleration of car 1 on interval i (i = 0..19)
//   x[1 + 4*i + 1]       omega1_i  turn rate of car 1
//   x[1 + 4*i + 2]       a2_i      acceleration of car 2
//   x[1 + 4*i + 3]       omega2_i  turn rate of car 2
// so x[1..80] is a row-major 20 x 4 control series.
//
// Constraints (all g <= 0), with P = 20 * substeps state points (after every RK4 sub-step):
//   g[0], g[1]                  goal: ||p_c(t_f) - goal_c||^2 - 0.2^2, car 1 then car 2
//   g[2 + 4*k + 2*c + o]        obstacle: (r_o + 0.2)^2 - ||p_c(k) - centre_o||^2
//   g[2 + 4*P + k]              car-car:  0.4^2 - ||p_1(k) - p_2(k)||^2
//   g[2 + 5*P + 2*k + c]        speed:    v_c(k)^2 - 2^2
// for point k = 0..P-1 (the state after sub-step k + 1), car c = 0, 1 and obstacle o = 0, 1.
// With substeps = 1 (the default, the paper's formulation) that is 2 + 80 + 20 + 40 = 142.
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <map>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "diffusolve/autodiff_task.hpp"
#include "diffusolve/plugin.hpp"

namespace {

// ---- constants of the formulation -------------------------------------------------------------
constexpr int kSteps = 20;                                 // control intervals (zero-order hold)
constexpr int kCarsControls = 4;                           // (a1, omega1, a2, omega2) per interval
constexpr int kNumVariables = 1 + kSteps * kCarsControls;  // 81
constexpr int kNumConditions = 6;                          // (ox1, oy1, ox2, oy2, r1, r2)
constexpr double kTfMin = 5.0;                             // bounds of t_f (change here)
constexpr double kTfMax = 20.0;
constexpr double kControlMax = 1.0;                   // |a|, |omega| <= 1
constexpr double kCarRadius = 0.2;                    // obstacle clearance r_o + 0.2
constexpr double kGoalRadius = 0.2;                   // goal reached within 0.2
constexpr double kCarSeparation = 0.4;                // ||p1 - p2|| >= 0.4
constexpr double kMaxSpeed = 2.0;                     // |v| <= 2
constexpr double kCentreMin = 2.0, kCentreMax = 8.0;  // obstacle centres in [2, 8]^2
constexpr double kRadiusMin = 0.5, kRadiusMax = 1.5;  // obstacle radii
constexpr int kDiagnosticSubsteps = 10;               // re-integration for rollout/diagnostics

struct Point2 {
  double x, y;
};
constexpr Point2 kStart[2] = {{0.0, 10.0}, {10.0, 10.0}};
constexpr Point2 kGoal[2] = {{10.0, 0.0}, {0.0, 0.0}};

template <typename U>
U sq(const U& u) {
  return u * u;
}

/// State of one car plus cos/sin of its heading (carried over: RK4's last stage heading is the
/// next step's first).
template <typename T>
struct Car {
  T px, py, v, th, c, s;
};

/// s = sin(th), c = cos(th). Generic version (double, torch tensors): two calls.
template <typename T>
void sin_cos(const T& th, T& s, T& c) {
  using std::cos;
  using std::sin;
  s = sin(th);
  c = cos(th);
}
/// ceres::Jet: one scalar sincos for both (ceres' own sin and cos each evaluate both).
template <typename S, int N>
void sin_cos(const ceres::Jet<S, N>& th, ceres::Jet<S, N>& s, ceres::Jet<S, N>& c) {
  using std::cos;
  using std::sin;
  const S sa = sin(th.a), ca = cos(th.a);
  s = ceres::Jet<S, N>(sa, ca * th.v);
  c = ceres::Jet<S, N>(ca, -sa * th.v);
}

/// Step length h of one RK4 sub-step and the derived h/2, h/6 (shared by all steps).
template <typename T>
struct StepSize {
  T h, half, sixth;
};

/// One classical RK4 step of length h for px' = v cos th, py' = v sin th, v' = a, th' = omega
/// with constant (a, omega). Since v and th are linear in time within the step, the stage values
/// are exact: stages 2 and 3 both see (v + h/2 a, th + h/2 omega) and stage 4 sees the next
/// step's (v + h a, th + h omega). The classical update px += h/6 (k1 + 2 k2 + 2 k3 + k4) thus
/// reduces to the Simpson form below, with two sin/cos evaluations instead of four (the heading
/// of stage 4 is carried over as the next step's stage 1). Tested against the plain tableau.
template <typename T>
void rk4_step(Car<T>& car, const T& a, const T& w, const StepSize<T>& st) {
  const T dv = st.half * a, dth = st.half * w;  // half-step increments
  const T vm = car.v + dv;
  const T thm = car.th + dth;
  T sm, cm;
  sin_cos(thm, sm, cm);
  T v1 = vm + dv;
  T th1 = thm + dth;
  T s1, c1;
  sin_cos(th1, s1, c1);
  car.px = car.px + st.sixth * (car.v * car.c + 4.0 * (vm * cm) + v1 * c1);
  car.py = car.py + st.sixth * (car.v * car.s + 4.0 * (vm * sm) + v1 * s1);
  car.v = std::move(v1);
  car.th = std::move(th1);
  car.c = std::move(c1);
  car.s = std::move(s1);
}

/// Integrates both cars over the kSteps control intervals with `substeps` RK4 sub-steps each and
/// calls visit(k, car1, car2) for every state point k = 0 .. kSteps * substeps (k = 0 is the
/// initial state, point k is at time k * t_f / (kSteps * substeps)). Returns the final states.
/// Straight-line in T.
template <typename T, typename Visit>
std::array<Car<T>, 2> simulate(const T* x, int substeps, Visit&& visit) {
  const T zero = ds::constant(0.0, x[0]);  // shaped like x[0] (batched tensors later)
  const T h = x[0] * (1.0 / (kSteps * substeps));
  const StepSize<T> st{h, 0.5 * h, h * (1.0 / 6.0)};
  T s0, c0;
  sin_cos(zero, s0, c0);
  Car<T> car1{ds::constant(kStart[0].x, x[0]), ds::constant(kStart[0].y, x[0]), zero, zero, c0, s0};
  Car<T> car2{ds::constant(kStart[1].x, x[0]), ds::constant(kStart[1].y, x[0]), zero, zero, c0, s0};
  int k = 0;
  visit(k, car1, car2);
  for (int i = 0; i < kSteps; ++i) {
    const T* u = x + 1 + kCarsControls * i;
    for (int j = 0; j < substeps; ++j) {
      rk4_step(car1, u[0], u[1], st);
      rk4_step(car2, u[2], u[3], st);
      visit(++k, car1, car2);
    }
  }
  return {car1, car2};
}

/// Empty when y (finite, right size) meets the sampler's guarantees, else what is violated.
std::string condition_violation(const double* y) {
  const double d12 = std::hypot(y[0] - y[2], y[1] - y[3]);
  if (d12 < y[4] + y[5])
    return "obstacles overlap: the distance between centres (ox1, oy1) = (" +
           ds::format_number(y[0]) + ", " + ds::format_number(y[1]) + ") and (ox2, oy2) = (" +
           ds::format_number(y[2]) + ", " + ds::format_number(y[3]) + ") is " +
           ds::format_number(d12) + ", expected >= r1 + r2 = " + ds::format_number(y[4] + y[5]);
  for (int o = 0; o < 2; ++o) {
    const double ox = y[2 * o], oy = y[2 * o + 1], r = y[4 + o];
    for (int c = 0; c < 2; ++c) {
      for (int which = 0; which < 2; ++which) {
        const Point2 p = which == 0 ? kStart[c] : kGoal[c];
        const double d = std::hypot(ox - p.x, oy - p.y);
        const double need = r + kCarRadius + kCarRadius;
        if (d < need)
          return "obstacle " + std::to_string(o + 1) + " (centre (" + ds::format_number(ox) + ", " +
                 ds::format_number(oy) + "), radius " + ds::format_number(r) +
                 ") is too close to the " + (which == 0 ? "start" : "goal") + " of car " +
                 std::to_string(c + 1) + " (" + ds::format_number(p.x) + ", " +
                 ds::format_number(p.y) + "): distance " + ds::format_number(d) +
                 ", expected >= r + 0.4 = " + ds::format_number(need);
      }
    }
  }
  return {};
}

int num_inequalities_for(int substeps) {
  const int points = kSteps * substeps;
  return 2 + 4 * points + points + 2 * points;
}

ds::TaskSpec make_spec(int substeps) {
  ds::TaskSpec s;
  s.name = "two_car";
  s.description =
      "Two cars (px, py, v, theta; controls a, omega in [-1, 1]) swap corners (0,10)->(10,0) and "
      "(10,10)->(0,0) around two circular obstacles in minimum shared time t_f; 20 zero-order-hold "
      "intervals, RK4; y = (ox1, oy1, ox2, oy2, r1, r2)";
  s.num_variables = kNumVariables;
  s.num_conditions = kNumConditions;
  s.num_inequalities = num_inequalities_for(substeps);
  s.num_equalities = 0;
  s.lower = ds::Vec::Constant(kNumVariables, -kControlMax);
  s.upper = ds::Vec::Constant(kNumVariables, kControlMax);
  s.lower[0] = kTfMin;
  s.upper[0] = kTfMax;
  s.condition_lower.resize(kNumConditions);
  s.condition_upper.resize(kNumConditions);
  s.condition_lower << kCentreMin, kCentreMin, kCentreMin, kCentreMin, kRadiusMin, kRadiusMin;
  s.condition_upper << kCentreMax, kCentreMax, kCentreMax, kCentreMax, kRadiusMax, kRadiusMax;
  s.variable_names.reserve(kNumVariables);
  s.variable_names.push_back("t_f");
  for (int i = 0; i < kSteps; ++i) {
    const std::string n = std::to_string(i);
    for (const char* base : {"a1_", "omega1_", "a2_", "omega2_"})
      s.variable_names.push_back(base + n);
  }
  s.condition_names = {"ox1", "oy1", "ox2", "oy2", "r1", "r2"};
  s.protocol_conditions = 20;
  s.objective_threshold = 12.0;
  // The protocol (docs/protocol.md): Ipopt with the task's exact second derivatives, under which
  // a good initial guess pays off (L-BFGS, the plugin's default, takes about twice the
  // iterations from a learned guess).
  s.protocol_solver = "ipopt";
  s.protocol_solver_options = {"hessian_approximation=exact"};
  s.sequence_offset = 1;  // t_f
  s.sequence_steps = kSteps;
  s.sequence_width = kCarsControls;
  return s;
}

class TwoCar final : public ds::AutoDiffTask<TwoCar>,
                     public ds::Rollout,
                     public ds::SceneView,
                     public ds::Diagnostics,
                     public ds::ConditionRules {
 public:
  using AutoDiffTask::constraints;
  using AutoDiffTask::objective;

  TwoCar() : AutoDiffTask(make_spec(1)) {
    options_ = ds::OptionSet({{"substeps",
                               ds::OptionType::kInt,
                               "1",
                               "RK4 sub-steps per control interval; with more than 1, obstacle, "
                               "car-car and speed constraints are enforced at every sub-step "
                               "(142 + 140 * (substeps - 1) inequalities). 1 = the paper's "
                               "formulation",
                               {},
                               1,
                               1000}});
  }

  void options_changed() override {
    substeps_ = static_cast<int>(options_.get_int("substeps"));
    spec_.num_inequalities = num_inequalities_for(substeps_);
  }

  template <typename T, typename P>
  T objective(const T* x, const P* /*y*/) const {
    return x[0];
  }

  template <typename T, typename P>
  void constraints(const T* x, const P* y, T* g, T* /*h*/) const {
    // (ds::AutoDiffTask flattens the first-order Jet path, the hot one, into one function.)
    constraints_impl(x, y, g);
  }

  std::string condition_violation(const ds::Vec& y) const override {
    return ::condition_violation(y.data());
  }

  ds::Trajectory rollout(const ds::Vec& x, const ds::Vec& y) const override {
    ds::check_inputs(*this, x, y, "rollout");
    const int points = kSteps * kDiagnosticSubsteps;
    ds::Trajectory t;
    t.state_names = {"car1.px", "car1.py", "car1.v", "car1.theta",
                     "car2.px", "car2.py", "car2.v", "car2.theta"};
    t.times.resize(points + 1);
    t.states.resize(points + 1, 8);
    simulate(x.data(), kDiagnosticSubsteps,
             [&](int k, const Car<double>& c1, const Car<double>& c2) {
               t.times[k] = x[0] * k / points;
               t.states.row(k) << c1.px, c1.py, c1.v, c1.th, c2.px, c2.py, c2.v, c2.th;
             });
    t.paths = {{"car 1", {0, 1}}, {"car 2", {4, 5}}};
    return t;
  }

  ds::Scene scene(const ds::Vec& y) const override {
    ds::Scene s;
    s.dims = 2;
    s.axis_unit = "m";
    s.title = "two_car";
    for (int o = 0; o < 2; ++o)
      s.items.push_back(ds::SceneItem::disc("obstacle " + std::to_string(o + 1), "obstacle",
                                            Eigen::Vector2d(y[2 * o], y[2 * o + 1]), y[4 + o]));
    for (int c = 0; c < 2; ++c) {
      const std::string car = std::to_string(c + 1);
      s.items.push_back(
          ds::SceneItem::point("start " + car, "start", Eigen::Vector2d(kStart[c].x, kStart[c].y)));
      s.items.push_back(ds::SceneItem::disc("goal " + car, "goal",
                                            Eigen::Vector2d(kGoal[c].x, kGoal[c].y), kGoalRadius));
    }
    return s;
  }

  std::map<std::string, double> diagnostics(const ds::Vec& x, const ds::Vec& y) const override {
    ds::check_inputs(*this, x, y, "diagnostics");
    double min_obstacle = std::numeric_limits<double>::infinity(), min_car = min_obstacle;
    simulate(x.data(), kDiagnosticSubsteps, [&](int, const Car<double>& c1, const Car<double>& c2) {
      for (const Car<double>* c : {&c1, &c2})
        for (int o = 0; o < 2; ++o)
          min_obstacle = std::min(min_obstacle, std::hypot(c->px - y[2 * o], c->py - y[2 * o + 1]) -
                                                    (y[4 + o] + kCarRadius));
      min_car = std::min(min_car, std::hypot(c1.px - c2.px, c1.py - c2.py) - kCarSeparation);
    });
    return {{"interstep_min_obstacle_margin", min_obstacle},
            {"interstep_min_car_margin", min_car},
            {"interstep_clear", (min_obstacle >= -1e-6 && min_car >= -1e-6) ? 1.0 : 0.0}};
  }

 private:
  template <typename T, typename P>
  void constraints_impl(const T* x, const P* y, T* g) const {
    const int points = kSteps * substeps_;
    T* g_obstacle = g + 2;
    T* g_cars = g + 2 + 4 * points;
    T* g_speed = g + 2 + 5 * points;
    const P clear1 = sq(y[4] + kCarRadius), clear2 = sq(y[5] + kCarRadius);
    const double sep2 = sq(kCarSeparation), speed2 = sq(kMaxSpeed);
    const std::array<Car<T>, 2> end =
        simulate(x, substeps_, [&](int k, const Car<T>& c1, const Car<T>& c2) {
          if (k == 0) return;  // initial state: fixed, not constrained
          const int p = k - 1;
          T* go = g_obstacle + 4 * p;
          go[0] = clear1 - (sq(c1.px - y[0]) + sq(c1.py - y[1]));
          go[1] = clear2 - (sq(c1.px - y[2]) + sq(c1.py - y[3]));
          go[2] = clear1 - (sq(c2.px - y[0]) + sq(c2.py - y[1]));
          go[3] = clear2 - (sq(c2.px - y[2]) + sq(c2.py - y[3]));
          g_cars[p] = sep2 - (sq(c1.px - c2.px) + sq(c1.py - c2.py));
          g_speed[2 * p] = sq(c1.v) - speed2;
          g_speed[2 * p + 1] = sq(c2.v) - speed2;
        });
    const double goal2 = sq(kGoalRadius);
    for (int c = 0; c < 2; ++c)
      g[c] = sq(end[c].px - kGoal[c].x) + sq(end[c].py - kGoal[c].y) - goal2;
  }

  int substeps_ = 1;
};

}  // namespace

DS_TASK_PLUGIN(TwoCar, "two_car",
               "Two cars swap corners around two circular obstacles in minimum time (81 "
               "variables, y = 2 obstacle centres and radii)")

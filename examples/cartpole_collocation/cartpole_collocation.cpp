// cartpole_collocation — a task plugin with thousands of variables, written out of tree from the
// public headers: the cart-pole swing-up by trapezoidal direct collocation (Kelly 2017, "An
// introduction to trajectory optimization", section 6).
//
// A cart of mass 1 kg on a track carries a pole (point mass m_p at length 0.5 m). Starting at
// rest with the pole hanging down, move the cart by d and swing the pole up (angle pi) in time T,
// at rest, with least effort. N intervals (task option `intervals`, default 999), N + 1 nodes,
// each node k holding its state and force:
//   x = (q_k, theta_k, dq_k, dtheta_k, u_k) for k = 0..N      n = 5 (N + 1) = 5,000 by default
//       q [m] in [-2, 2], theta [rad] in [-2 pi, 2 pi], dq [m/s] and dtheta [rad/s] in
//       [-20, 20], u [N] in [-20, 20]
//   y = (d [m] in [0.5, 1.5], T [s] in [2, 3], m_p [kg] in [0.2, 0.4])    k = 3
//   J = sum_k w_k h u_k^2 [N^2 s] (trapezoidal integral of u^2, h = T / N, w = 1/2 at the ends)
//   h: 4 N trapezoidal defects z_{k+1} - z_k - h/2 (f(z_k) + f(z_{k+1})) = 0, 4 initial and 4
//      final boundary conditions                               m = 4 N + 8 = 4,004 equalities
// Every defect row touches at most 8 variables of two neighbouring nodes: the Jacobian has
// 22 N + 8 non-zeros, and ds::AutoDiffTask finds that pattern by its structural probe and colours
// its columns with 8 colours at any N, so one 16-wide Jet pass gives the whole Jacobian.
//
// Build against an installed diffusolve (README.md beside this file has the solve times):
//   cmake -S . -B build -DCMAKE_PREFIX_PATH=<prefix> && cmake --build build
//   <prefix>/bin/dsrun info --task build/libcartpole_collocation.so
// and the solve from a straight-line guess: README.md.
#include <diffusolve/autodiff_task.hpp>
#include <diffusolve/plugin.hpp>

#include <cmath>
#include <cstdint>
#include <string>

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kCartMass = 1.0;    // kg
constexpr double kPoleLength = 0.5;  // m
constexpr double kGravity = 9.81;    // m/s^2
constexpr int kState = 4, kNode = 5;

ds::TaskSpec cartpole_spec(int intervals) {
  ds::TaskSpec s;
  s.name = "cartpole_collocation";
  s.description =
      "cart-pole swing-up, trapezoidal collocation, least effort (example with thousands of "
      "variables)";
  const int nodes = intervals + 1;
  s.num_variables = kNode * nodes;
  s.num_conditions = 3;
  s.num_inequalities = 0;
  s.num_equalities = kState * intervals + 2 * kState;
  s.lower.resize(s.num_variables);
  s.upper.resize(s.num_variables);
  const double lo[kNode] = {-2.0, -2.0 * kPi, -20.0, -20.0, -20.0};
  for (int k = 0; k < nodes; ++k)
    for (int j = 0; j < kNode; ++j) {
      s.lower[kNode * k + j] = lo[j];
      s.upper[kNode * k + j] = -lo[j];
    }
  s.condition_lower = (ds::Vec(3) << 0.5, 2.0, 0.2).finished();
  s.condition_upper = (ds::Vec(3) << 1.5, 3.0, 0.4).finished();
  s.condition_names = {"d", "T", "m_pole"};
  s.protocol_conditions = 4;
  return s;
}

class CartPole final : public ds::AutoDiffTask<CartPole>, public ds::Rollout {
 public:
  using AutoDiffTask::constraints;
  using AutoDiffTask::objective;

  CartPole() : AutoDiffTask(cartpole_spec(999)) {
    options_ = ds::OptionSet({{"intervals",
                               ds::OptionType::kInt,
                               "999",
                               "number of collocation intervals N: n = 5 (N + 1) variables, "
                               "4 N + 8 equality constraints",
                               {},
                               2,
                               1000000}});
  }

  void options_changed() override {
    intervals_ = static_cast<int>(options_.get_int("intervals"));
    spec_ = cartpole_spec(intervals_);
  }

  template <typename T, typename P>
  T objective(const T* x, const P* y) const {
    const P h = y[1] / double(intervals_);
    T sum = ds::constant(0.0, x[0]);
    for (int k = 0; k <= intervals_; ++k) {
      const T& u = x[kNode * k + 4];
      sum = sum + (k == 0 || k == intervals_ ? 0.5 : 1.0) * (u * u);
    }
    return sum * h;
  }

  template <typename T, typename P>
  void constraints(const T* x, const P* y, T* /*g*/, T* h) const {
    const P step = y[1] / double(intervals_);
    const P half = 0.5 * step;
    // f at the previous node, carried along: each node's dynamics are evaluated once.
    T previous[kState], f[kState];
    dynamics(x, y[2], previous);
    for (int k = 1; k <= intervals_; ++k) {
      const T* z = x + kNode * k;
      const T* zp = z - kNode;
      dynamics(z, y[2], f);
      T* row = h + kState * (k - 1);
      for (int j = 0; j < kState; ++j) {
        row[j] = z[j] - zp[j] - half * (previous[j] + f[j]);
        previous[j] = f[j];
      }
    }
    // Boundary conditions: at rest hanging down at 0; at rest upright at d.
    T* b = h + kState * intervals_;
    const T* zn = x + kNode * intervals_;
    for (int j = 0; j < kState; ++j) b[j] = x[j];
    b[4] = zn[0] - y[0];
    b[5] = zn[1] - kPi;
    b[6] = zn[2];
    b[7] = zn[3];
  }

  /// The LibTorch companion's constraints (diffusolve/torch_task.hpp) on whole batches: x (B, n),
  /// y (B, 3). Each state component of all nodes is one strided (B, N + 1) view, so a batch costs
  /// a few dozen tensor operations at any N, where the column-per-variable instantiation of
  /// constraints() costs ~60 per node. The same rows as constraints() (checked by
  /// tests/tasks/torch_task_test.cpp). Tensor methods only: it compiles, uninstantiated, without
  /// LibTorch.
  template <class Tensor>
  void tensor_constraints(const Tensor& x, const Tensor& y, Tensor& g, Tensor& h) const {
    const std::int64_t nn = intervals_, b = x.size(0), cols = x.size(1);
    const auto component = [&](int j) { return x.slice(1, j, cols, kNode); };  // (B, N + 1)
    const Tensor th = component(1), dth = component(3), u = component(4);
    const Tensor mp = y.slice(1, 2, 3), half = y.slice(1, 1, 2) * (0.5 / double(nn));  // (B, 1)
    const Tensor s = th.sin(), c = th.cos();
    const Tensor den = (1.0 - c * c) * mp + kCartMass;
    const Tensor f2 = (mp * s * (dth * dth) * kPoleLength + u + mp * (c * s) * kGravity) / den;
    const Tensor f3 =
        -(mp * (c * s) * (dth * dth) * kPoleLength + u * c + (mp + kCartMass) * s * kGravity) /
        (den * kPoleLength);
    h = x.new_zeros({b, 4 * nn + 8});
    const Tensor f[kState] = {component(2), dth, f2, f3};
    for (int j = 0; j < kState; ++j) {
      const Tensor z = component(j);
      h.slice(1, j, 4 * nn, kState)
          .copy_(z.slice(1, 1, nn + 1) - z.slice(1, 0, nn) -
                 half * (f[j].slice(1, 0, nn) + f[j].slice(1, 1, nn + 1)));
      h.select(1, 4 * nn + j).copy_(x.select(1, j));
    }
    h.select(1, 4 * nn + 4).copy_(x.select(1, kNode * nn) - y.select(1, 0));
    h.select(1, 4 * nn + 5).copy_(x.select(1, kNode * nn + 1) - kPi);
    h.select(1, 4 * nn + 6).copy_(x.select(1, kNode * nn + 2));
    h.select(1, 4 * nn + 7).copy_(x.select(1, kNode * nn + 3));
    g = x.new_zeros({b, 0});
  }

  ds::Trajectory rollout(const ds::Vec& x, const ds::Vec& y) const override {
    ds::Trajectory t;
    const int nodes = intervals_ + 1;
    t.times.resize(nodes);
    t.states.resize(nodes, 3);
    t.state_names = {"cart.q", "tip.x", "tip.y"};
    for (int k = 0; k < nodes; ++k) {
      const double q = x[kNode * k], th = x[kNode * k + 1];
      t.times[k] = y[1] * k / intervals_;
      t.states(k, 0) = q;
      t.states(k, 1) = q + kPoleLength * std::sin(th);
      t.states(k, 2) = -kPoleLength * std::cos(th);
    }
    t.paths.push_back(ds::TrajectoryPath{"pole tip", {1, 2}});
    return t;
  }

 private:
  // Kelly (2017), eq. 6.1-6.2: accelerations of the cart and the pole for state z, force z[4].
  template <typename T, typename P>
  static void dynamics(const T* z, const P& pole_mass, T* f) {
    using std::cos;
    using std::sin;
    const T s = sin(z[1]), c = cos(z[1]);
    const T& dth = z[3];
    const T& u = z[4];
    const T den = kCartMass + pole_mass * (1.0 - c * c);
    f[0] = z[2];
    f[1] = dth;
    f[2] = (kPoleLength * pole_mass * s * (dth * dth) + u + pole_mass * kGravity * (c * s)) / den;
    f[3] = -(kPoleLength * pole_mass * (c * s) * (dth * dth) + u * c +
             (kCartMass + pole_mass) * kGravity * s) /
           (kPoleLength * den);
  }

  int intervals_ = 999;
};

}  // namespace

DS_TASK_PLUGIN(CartPole, "cartpole_collocation",
               "cart-pole swing-up by trapezoidal collocation (example, n = 5,000 by default)")

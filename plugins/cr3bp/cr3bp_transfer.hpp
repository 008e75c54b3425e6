// cr3bp_transfer.hpp — the math of the cr3bp task plugin (minimum-fuel low-thrust transfer in
// the Earth-Moon CR3BP from the end of a GTO spiral to the stable manifold of an L1 halo).
//
// Everything generic in the scalar type lives here so that the plugin (cr3bp_task.cpp), its
// tests and a later LibTorch instantiation share one definition. See README.md for the
// definition with figures. Units: CR3BP nondimensional (LU, TU, LU/TU) for position, velocity
// and time; mass in tonnes (1 t = 1000 kg = the mass before the spiral, so mass is also the
// mass normalised by m0); thrust y in N.
//
// Layout of x (64 values):
//   x[0] t_burn [TU]   x[1] t_coast_initial [TU]   x[2] t_coast_final [TU]   x[3] m_f [t]
//   x[4 + 3 i + j]     component j of the thrust control u_{i+1} (i = 0..19), |u| <= 1
// Constraints: g[i] = |u_{i+1}|^2 - 1 <= 0 (20), h = midpoint mismatch forward - backward in
// (x, y, z [LU], vx, vy, vz [LU/TU], m [t]) (7).
#pragma once

#include <ceres/jet.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <tuple>
#include <type_traits>
#include <vector>

#include "cr3bp/cr3bp.hpp"
#include "diffusolve/autodiff_task.hpp"

namespace cr3bp_task {

// ---- constants of the formulation ------------------------------------------------------------
inline constexpr int kSegments = 20;                           // constant-thrust segments
inline constexpr int kHalf = kSegments / 2;                    // forward segments 1..10
inline constexpr int kNumVariables = 4 + 3 * kSegments;        // 64
inline constexpr int kNumInequalities = kSegments;             // |u_i|^2 - 1 <= 0
inline constexpr int kNumEqualities = 7;                       // midpoint r, v, m
inline constexpr double kInitialMassKg = 1000.0;               // before the spiral (300 + 700)
inline constexpr double kDryMassKg = 300.0;                    // dry mass
inline constexpr double kIspS = 1000.0;                        // specific impulse [s]
inline constexpr double kSpiralThrustN = 1.0;                  // thrust of the GTO spiral [N]
inline constexpr double kThrustMinN = 0.1, kThrustMaxN = 1.0;  // condition box
inline constexpr double kTestThrustN = 0.15;                   // the protocol's unseen condition
inline constexpr double kBurnMaxTU = 10.0;  // tightened from the authors' 40 TU (README)
inline constexpr double kCoastMaxTU = 5.0;  // tightened from the authors' 15 TU (README)
// Training-data filter: keep J = -m_f <= threshold (README.md, "Objective threshold").
inline constexpr double kObjectiveThreshold = -0.70;
/// The data-collection grid: 12 thrust values evenly spaced over [0.1, 1] N (0.15 N not on it).
inline std::array<double, 12> training_grid() {
  std::array<double, 12> g{};
  for (int i = 0; i < 12; ++i)
    g[static_cast<std::size_t>(i)] = kThrustMinN + (kThrustMaxN - kThrustMinN) * i / 11.0;
  return g;
}
// |u|_eps = sqrt(u.u + eps^2) in the mass flow (smooth at u = 0; overestimates the flow by at
// most eps * 100 % of full-thrust flow, i.e. <= 0.24 kg over a 40 TU coast at 1 N).
inline constexpr double kThrottleEps = 1e-3;
// Gravity softening r^2 -> r^2 + kSoft2 (0.39 km; relative change < 4e-9 outside the Earth).
inline constexpr double kSoft2 = 1e-12;
// Thrust acceleration uses a smooth floor of the mass, m_eff = m_lo + w softplus((m - m_lo)/w):
// equal to m to 1e-12 relative for m >= 0.3 t (any feasible point), but keeps T/m finite when
// an infeasible iterate burns more than the propellant on board.
inline constexpr double kMassFloor = 0.1, kMassFloorWidth = 0.01;

// ---- scalar helpers --------------------------------------------------------------------------

// ds::value_of (autodiff_task.hpp) extracts the double value of any scalar type (double,
// ceres::Jet, nested Jets, ds::ad::Var): the only place values are looked at for branching.
using ds::value_of;

template <typename T>
using State7 = std::array<T, 7>;
template <typename T>
using State6 = std::array<T, 6>;

/// Physical parameters of the dynamics (nondimensional, mass in tonnes).
struct Dynamics {
  double mu = cr3bp::kEarthMoonMu;
  double accel_per_newton = 0.0;  // [LU/TU^2] per N on 1 t
  double flow_per_newton = 0.0;   // [t/TU] per N at full throttle
  static Dynamics earth_moon() {
    const cr3bp::System sys = cr3bp::System::EarthMoon();
    Dynamics d;
    d.mu = sys.mu;
    d.accel_per_newton = sys.thrust_to_accel(1.0, kInitialMassKg);
    d.flow_per_newton = sys.mass_flow_to_nd(1.0, kIspS, kInitialMassKg);
    return d;
  }
};

/// Ballistic acceleration part of the CR3BP (softened), straight-line in T.
template <typename T>
void ballistic_accel(const T& px, const T& py, const T& pz, const T& vx, const T& vy, double mu,
                     T& ax, T& ay, T& az) {
  using std::sqrt;
  const T dx1 = px + mu;
  const T dx2 = px - (1.0 - mu);
  const T yz2 = py * py + pz * pz;
  const T r1sq = dx1 * dx1 + yz2 + kSoft2;
  const T r2sq = dx2 * dx2 + yz2 + kSoft2;
  const T k1 = (1.0 - mu) / (r1sq * sqrt(r1sq));
  const T k2 = mu / (r2sq * sqrt(r2sq));
  ax = 2.0 * vy + px - k1 * dx1 - k2 * dx2;
  ay = -2.0 * vx + py - (k1 + k2) * py;
  az = -(k1 + k2) * pz;
}

/// d/ds of the 6-state on normalised time s: duration * ballistic f.
template <typename T>
State6<T> coast_rhs(const State6<T>& s, const T& duration, double mu) {
  T ax, ay, az;
  ballistic_accel(s[0], s[1], s[2], s[3], s[4], mu, ax, ay, az);
  return {duration * s[3], duration * s[4], duration * s[5],
          duration * ax,   duration * ay,   duration * az};
}

/// d/ds of the 7-state (r, v, m [t]) on normalised time s with the thrust vector c = y * u [N]
/// (constant over the segment) and |c|_eps = y * |u|_eps precomputed: duration * f.
template <typename T>
State7<T> thrust_rhs(const State7<T>& s, const std::array<T, 3>& c, const T& cnorm,
                     const T& duration, const Dynamics& dyn) {
  using std::exp;
  using std::log;
  T ax, ay, az;
  ballistic_accel(s[0], s[1], s[2], s[3], s[4], dyn.mu, ax, ay, az);
  const T m_eff =
      kMassFloor + kMassFloorWidth * log(1.0 + exp((s[6] - kMassFloor) * (1.0 / kMassFloorWidth)));
  const T k = dyn.accel_per_newton / m_eff;
  return {duration * s[3],
          duration * s[4],
          duration * s[5],
          duration * (ax + k * c[0]),
          duration * (ay + k * c[1]),
          duration * (az + k * c[2]),
          duration * (-dyn.flow_per_newton * cnorm)};
}

// ---- Dormand-Prince step on std::array states (the library's coefficients) ---------------------

template <typename T, std::size_t N>
std::array<T, N> axpy_stage(const std::array<T, N>& x, double h,
                            std::initializer_list<std::pair<double, const std::array<T, N>*>> ks) {
  std::array<T, N> out;
  for (std::size_t i = 0; i < N; ++i) {
    T acc = ks.begin()->first * (*ks.begin()->second)[i];
    for (auto it = ks.begin() + 1; it != ks.end(); ++it) acc = acc + it->first * (*it->second)[i];
    out[i] = x[i] + h * acc;
  }
  return out;
}

/// Replays a recorded step sequence in s with the Dormand-Prince 5(4) tableau (the arithmetic
/// of cr3bp::replay_rk45, on std::array so that any scalar type works, nested Jets included).
/// Optionally records every state.
template <typename T, std::size_t N, typename F>
std::array<T, N> replay_dp45(F&& f, std::array<T, N> x, const std::vector<double>& t,
                             std::vector<std::array<T, N>>* states = nullptr) {
  namespace d = cr3bp::detail;
  if (states != nullptr) states->assign(1, x);
  if (t.size() < 2) return x;
  std::array<T, N> k1 = f(x);
  for (std::size_t s = 0; s + 1 < t.size(); ++s) {
    const double h = t[s + 1] - t[s];
    const auto k2 = f(axpy_stage(x, h, {{d::kA21, &k1}}));
    const auto k3 = f(axpy_stage(x, h, {{d::kA31, &k1}, {d::kA32, &k2}}));
    const auto k4 = f(axpy_stage(x, h, {{d::kA41, &k1}, {d::kA42, &k2}, {d::kA43, &k3}}));
    const auto k5 =
        f(axpy_stage(x, h, {{d::kA51, &k1}, {d::kA52, &k2}, {d::kA53, &k3}, {d::kA54, &k4}}));
    const auto k6 = f(axpy_stage(
        x, h, {{d::kA61, &k1}, {d::kA62, &k2}, {d::kA63, &k3}, {d::kA64, &k4}, {d::kA65, &k5}}));
    x = axpy_stage(x, h,
                   {{d::kB1, &k1}, {d::kB3, &k3}, {d::kB4, &k4}, {d::kB5, &k5}, {d::kB6, &k6}});
    k1 = f(x);
    if (states != nullptr) states->push_back(x);
  }
  return x;
}

/// Classical RK4 on s in [0, 1] with n equal steps, no branching on values.
template <typename T, std::size_t N, typename F>
std::array<T, N> rk4_unit(F&& f, std::array<T, N> x, int n,
                          std::vector<std::array<T, N>>* states = nullptr) {
  const double h = 1.0 / n;
  if (states != nullptr) states->assign(1, x);
  for (int i = 0; i < n; ++i) {
    const auto k1 = f(x);
    const auto k2 = f(axpy_stage(x, 0.5 * h, {{1.0, &k1}}));
    const auto k3 = f(axpy_stage(x, 0.5 * h, {{1.0, &k2}}));
    const auto k4 = f(axpy_stage(x, h, {{1.0, &k3}}));
    x = axpy_stage(x, h / 6.0, {{1.0, &k1}, {2.0, &k2}, {2.0, &k3}, {1.0, &k4}});
    if (states != nullptr) states->push_back(x);
  }
  return x;
}

/// Integration settings of the adaptive path.
struct AdaptiveSettings {
  double rtol = 1e-9, atol = 1e-11;  // the task's defaults (option rtol; atol = rtol / 100)
  int max_steps = 4000;      // per segment; on failure the rest is covered by fallback_steps
  int fallback_steps = 200;  // equal steps (only reached by wild infeasible iterates)
  // > 0: no step-size control at all, this many equal Dormand-Prince steps per thrust segment
  // (fixed_coast_steps per coast): a smooth map of x (no step-sequence changes).
  int fixed_steps = 0, fixed_coast_steps = 0;
};

// ---- the adaptive integrator on arrays ---------------------------------------------------------

/// Stage states and slopes of one Dormand-Prince step: stage[i] is the state at which k[i] was
/// evaluated (i = 0..5); k[6] is f at the 5th-order result (FSAL). S: the scalar type.
template <std::size_t N, typename S = double>
struct Dp45Stages {
  std::array<std::array<S, N>, 6> stage;
  std::array<std::array<S, N>, 7> k;
};

/// One Dormand-Prince step of size h from x with k[0] = f(x) already set; the arithmetic of
/// replay_dp45 (cr3bp_transfer.hpp), so a replay of the same steps gives the same bits.
template <std::size_t N, typename S, typename F>
std::array<S, N> dp45_step_stages(F& f, const std::array<S, N>& x, double h, Dp45Stages<N, S>& s) {
  namespace d = cr3bp::detail;
  auto& k = s.k;
  s.stage[0] = x;
  s.stage[1] = axpy_stage(x, h, {{d::kA21, &k[0]}});
  k[1] = f(s.stage[1]);
  s.stage[2] = axpy_stage(x, h, {{d::kA31, &k[0]}, {d::kA32, &k[1]}});
  k[2] = f(s.stage[2]);
  s.stage[3] = axpy_stage(x, h, {{d::kA41, &k[0]}, {d::kA42, &k[1]}, {d::kA43, &k[2]}});
  k[3] = f(s.stage[3]);
  s.stage[4] =
      axpy_stage(x, h, {{d::kA51, &k[0]}, {d::kA52, &k[1]}, {d::kA53, &k[2]}, {d::kA54, &k[3]}});
  k[4] = f(s.stage[4]);
  s.stage[5] = axpy_stage(
      x, h,
      {{d::kA61, &k[0]}, {d::kA62, &k[1]}, {d::kA63, &k[2]}, {d::kA64, &k[3]}, {d::kA65, &k[4]}});
  k[5] = f(s.stage[5]);
  const std::array<S, N> x5 = axpy_stage(
      x, h, {{d::kB1, &k[0]}, {d::kB3, &k[2]}, {d::kB4, &k[3]}, {d::kB5, &k[4]}, {d::kB6, &k[5]}});
  k[6] = f(x5);
  return x5;
}

/// The state x1 (values) as the scalar type of `like` (constants: the starting-step heuristic
/// only needs values of f).
template <typename S, std::size_t N>
std::array<S, N> seeded_like(const std::array<S, N>& like, const std::array<double, N>& x1) {
  std::array<S, N> out;
  for (std::size_t i = 0; i < N; ++i) out[i] = ds::constant(x1[i], like[i]);
  return out;
}

/// Adaptive Dormand-Prince 5(4) on s in [0, 1] from x0 with the step-size control of
/// cr3bp::propagate_rk45 (Hairer's starting step, cr3bp::detail::PiStepControl; st.rtol,
/// st.atol). Returns the state at s = 1 and, when t != nullptr,
/// the accepted step times. If the budget of st.max_steps (accepted + rejected) runs out, the
/// rest of [0, 1] is covered by st.fallback_steps equal steps (only wild infeasible iterates get
/// there), so every x has a finite, deterministic value. on_step(h, stages) is called for every
/// step taken (accepted or fallback), in order, before the state moves on. fixed > 0: exactly
/// `fixed` equal steps instead, no control. S: the scalar type of the state (double, or a Jet
/// for second derivatives); the step-size control looks at values only (ds::value_of), so any
/// S takes the steps the double propagation takes. One piece on purpose, as the method is
/// written: the stages, the error norm and the step control share the step's state.
template <std::size_t N, typename S, typename F, typename OnStep>
std::array<S, N> dp45_unit(F&& f, const std::array<S, N>& x0, const AdaptiveSettings& st,
                           std::vector<double>* t, OnStep&& on_step, bool* ok = nullptr,
                           int fixed = 0) {
  using A = std::array<S, N>;
  using D = std::array<double, N>;
  const auto values = [](const A& a) {
    D v;
    for (std::size_t i = 0; i < N; ++i) v[i] = value_of(a[i]);
    return v;
  };
  auto scaled_norm = [&](const D& e, const D& xa, const D& xb) {
    double s = 0.0;
    for (std::size_t i = 0; i < N; ++i) {
      const double sc = st.atol + st.rtol * std::max(std::abs(xa[i]), std::abs(xb[i]));
      const double q = e[i] / sc;
      s += q * q;
    }
    return std::sqrt(s / static_cast<double>(N));
  };
  if (t != nullptr) t->assign(1, 0.0);
  if (ok != nullptr) *ok = true;
  A x = x0;
  double s = 0.0;
  Dp45Stages<N, S> stg;
  stg.k[0] = f(x);
  if (fixed > 0) {  // equal steps, no control
    for (int i = 1; i <= fixed; ++i) {
      const double s_next = i == fixed ? 1.0 : static_cast<double>(i) / fixed;
      const double hs = s_next - s;
      const A x5 = dp45_step_stages(f, x, hs, stg);
      on_step(hs, stg);
      x = x5;
      stg.k[0] = stg.k[6];
      s = s_next;
      if (t != nullptr) t->push_back(s);
    }
    return x;
  }
  // Starting step (Hairer, Norsett & Wanner, Sec. II.4).
  double h;
  {
    const D xv = values(x), k0 = values(stg.k[0]);
    const double d0 = scaled_norm(xv, xv, xv);
    const double d1 = scaled_norm(k0, xv, xv);
    double h0 = (d0 < 1e-5 || d1 < 1e-5) ? 1e-6 : 0.01 * d0 / d1;
    h0 = std::min(h0, 1.0);
    D x1;
    for (std::size_t i = 0; i < N; ++i) x1[i] = xv[i] + h0 * k0[i];
    const D f1 = values(f(seeded_like(x, x1)));
    D df;
    for (std::size_t i = 0; i < N; ++i) df[i] = f1[i] - k0[i];
    const double d2 = scaled_norm(df, xv, xv) / h0;
    const double dm = std::max(d1, d2);
    const double h1 = dm <= 1e-15 ? std::max(1e-6, h0 * 1e-3) : std::pow(0.01 / dm, 0.2);
    h = std::min(100.0 * h0, h1);
  }
  namespace d = cr3bp::detail;
  cr3bp::detail::PiStepControl control;
  bool done = false;
  int tried = 0;
  while (tried < st.max_steps) {
    const double s_next = h >= 1.0 - s ? 1.0 : s + h;
    if (s_next == s) break;  // step size underflow
    const double hs = s_next - s;
    ++tried;
    const A x5 = dp45_step_stages(f, x, hs, stg);
    const auto& k = stg.k;
    D e;
    for (std::size_t i = 0; i < N; ++i)
      e[i] = hs *
             (d::kE1 * value_of(k[0][i]) + d::kE3 * value_of(k[2][i]) + d::kE4 * value_of(k[3][i]) +
              d::kE5 * value_of(k[4][i]) + d::kE6 * value_of(k[5][i]) + d::kE7 * value_of(k[6][i]));
    double err = scaled_norm(e, values(x), values(x5));
    if (!std::isfinite(err)) err = 1e10;
    if (err <= 1.0) {
      const double fac = control.accept(err);
      on_step(hs, stg);
      s = s_next;
      x = x5;
      stg.k[0] = stg.k[6];
      if (t != nullptr) t->push_back(s);
      if (s == 1.0) {
        done = true;
        break;
      }
      h = hs * fac;
    } else {
      h = hs * control.reject(err);
    }
  }
  if (!done) {
    if (ok != nullptr) *ok = false;
    const double s0 = s;
    for (int i = 1; i <= st.fallback_steps; ++i) {
      const double s_next = i == st.fallback_steps ? 1.0 : s0 + (1.0 - s0) * i / st.fallback_steps;
      const double hs = s_next - s;
      stg.k[0] = f(x);
      const A x5 = dp45_step_stages(f, x, hs, stg);
      on_step(hs, stg);
      x = x5;
      s = s_next;
      if (t != nullptr) t->push_back(s);
    }
  }
  return x;
}

/// Records the accepted step sequence on s in [0, 1] of a double propagation of f (an array
/// RHS) by dp45_unit (same controller, same fallback). Returns the state at s = 1, which a
/// replay of the steps with T = double reproduces bit for bit.
template <std::size_t N, typename F>
std::array<double, N> record_steps(F&& f, const std::array<double, N>& x0,
                                   const AdaptiveSettings& st, std::vector<double>& t,
                                   bool* ok = nullptr) {
  return dp45_unit(
      f, x0, st, &t, [](double, const Dp45Stages<N>&) {}, ok,
      N == 7 ? st.fixed_steps : st.fixed_coast_steps);
}

/// Fixed data of the transfer: start state (end of the spiral) and the manifold anchor.
struct Anchors {
  State6<double> start{};     // spiral end, rotating frame [LU, LU/TU]
  double start_mass = 0.0;    // [t]
  State6<double> manifold{};  // stable-manifold point next to the halo (arc time 0)
};

/// One integrated piece of the trajectory (for rollouts): normalised times s in [0, 1], the
/// states there, and the signed duration [TU] (negative for the backward half).
struct Piece {
  std::vector<double> s;
  std::vector<State7<double>> x;
  double duration = 0.0;
};

/// The shooting problem, generic in the scalar type. `adaptive` selects the RK45 record/replay
/// path (value branching only on the extracted double values for step-size control) or the
/// fixed-step RK4 rollout with `steps` steps per piece (no value branching at all).
/// On return, fw and bw are the forward and backward midpoint states. One piece on purpose:
/// the forward and backward legs are written side by side, as they mirror each other.
template <typename T, typename P>
void shoot(const Anchors& an, const Dynamics& dyn, const T* x, const P* y, bool adaptive,
           const AdaptiveSettings& st, int steps, State7<T>& fw, State7<T>& bw,
           std::vector<Piece>* pieces = nullptr) {
  using std::sqrt;
  const T& like = x[0];
  const T seg = x[0] * (1.0 / kSegments);
  // Integrates the scalar-T right-hand side f over normalised time s in [0, 1] from s0: adaptive
  // (steps recorded on fd, the double twin of f, from s0d, then replayed with T) or fixed-step
  // RK4. Records the piece when asked (6-states get `mass` appended).
  auto integrate = [&](auto&& f, auto&& fd, const auto& s0, const auto& s0d, const T& dur,
                       const T& mass) {
    using S = std::decay_t<decltype(s0)>;
    constexpr int kDim = static_cast<int>(std::tuple_size_v<S>);
    std::vector<S> states;
    std::vector<S>* sp = pieces != nullptr ? &states : nullptr;
    S out;
    std::vector<double> t;
    if (adaptive) {
      const auto end = record_steps(fd, s0d, st, t);
      // The double value path needs no replay: the recorded end state is the replay's.
      if constexpr (std::is_same_v<T, double>) {
        if (sp == nullptr) {
          out = end;
        } else {
          out = replay_dp45(f, s0, t, sp);
        }
      } else {
        out = replay_dp45(f, s0, t, sp);
      }
    } else {
      out = rk4_unit(f, s0, steps, sp);
      for (int i = 0; i <= steps; ++i) t.push_back(static_cast<double>(i) / steps);
    }
    if (pieces != nullptr) {
      Piece pc;
      pc.s = t;
      pc.duration = value_of(dur);
      for (const auto& st_i : states) {
        State7<double> d;
        for (int i = 0; i < kDim; ++i) d[i] = value_of(st_i[i]);
        if constexpr (kDim == 6) d[6] = value_of(mass);
        pc.x.push_back(d);
      }
      pieces->push_back(std::move(pc));
    }
    return out;
  };
  auto integrate7 = [&](const State7<T>& s0, const std::array<T, 3>& c, const T& cn, const T& dur) {
    // Double copies for the adaptive step control only (the fixed path never needs values:
    // batched tensors have none).
    State7<double> s0d{};
    std::array<double, 3> cd{};
    double cnd = 0.0, dd = 0.0;
    if (adaptive) {
      for (int i = 0; i < 7; ++i) s0d[i] = value_of(s0[i]);
      cd = {value_of(c[0]), value_of(c[1]), value_of(c[2])};
      cnd = value_of(cn);
      dd = value_of(dur);
    }
    auto f = [&](const State7<T>& s) { return thrust_rhs(s, c, cn, dur, dyn); };
    auto fd = [&](const State7<double>& s) { return thrust_rhs(s, cd, cnd, dd, dyn); };
    return integrate(f, fd, s0, s0d, dur, s0[6]);
  };
  auto integrate6 = [&](const State6<double>& s0c, const T& dur, const T& mass) {
    State6<T> s0;
    for (int i = 0; i < 6; ++i) s0[i] = ds::constant(s0c[i], like);
    const double dd = adaptive ? value_of(dur) : 0.0;
    auto f = [&](const State6<T>& s) { return coast_rhs(s, dur, dyn.mu); };
    auto fd = [&](const State6<double>& s) { return coast_rhs(s, dd, dyn.mu); };
    const State6<T> out = integrate(f, fd, s0, s0c, dur, mass);
    State7<T> r;
    for (int i = 0; i < 6; ++i) r[i] = out[i];
    r[6] = mass;
    return r;
  };
  auto control = [&](int i, std::array<T, 3>& c, T& cn) {
    const T* u = x + 4 + 3 * i;
    c = {y[0] * u[0], y[0] * u[1], y[0] * u[2]};
    cn = y[0] * sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2] + kThrottleEps * kThrottleEps);
  };
  // Forward half: initial coast along the start orbit, then segments 1..10.
  fw = integrate6(an.start, x[1], ds::constant(an.start_mass, like));
  for (int i = 0; i < kHalf; ++i) {
    std::array<T, 3> c;
    T cn;
    control(i, c, cn);
    fw = integrate7(fw, c, cn, seg);
  }
  // Backward half: from the manifold anchor back along the manifold for t_coast_final (the
  // arrival point), with mass m_f, then segments 20..11 backward in time.
  const T back_coast = -x[2];
  bw = integrate6(an.manifold, back_coast, x[3]);
  const T back_seg = -seg;
  for (int i = kSegments - 1; i >= kHalf; --i) {
    std::array<T, 3> c;
    T cn;
    control(i, c, cn);
    bw = integrate7(bw, c, cn, back_seg);
  }
}

}  // namespace cr3bp_task

namespace cr3bp_task {

/// The definition choices of the start and the end of the transfer (README.md, "Definition").
struct Definition {
  // GTO at the start of the spiral (departing at apogee; rotating and inertial axes aligned).
  double gto_a_km = 24510.0, gto_e = 0.7234598, gto_i_deg = 15.0, gto_raan_deg = 0.0,
         gto_argp_deg = 0.0, gto_nu_deg = 180.0, gto_theta_deg = 0.0;
  // Spiral: 1 N along the rotating-frame velocity from 1000 kg until C = C(L1) + spiral_dc.
  double spiral_dc = 0.1;
  // Halo: L1, northern, C = C(L1) - halo_dc. Stable manifold: interior branch (side -1, towards
  // the Earth), phase tau, displacement d.
  double halo_dc = 0.02;
  cr3bp::HaloFamily family = cr3bp::HaloFamily::kNorthern;
  int manifold_side = -1;
  double manifold_tau = 0.25;
  double manifold_d_km = 50.0;
  double manifold_plot_tu = 15.0;  // length of the manifold arc drawn in the scene
};

/// Everything computed once at construction.
struct Setup {
  Definition def;
  Dynamics dyn;
  Anchors anchors;
  double c_l1 = 0.0, c_spiral_end = 0.0;
  double spiral_duration = 0.0;     // [TU]
  cr3bp::Vec6 gto_apogee;           // rotating-frame state at the spiral start
  std::vector<cr3bp::Vec7> spiral;  // spiral states (dense, accepted steps)
  std::vector<double> spiral_t;     // [TU]
  cr3bp::PeriodicOrbit halo;
  cr3bp::MonodromyAnalysis mon;
  std::vector<cr3bp::Vec6> halo_states;  // one period, accepted steps
  cr3bp::ManifoldArc arc;                // stable manifold arc (backward in time)
  std::vector<cr3bp::Vec6> start_orbit;  // ballistic start orbit for 15 TU
  double halo_ax_km = 0.0, halo_ay_km = 0.0, halo_az_km = 0.0;
};

// One piece on purpose: the transfer's geometry built in order (spiral, halo orbit, its
// manifold, the start orbit), each part from the one before.
inline Setup build_setup(const Definition& def = {}) {
  using cr3bp::Vec6;
  using cr3bp::Vec7;
  const cr3bp::System sys = cr3bp::System::EarthMoon();
  const double mu = sys.mu, deg = M_PI / 180.0;
  Setup su;
  su.def = def;
  su.dyn = Dynamics::earth_moon();
  su.c_l1 = cr3bp::jacobi_of_lagrange_point(1, mu);
  // --- spiral ---
  cr3bp::KeplerElements el;
  el.a = def.gto_a_km;
  el.e = def.gto_e;
  el.i = def.gto_i_deg * deg;
  el.raan = def.gto_raan_deg * deg;
  el.argp = def.gto_argp_deg * deg;
  el.nu = def.gto_nu_deg * deg;
  su.gto_apogee = cr3bp::kepler_to_rotating(el, def.gto_theta_deg * deg, sys);
  const cr3bp::LowThrustParams lp{mu, sys.thrust_to_accel(kSpiralThrustN, kInitialMassKg),
                                  sys.isp_to_exhaust_velocity(kIspS), 0.0};
  auto fs = [&](double, const Vec7& s) {
    const cr3bp::Vec3 v = s.segment<3>(3);
    return cr3bp::low_thrust_rhs<double>(s, cr3bp::Vec3(v / v.norm()), lp);
  };
  cr3bp::Rk45Options o;
  o.rtol = 1e-12;
  o.atol = 1e-12;
  o.max_steps = 2000000;
  o.dense = true;
  Vec7 s0;
  s0 << su.gto_apogee, 1.0;
  const double c_stop = su.c_l1 + def.spiral_dc;
  // Propagate until the fuel is gone at the latest (700 kg at 1 N: 17.9 TU).
  const double t_burnout = (1.0 - kDryMassKg / kInitialMassKg) /
                           sys.mass_flow_to_nd(kSpiralThrustN, kIspS, kInitialMassKg);
  auto r = cr3bp::propagate_rk45(fs, s0, 0.0, t_burnout, o);
  std::size_t k = 1;
  while (k < r.states.size() && cr3bp::jacobi(Vec6(r.states[k].head<6>()), mu) > c_stop) ++k;
  if (k == r.states.size()) throw std::runtime_error("cr3bp task: spiral never reaches C_stop");
  // Bisection on the time inside the last step.
  double lo = 0.0, hi = r.steps.t[k] - r.steps.t[k - 1];
  cr3bp::Rk45Options oi = o;
  oi.dense = false;
  Vec7 end = r.states[k];
  for (int it = 0; it < 100 && hi - lo > 1e-15; ++it) {
    const double mid = 0.5 * (lo + hi);
    const auto rr = cr3bp::propagate_rk45(fs, Vec7(r.states[k - 1]), 0.0, mid, oi);
    if (cr3bp::jacobi(Vec6(rr.x.head<6>()), mu) > c_stop) {
      lo = mid;
    } else {
      hi = mid;
      end = rr.x;
    }
  }
  su.spiral_duration = r.steps.t[k - 1] + hi;
  su.spiral.assign(r.states.begin(), r.states.begin() + static_cast<std::ptrdiff_t>(k));
  su.spiral_t.assign(r.steps.t.begin(), r.steps.t.begin() + static_cast<std::ptrdiff_t>(k));
  su.spiral.push_back(end);
  su.spiral_t.push_back(su.spiral_duration);
  for (int i = 0; i < 6; ++i) su.anchors.start[i] = end(i);
  su.anchors.start_mass = end(6);
  su.c_spiral_end = cr3bp::jacobi(Vec6(end.head<6>()), mu);
  // --- halo and manifold ---
  su.halo = cr3bp::halo_with_jacobi(1, def.family, su.c_l1 - def.halo_dc, mu);
  su.mon = cr3bp::monodromy(su.halo, mu);
  cr3bp::Rk45Options oh;
  oh.rtol = 1e-12;
  oh.atol = 1e-12;
  oh.dense = true;
  oh.h_max = su.halo.period / 200.0;
  su.halo_states = cr3bp::propagate(su.halo.x0, 0.0, su.halo.period, mu, oh).states;
  double xmin = 1e300, xmax = -1e300;
  for (const Vec6& s : su.halo_states) {
    xmin = std::min(xmin, s(0));
    xmax = std::max(xmax, s(0));
    su.halo_ay_km = std::max(su.halo_ay_km, std::abs(s(1)) * sys.lu_km);
    su.halo_az_km = std::max(su.halo_az_km, std::abs(s(2)) * sys.lu_km);
  }
  su.halo_ax_km = 0.5 * (xmax - xmin) * sys.lu_km;
  su.arc = cr3bp::manifold_arc(su.halo, su.mon, mu, cr3bp::ManifoldKind::kStable, def.manifold_side,
                               def.manifold_tau, sys.length_to_nd(def.manifold_d_km),
                               def.manifold_plot_tu);
  for (int i = 0; i < 6; ++i) su.anchors.manifold[i] = su.arc.x.front()(i);
  cr3bp::Rk45Options ob;
  ob.rtol = 1e-12;
  ob.atol = 1e-12;
  ob.dense = true;
  ob.h_max = 0.02;
  Vec6 st;
  for (int i = 0; i < 6; ++i) st(i) = su.anchors.start[i];
  su.start_orbit = cr3bp::propagate(st, 0.0, 15.0, mu, ob).states;
  return su;
}

}  // namespace cr3bp_task

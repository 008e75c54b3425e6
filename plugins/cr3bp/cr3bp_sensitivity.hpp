// cr3bp_sensitivity.hpp — values and exact first derivatives of the cr3bp transfer by chained
// per-piece sensitivities (the scheme of pykep's Sims-Flanagan legs and of NASA EMTG, written
// for this task's forward-backward shooting).
//
// The value path of the task integrates every piece (2 coasts, 20 constant-thrust segments) on
// normalised time s in [0, 1] with an adaptive Dormand-Prince 5(4) (dp45_unit below). Its
// derivatives here are exact for that discrete map: the variational equations are carried
// through every Runge-Kutta stage of every accepted step (same steps, same tableau), so they
// equal forward-mode AD of the value path (the generic ceres::Jet path of ds::AutoDiffTask,
// kept as the reference in tests/tasks/cr3bp_task_test.cpp) up to rounding.
//
// Per thrust segment the sensitivity Z = d(state out)/d(state in, c, |c|_eps, duration) is a
// 7 x 12 matrix (7 x 7 STM, 7 x 3 thrust vector c = y u, 7 x 1 throttle norm, 7 x 1 duration);
// per coast only the 6 x 1 duration column is needed (its start state is fixed). The halves are
// then chained with 7 x 7 products into d(midpoint state)/dx (7 x 64), forward from the spiral
// end and backward from the manifold anchor. Units: those of cr3bp_transfer.hpp.
//
// Cost (build/bench/ds_task_eval cr3bp, README.md): one Jacobian costs a small multiple of one
// value evaluation instead of 4 passes of 16-wide Jets through every piece.
//
// Example:
//   State7<double> fw, bw;
//   MidpointJacobian dfw, dbw;
//   shoot_with_jacobian(anchors, dyn, x, y, settings, fw, bw, &dfw, &dbw);
//   // dh/dx = dfw - dbw (7 x 64); dfw == nullptr: values only (no derivative work at all).
#pragma once

#include <array>
#include <cmath>
#include <cstddef>
#include <type_traits>
#include <vector>

#include "cr3bp_transfer.hpp"

namespace cr3bp_task {

// ---- local linearisation of the right-hand sides ----------------------------------------------

/// d(gravity + centrifugal acceleration)/d(position) of the softened CR3BP at r: the symmetric
/// 3 x 3 matrix (xx, xy, xz, yy, yz, zz). Coriolis terms (d ax/d vy = 2, d ay/d vx = -2) are
/// added by the callers.
template <typename S>
std::array<S, 6> gravity_gradient(const S& px, const S& py, const S& pz, double mu) {
  using std::sqrt;
  const S dx1 = px + mu, dx2 = px - (1.0 - mu);
  const S yz2 = py * py + pz * pz;
  const S r1sq = dx1 * dx1 + yz2 + kSoft2, r2sq = dx2 * dx2 + yz2 + kSoft2;
  const S k1 = (1.0 - mu) / (r1sq * sqrt(r1sq)), k2 = mu / (r2sq * sqrt(r2sq));
  const S q1 = 3.0 * k1 / r1sq, q2 = 3.0 * k2 / r2sq, q = q1 + q2, kk = k1 + k2;
  return {1.0 - kk + q1 * dx1 * dx1 + q2 * dx2 * dx2,
          (q1 * dx1 + q2 * dx2) * py,
          (q1 * dx1 + q2 * dx2) * pz,
          1.0 - kk + q * py * py,
          q * py * pz,
          -kk + q * pz * pz};
}

/// The thrust acceleration per N of thrust at mass m, k(m) = accel / m_eff(m) with m_eff = m_lo +
/// w softplus((m - m_lo) / w) (thrust_rhs), and its slope dk/dm.
template <typename S>
void thrust_factor(const S& m, const Dynamics& dyn, S& k, S& dkdm) {
  using std::exp;
  using std::log;
  const S zf = (m - kMassFloor) * (1.0 / kMassFloorWidth);
  const S m_eff = kMassFloor + kMassFloorWidth * log(1.0 + exp(zf));
  k = dyn.accel_per_newton / m_eff;
  dkdm = -k / m_eff / (1.0 + exp(-zf));
}

// ---- per-piece sensitivities ------------------------------------------------------------------

/// Column layout of a thrust segment's sensitivity Z (7 rows x 12 columns).
inline constexpr int kZState = 0;   // columns 0..6: d/d(state in) (r, v, m)
inline constexpr int kZThrust = 7;  // columns 7..9: d/d c (the thrust vector y u [N])
inline constexpr int kZNorm = 10;   // column 10: d/d |c|_eps
inline constexpr int kZDur = 11;    // column 11: d/d duration (signed, TU)
inline constexpr int kZCols = 12;
template <typename S = double>
using ThrustSens = std::array<std::array<S, kZCols>, 7>;

/// The local linearisation of thrust_rhs at one stage state, unscaled by the duration:
/// G = d(gravity + centrifugal)/d(position) (xx, xy, xz, yy, yz, zz), k = accel / m_eff(m) and
/// dk/dm, and f = the right-hand side per unit duration (rows 0..5, the duration column).
template <typename S = double>
struct StageLinearisation {
  std::array<S, 6> G;
  S k, dkdm;
  std::array<S, 6> f;
};

/// Dormand-Prince coefficients as tables: a (stages 1..6) and the 5th-order weights b.
struct Dp45Tables {
  double a[6][5];
  double b[6];
};
inline constexpr Dp45Tables kDp45 = {
    {{0, 0, 0, 0, 0},
     {cr3bp::detail::kA21, 0, 0, 0, 0},
     {cr3bp::detail::kA31, cr3bp::detail::kA32, 0, 0, 0},
     {cr3bp::detail::kA41, cr3bp::detail::kA42, cr3bp::detail::kA43, 0, 0},
     {cr3bp::detail::kA51, cr3bp::detail::kA52, cr3bp::detail::kA53, cr3bp::detail::kA54, 0},
     {cr3bp::detail::kA61, cr3bp::detail::kA62, cr3bp::detail::kA63, cr3bp::detail::kA64,
      cr3bp::detail::kA65}},
    {cr3bp::detail::kB1, 0.0, cr3bp::detail::kB3, cr3bp::detail::kB4, cr3bp::detail::kB5,
     cr3bp::detail::kB6}};

// The sensitivity update is pure multiply-add work on 7 x 12 matrices: on x86-64 it is also
// compiled for AVX2 + FMA and picked at load time (the values never go through it, so they
// stay bit for bit those of the value path). Not in AddressSanitizer builds (no ifunc there).
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && \
    !defined(__SANITIZE_ADDRESS__)
#define CR3BP_SENS_CLONES __attribute__((target_clones("arch=x86-64-v3", "default"), noinline))
#else
#define CR3BP_SENS_CLONES
#endif

/// Advances the segment sensitivity Z (7 x 12) over one Dormand-Prince step of size h whose
/// six stages have the linearisations lin: dX_i = Z + h sum_j a_ij dK_j, dK_i = dur (A_i dX_i)
/// + (direct terms of c, |c|_eps and the duration), Z += h sum_i b_i dK_i. c: thrust vector,
/// dur: signed duration, flow: mass flow per N at full throttle, cn: |c|_eps.
// always_inline: inlined into each clone of thrust_sensitivity_step, so the AVX2 + FMA clone
// really runs this body with those instructions (a call would run the default code).
template <typename S>
[[gnu::always_inline]] inline void thrust_sensitivity_step_impl(ThrustSens<S>& Z, double h,
                                                                const StageLinearisation<S>* lin,
                                                                const S* c, const S& cn,
                                                                const S& dur, double flow) {
  const S mdot = -flow * cn;  // d m/d t per unit duration
  // The mass slope of every stage is the same vector e6 (only |c|_eps and the duration move
  // it), so the mass row of any stage's dX is Z[6] + (h sum_j a_ij) e6.
  S dk[6][6][kZCols];  // rows 0..5 of each stage's dK
  for (int i = 0; i < 6; ++i) {
    S dx[6][kZCols];
    for (int r = 0; r < 6; ++r)
      for (int col = 0; col < kZCols; ++col) dx[r][col] = Z[r][col];
    double node = 0.0;
    for (int j = 0; j < i; ++j) {
      const double w = h * kDp45.a[i][j];
      node += kDp45.a[i][j];
      for (int r = 0; r < 6; ++r)
        for (int col = 0; col < kZCols; ++col) dx[r][col] += w * dk[j][r][col];
    }
    S dm[kZCols];
    for (int col = 0; col < kZCols; ++col) dm[col] = Z[6][col];
    dm[kZNorm] += h * node * (-dur * flow);
    dm[kZDur] += h * node * mdot;
    const StageLinearisation<S>& L = lin[i];
    const S m0 = L.dkdm * c[0], m1 = L.dkdm * c[1], m2 = L.dkdm * c[2];
    S(&out)[6][kZCols] = dk[i];
    for (int col = 0; col < kZCols; ++col) {
      const S rx = dx[0][col], ry = dx[1][col], rz = dx[2][col];
      const S vx = dx[3][col], vy = dx[4][col], mm = dm[col];
      out[0][col] = dur * vx;
      out[1][col] = dur * vy;
      out[2][col] = dur * dx[5][col];
      out[3][col] = dur * (L.G[0] * rx + L.G[1] * ry + L.G[2] * rz + 2.0 * vy + m0 * mm);
      out[4][col] = dur * (L.G[1] * rx + L.G[3] * ry + L.G[4] * rz - 2.0 * vx + m1 * mm);
      out[5][col] = dur * (L.G[2] * rx + L.G[4] * ry + L.G[5] * rz + m2 * mm);
    }
    for (int r = 0; r < 3; ++r) out[3 + r][kZThrust + r] += dur * L.k;
    for (int r = 0; r < 6; ++r) out[r][kZDur] += L.f[r];
  }
  for (int i = 0; i < 6; ++i) {
    const double w = h * kDp45.b[i];
    if (w == 0.0) continue;
    for (int r = 0; r < 6; ++r)
      for (int col = 0; col < kZCols; ++col) Z[r][col] += w * dk[i][r][col];
  }
  // Mass row: the weights b sum to 1 over the step.
  Z[6][kZNorm] += h * (-dur * flow);
  Z[6][kZDur] += h * mdot;
}

/// thrust_sensitivity_step_impl for doubles, also compiled for AVX2 + FMA.
CR3BP_SENS_CLONES inline void thrust_sensitivity_step(ThrustSens<double>& Z, double h,
                                                      const StageLinearisation<double>* lin,
                                                      const double* c, double cn, double dur,
                                                      double flow) {
  thrust_sensitivity_step_impl(Z, h, lin, c, cn, dur, flow);
}

/// Integrates one thrust segment (thrust_rhs with constant c, cn, duration dur) from s0 and,
/// when z != nullptr, its sensitivity Z (7 x 12, layout above) through every stage.
template <typename S>
State7<S> thrust_piece(const State7<S>& s0, const std::array<S, 3>& c, const S& cn, const S& dur,
                       const Dynamics& dyn, const AdaptiveSettings& st, ThrustSens<S>* z) {
  auto f = [&](const State7<S>& s) { return thrust_rhs(s, c, cn, dur, dyn); };
  if (z == nullptr)
    return dp45_unit(
        f, s0, st, nullptr, [](double, const Dp45Stages<7, S>&) {}, nullptr, st.fixed_steps);
  ThrustSens<S>& Z = *z;
  for (auto& row : Z) row.fill(ds::constant(0.0, dur));
  for (int i = 0; i < 7; ++i) Z[i][kZState + i] = ds::constant(1.0, dur);
  const auto on_step = [&](double h, const Dp45Stages<7, S>& sg) {
    StageLinearisation<S> lin[6];
    for (int i = 0; i < 6; ++i) {
      const State7<S>& X = sg.stage[i];
      StageLinearisation<S>& L = lin[i];
      L.G = gravity_gradient(X[0], X[1], X[2], dyn.mu);
      thrust_factor(X[6], dyn, L.k, L.dkdm);
      // d f/d duration: the unscaled right-hand side (sg.k[i] = dur * f(X)).
      L.f[0] = X[3];
      L.f[1] = X[4];
      L.f[2] = X[5];
      if (value_of(dur) != 0.0) {
        for (int r = 3; r < 6; ++r) L.f[r] = sg.k[i][r] / dur;
      } else {
        const State7<S> fu = thrust_rhs(X, c, cn, ds::constant(1.0, dur), dyn);
        for (int r = 3; r < 6; ++r) L.f[r] = fu[r];
      }
    }
    if constexpr (std::is_same_v<S, double>)
      thrust_sensitivity_step(Z, h, lin, c.data(), cn, dur, dyn.flow_per_newton);
    else
      thrust_sensitivity_step_impl(Z, h, lin, c.data(), cn, dur, dyn.flow_per_newton);
  };
  return dp45_unit(f, s0, st, nullptr, on_step, nullptr, st.fixed_steps);
}

/// Integrates a ballistic coast of (signed) duration dur from the fixed state s0 and, when
/// dz != nullptr, d(state out)/d(duration) (6 values) through every stage.
template <typename S>
State6<S> coast_piece(const State6<S>& s0, const S& dur, double mu, const AdaptiveSettings& st,
                      std::array<S, 6>* dz) {
  auto f = [&](const State6<S>& s) { return coast_rhs(s, dur, mu); };
  if (dz == nullptr)
    return dp45_unit(
        f, s0, st, nullptr, [](double, const Dp45Stages<6, S>&) {}, nullptr, st.fixed_coast_steps);
  std::array<S, 6>& Z = *dz;
  Z.fill(ds::constant(0.0, dur));
  const auto& kA = kDp45.a;
  const auto& kB = kDp45.b;
  const auto on_step = [&](double h, const Dp45Stages<6, S>& sg) {
    std::array<S, 6> dk[6];
    for (int i = 0; i < 6; ++i) {
      std::array<S, 6> dx = Z;
      for (int j = 0; j < i; ++j)
        for (int r = 0; r < 6; ++r) dx[r] += h * kA[i][j] * dk[j][r];
      const State6<S>& X = sg.stage[i];
      const std::array<S, 6> G = gravity_gradient(X[0], X[1], X[2], mu);
      State6<S> fu;
      if (value_of(dur) != 0.0) {
        for (int r = 0; r < 6; ++r) fu[r] = sg.k[i][r] / dur;
      } else {
        fu = coast_rhs(X, ds::constant(1.0, dur), mu);
      }
      // The unscaled velocity rows are exact (f = dur * v): use the state itself.
      fu[0] = X[3];
      fu[1] = X[4];
      fu[2] = X[5];
      dk[i][0] = dur * dx[3] + fu[0];
      dk[i][1] = dur * dx[4] + fu[1];
      dk[i][2] = dur * dx[5] + fu[2];
      dk[i][3] = dur * (G[0] * dx[0] + G[1] * dx[1] + G[2] * dx[2] + 2.0 * dx[4]) + fu[3];
      dk[i][4] = dur * (G[1] * dx[0] + G[3] * dx[1] + G[4] * dx[2] - 2.0 * dx[3]) + fu[4];
      dk[i][5] = dur * (G[2] * dx[0] + G[4] * dx[1] + G[5] * dx[2]) + fu[5];
    }
    for (int i = 0; i < 6; ++i)
      for (int r = 0; r < 6; ++r) Z[r] += h * kB[i] * dk[i][r];
  };
  return dp45_unit(f, s0, st, nullptr, on_step, nullptr, st.fixed_coast_steps);
}

// ---- the chained transfer ---------------------------------------------------------------------

/// The thrust vector c = y u of a segment and its throttle norm cn = y |u|_eps (the arithmetic of
/// shoot()); returns |u|_eps.
template <typename S>
S segment_thrust(const S* u, double y, std::array<S, 3>& c, S& cn) {
  using std::sqrt;
  c = {y * u[0], y * u[1], y * u[2]};
  const S nrm = sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2] + kThrottleEps * kThrottleEps);
  cn = y * nrm;
  return nrm;
}

/// d(midpoint state)/dx: 7 rows (x, y, z, vx, vy, vz, m) x kNumVariables columns, row-major.
template <typename S = double>
using MidpointJacobian = std::array<std::array<S, kNumVariables>, 7>;

/// The pieces' shared parts: controls of segment i (c = y u, cn = y |u|_eps and d cn/du), and
/// the chaining D <- Z_state D + the segment's own columns (its controls and the burn time).
template <typename S>
struct HalfChain {
  const S* x;
  const double* y;
  ThrustSens<S> z;

  void control(int i, std::array<S, 3>& c, S& cn, std::array<S, 3>& dcn) const {
    const S* u = x + 4 + 3 * i;
    const S nrm = segment_thrust(u, y[0], c, cn);
    for (int j = 0; j < 3; ++j) dcn[j] = y[0] * u[j] / nrm;
  }

  void chain(MidpointJacobian<S>& D, int i, const std::array<S, 3>& dcn, double dseg) const {
    MidpointJacobian<S> out;
    const S zero = ds::constant(0.0, x[0]);
    for (int r = 0; r < 7; ++r) {
      out[r].fill(zero);
      for (int k = 0; k < 7; ++k) {
        const S& a = z[r][kZState + k];
        if constexpr (std::is_same_v<S, double>) {
          if (a == 0.0) continue;  // (a Jet with value 0 may still carry derivatives)
        }
        for (int col = 0; col < kNumVariables; ++col) out[r][col] += a * D[k][col];
      }
      for (int j = 0; j < 3; ++j)
        out[r][4 + 3 * i + j] += z[r][kZThrust + j] * y[0] + z[r][kZNorm] * dcn[j];
      out[r][0] += z[r][kZDur] * dseg;
    }
    D = out;
  }

  State6<S> constant_state(const State6<double>& v) const {
    State6<S> out;
    for (int i = 0; i < 6; ++i) out[i] = ds::constant(v[i], x[0]);
    return out;
  }
};

/// The forward half of shoot() (adaptive): the initial coast along the start orbit, then
/// segments 1..10; it depends on x[0], x[1] and u_1..u_10 only. With dfw: d(fw)/dx.
template <typename S>
void forward_half(const Anchors& an, const Dynamics& dyn, const S* x, const double* y,
                  const AdaptiveSettings& st, State7<S>& fw,
                  std::type_identity_t<MidpointJacobian<S>>* dfw) {
  HalfChain<S> hc{x, y, {}};
  std::array<S, 6> zc;
  const S seg = x[0] * (1.0 / kSegments);
  const State6<S> s =
      coast_piece(hc.constant_state(an.start), x[1], dyn.mu, st, dfw ? &zc : nullptr);
  for (int i = 0; i < 6; ++i) fw[i] = s[i];
  fw[6] = ds::constant(an.start_mass, x[0]);
  if (dfw) {
    for (auto& row : *dfw) row.fill(ds::constant(0.0, x[0]));
    for (int r = 0; r < 6; ++r) (*dfw)[r][1] = zc[r];
  }
  for (int i = 0; i < kHalf; ++i) {
    std::array<S, 3> c, dcn;
    S cn;
    hc.control(i, c, cn, dcn);
    fw = thrust_piece(fw, c, cn, seg, dyn, st, dfw ? &hc.z : nullptr);
    if (dfw) hc.chain(*dfw, i, dcn, 1.0 / kSegments);
  }
}

/// The backward half of shoot() (adaptive): from the manifold anchor back for t_coast_final
/// with mass m_f, then segments 20..11 backward in time; it depends on x[0], x[2], x[3] and
/// u_11..u_20 only. With dbw: d(bw)/dx.
template <typename S>
void backward_half(const Anchors& an, const Dynamics& dyn, const S* x, const double* y,
                   const AdaptiveSettings& st, State7<S>& bw,
                   std::type_identity_t<MidpointJacobian<S>>* dbw) {
  HalfChain<S> hc{x, y, {}};
  std::array<S, 6> zc;
  const S seg = x[0] * (1.0 / kSegments);
  const S back_coast = -x[2];
  const State6<S> s =
      coast_piece(hc.constant_state(an.manifold), back_coast, dyn.mu, st, dbw ? &zc : nullptr);
  for (int i = 0; i < 6; ++i) bw[i] = s[i];
  bw[6] = x[3];
  if (dbw) {
    for (auto& row : *dbw) row.fill(ds::constant(0.0, x[0]));
    for (int r = 0; r < 6; ++r) (*dbw)[r][2] = -zc[r];
    (*dbw)[6][3] = ds::constant(1.0, x[0]);
  }
  const S back_seg = -seg;
  for (int i = kSegments - 1; i >= kHalf; --i) {
    std::array<S, 3> c, dcn;
    S cn;
    hc.control(i, c, cn, dcn);
    bw = thrust_piece(bw, c, cn, back_seg, dyn, st, dbw ? &hc.z : nullptr);
    if (dbw) hc.chain(*dbw, i, dcn, -1.0 / kSegments);
  }
}

/// The value path of shoot() (adaptive), and, when dfw and dbw are given, the exact Jacobians of
/// the forward and backward midpoint states with respect to x. With S = double the values
/// equal shoot<double>(..., adaptive = true, ...) bit for bit; with S = ceres::Jet seeded on
/// some variables the Jacobians carry their derivatives, i.e. columns of second derivatives
/// (add_midpoint_hessian_by_jets in cr3bp_hessian.hpp, the reference of the Hessian).
template <typename S>
void shoot_with_jacobian(const Anchors& an, const Dynamics& dyn, const S* x, const double* y,
                         const AdaptiveSettings& st, State7<S>& fw, State7<S>& bw,
                         std::type_identity_t<MidpointJacobian<S>>* dfw,
                         std::type_identity_t<MidpointJacobian<S>>* dbw) {
  const bool jac = dfw != nullptr && dbw != nullptr;
  forward_half(an, dyn, x, y, st, fw, jac ? dfw : nullptr);
  backward_half(an, dyn, x, y, st, bw, jac ? dbw : nullptr);
}

/// The variables each half depends on: the forward half x[0], x[1], u_1..u_10 (x[4..33]), the
/// backward half x[0], x[2], x[3], u_11..u_20 (x[34..63]).
inline std::vector<int> forward_variables() {
  std::vector<int> v{0, 1};
  for (int i = 4; i < 4 + 3 * kHalf; ++i) v.push_back(i);
  return v;
}
inline std::vector<int> backward_variables() {
  std::vector<int> v{0, 2, 3};
  for (int i = 4 + 3 * kHalf; i < kNumVariables; ++i) v.push_back(i);
  return v;
}

}  // namespace cr3bp_task

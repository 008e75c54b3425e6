// cr3bp_hessian.hpp — the exact Hessian of lambda^T h for the cr3bp transfer (h = forward minus
// backward midpoint state) by per-piece second-order adjoints (issue 41).
//
// Each half of the shooting is a chain of pieces s_{k+1} = Phi_k(s_k, u_k, d_k): a coast (its
// only input is its duration), then 10 thrust segments with the state s_k (7), their own control
// u_k (3) and the duration d = +-t_burn / 20. For L = w^T s_N (w = +-lambda_h) the Hessian is
//   H = sum_k J_k^T M_k J_k,  M_k = d2 (p_{k+1}^T Phi_k) / d(s_k, u_k, d_k)^2  (11 x 11),
// where p_{k+1} = dL/ds_{k+1} is the costate after the piece and J_k = d(s_k, u_k, d_k)/dx the
// Jacobian of the piece's inputs (the chained D of cr3bp_sensitivity.hpp for s_k, unit rows for
// u_k and d_k): the inputs u_k and d_k are linear in x, and the curvature of s_k(x) is counted by
// the pieces before. M_k comes from the adjoint (reverse) sweep of the piece's Dormand-Prince
// steps with a 7-vector costate, run on 11-wide Jets seeded on the piece's own inputs: the
// forward pass on those Jets records the stage states (same values, hence the same accepted
// steps, as the value path) and the piece's Jacobian Z = d(s_{k+1})/d(s_k, u_k, d_k); the
// reverse pass gives p_k^T = p_{k+1}^T dPhi_k/ds_k (value) and M_k (derivatives). The coast is
// the same with 1-wide Jets. This is exact for the discrete map the value path computes and is
// compared with the generic Jet Hessian in tests/tasks/cr3bp_task_test.cpp.
//
// Example:
//   ds::Mat hess = ds::Mat::Zero(kNumVariables, kNumVariables);
//   add_half_hessian(anchors, dyn, x, y, settings, true, lambda_h, hess);   // + lambda^T fw
//   add_half_hessian(anchors, dyn, x, y, settings, false, lambda_h, hess);  // - lambda^T bw
#pragma once

#include <array>
#include <cstddef>
#include <vector>

#include "cr3bp_sensitivity.hpp"
#include "diffusolve/types.hpp"

namespace cr3bp_task {

/// The inputs of a thrust segment for its second derivatives: state in (0..6), u (7..9) and the
/// signed duration (10).
inline constexpr int kPieceInputs = 11;
inline constexpr int kPieceU = 7, kPieceDur = 10;
using SegmentJet = ceres::Jet<double, kPieceInputs>;
using CoastJet = ceres::Jet<double, 1>;

/// The accepted (or fallback, or equal) steps of one integrated piece: sizes and stage states.
template <typename S, std::size_t N>
struct PieceTape {
  std::vector<double> h;
  std::vector<std::array<std::array<S, N>, 6>> stages;
};

/// Integrates f over s in [0, 1] from s0 as the value path does (dp45_unit; `fixed` equal steps
/// if > 0) and records its steps on tape.
template <typename S, std::size_t N, typename F>
std::array<S, N> taped_dp45(F&& f, const std::array<S, N>& s0, const AdaptiveSettings& st,
                            int fixed, PieceTape<S, N>& tape) {
  tape.h.clear();
  tape.stages.clear();
  const auto record = [&](double h, const Dp45Stages<N, S>& sg) {
    tape.h.push_back(h);
    tape.stages.push_back(sg.stage);
  };
  return dp45_unit(f, s0, st, nullptr, record, nullptr, fixed);
}

/// kb^T df/dX of the right-hand side f = dur F(X) at the stage state X (coast_rhs for N = 6,
/// thrust_rhs with thrust c and norm cn for N = 7); adds kb^T df/d(c, cn, dur) to cb, cnb and
/// durb (cb and cnb only for N = 7).
template <typename S, std::size_t N>
std::array<S, N> rhs_vjp(const std::array<S, N>& X, const std::array<S, N>& kb, const S* c,
                         const S& cn, const S& dur, const Dynamics& dyn, S* cb, S& cnb, S& durb) {
  std::array<S, 3> a;
  ballistic_accel(X[0], X[1], X[2], X[3], X[4], dyn.mu, a[0], a[1], a[2]);
  const std::array<S, 6> G = gravity_gradient(X[0], X[1], X[2], dyn.mu);
  const std::array<S, 3> b = {dur * kb[3], dur * kb[4], dur * kb[5]};
  const S &b3 = b[0], &b4 = b[1], &b5 = b[2];
  std::array<S, N> xb;
  xb[0] = G[0] * b3 + G[1] * b4 + G[2] * b5;
  xb[1] = G[1] * b3 + G[3] * b4 + G[4] * b5;
  xb[2] = G[2] * b3 + G[4] * b4 + G[5] * b5;
  xb[3] = dur * kb[0] - 2.0 * b4;  // Coriolis: d ay/d vx = -2
  xb[4] = dur * kb[1] + 2.0 * b3;  // d ax/d vy = 2
  xb[5] = dur * kb[2];
  if constexpr (N == 7) {
    S k, dkdm;
    thrust_factor(X[6], dyn, k, dkdm);
    for (int j = 0; j < 3; ++j) {
      a[j] += k * c[j];
      cb[j] += k * b[j];
    }
    xb[6] = dkdm * (c[0] * b3 + c[1] * b4 + c[2] * b5);
    cnb += -dyn.flow_per_newton * dur * kb[6];
    durb += -dyn.flow_per_newton * cn * kb[6];
  }
  durb += X[3] * kb[0] + X[4] * kb[1] + X[5] * kb[2] + a[0] * kb[3] + a[1] * kb[4] + a[2] * kb[5];
  return xb;
}

/// The adjoint sweep of a taped piece: lam is d L/d(state out) on entry and d L/d(state in) on
/// return; vjp(X, kb) returns kb^T df/dX at a stage state X (and accumulates the parameters').
template <typename S, std::size_t N, typename Vjp>
void reverse_dp45(const PieceTape<S, N>& tape, std::array<S, N>& lam, Vjp&& vjp) {
  for (std::size_t n = tape.h.size(); n-- > 0;) {
    const double h = tape.h[n];
    std::array<std::array<S, N>, 6> xb;  // d L / d(stage state i)
    for (int i = 5; i >= 0; --i) {
      // d L / d k_i: through the step's result (weight b_i) and the later stages (a_ji).
      std::array<S, N> kb;
      for (std::size_t r = 0; r < N; ++r) kb[r] = (h * kDp45.b[i]) * lam[r];
      for (int j = i + 1; j < 6; ++j) {
        const double w = h * kDp45.a[j][i];
        for (std::size_t r = 0; r < N; ++r) kb[r] += w * xb[j][r];
      }
      xb[i] = vjp(tape.stages[n][i], kb);
    }
    for (int i = 0; i < 6; ++i)
      for (std::size_t r = 0; r < N; ++r) lam[r] += xb[i][r];
  }
}

/// Adds the Hessian of sign * lambda^T (midpoint state of one half) with respect to x to hess
/// (64 x 64; sign = +1 for the forward half, -1 for the backward half, as h = fw - bw), and
/// returns the half's midpoint state (the value path's, bit for bit). Adaptive or equal-step
/// (st.fixed_steps > 0) Dormand-Prince, as shoot_with_jacobian.
// One piece on purpose: the forward pass over the pieces and the reverse pass back share the
// tapes, the chained Jacobians and the half's layout.
inline State7<double> add_half_hessian(const Anchors& an, const Dynamics& dyn, const double* x,
                                       const double* y, const AdaptiveSettings& st, bool forward,
                                       const double* lambda, ds::Mat& hess) {
  thread_local std::vector<PieceTape<SegmentJet, 7>> tapes(kHalf);
  thread_local PieceTape<CoastJet, 6> coast_tape;
  const std::vector<int> vars = forward ? forward_variables() : backward_variables();
  const int nv = static_cast<int>(vars.size());
  std::vector<int> col(kNumVariables, -1);  // x index -> column of the half's compact Hessian
  for (int k = 0; k < nv; ++k) col[static_cast<std::size_t>(vars[static_cast<std::size_t>(k)])] = k;
  const auto at = [&](int xi) { return col[static_cast<std::size_t>(xi)]; };
  // The coast: its duration is x[1] (forward) or -x[2] (backward).
  const int coast_var = forward ? 1 : 2;
  const double coast_sign = forward ? 1.0 : -1.0;
  const CoastJet coast_dur(coast_sign * x[coast_var], 0);
  State6<CoastJet> c0;
  for (int i = 0; i < 6; ++i) c0[i] = CoastJet(forward ? an.start[i] : an.manifold[i]);
  const auto coast_f = [&](const State6<CoastJet>& s) { return coast_rhs(s, coast_dur, dyn.mu); };
  const State6<CoastJet> c1 = taped_dp45(coast_f, c0, st, st.fixed_coast_steps, coast_tape);
  // D = d(state)/dx in compact columns, chained over the segments; Ds[k]: before segment k.
  using Dmat = std::vector<std::array<double, 7>>;  // nv columns of 7 rows
  std::vector<Dmat> Ds(kHalf + 1, Dmat(static_cast<std::size_t>(nv), std::array<double, 7>{}));
  State7<double> s;
  for (int r = 0; r < 6; ++r) {
    s[r] = c1[r].a;
    Ds[0][static_cast<std::size_t>(at(coast_var))][r] = coast_sign * c1[r].v[0];
  }
  s[6] = forward ? an.start_mass : x[3];
  if (!forward) Ds[0][static_cast<std::size_t>(at(3))][6] = 1.0;
  const double dseg = (forward ? 1.0 : -1.0) / kSegments;  // d(duration)/d t_burn
  // The Jets of segment k's own inputs (u, duration, c, cn), as the value path computes them.
  struct SegmentInputs {
    std::array<SegmentJet, 3> u, c;
    SegmentJet dur, cn, nrm;
  };
  const auto inputs = [&](int k) {
    const int seg = forward ? k : kSegments - 1 - k;
    SegmentInputs in;
    for (int j = 0; j < 3; ++j) in.u[j] = SegmentJet(x[4 + 3 * seg + j], kPieceU + j);
    const double seg_dur = x[0] * (1.0 / kSegments);  // the value path's seg and -seg
    in.dur = SegmentJet(forward ? seg_dur : -seg_dur, kPieceDur);
    in.nrm = segment_thrust(in.u.data(), y[0], in.c, in.cn);
    return in;
  };
  for (int k = 0; k < kHalf; ++k) {
    const SegmentInputs in = inputs(k);
    State7<SegmentJet> s0;
    for (int r = 0; r < 7; ++r) s0[r] = SegmentJet(s[r], r);
    const auto f = [&](const State7<SegmentJet>& sj) {
      return thrust_rhs(sj, in.c, in.cn, in.dur, dyn);
    };
    const State7<SegmentJet> s1 =
        taped_dp45(f, s0, st, st.fixed_steps, tapes[static_cast<std::size_t>(k)]);
    // D <- Z_state D + Z_u (unit columns of u) + Z_dur dseg (column of t_burn).
    const int seg = forward ? k : kSegments - 1 - k;
    const Dmat& D = Ds[static_cast<std::size_t>(k)];
    Dmat& Dn = Ds[static_cast<std::size_t>(k) + 1];
    for (int r = 0; r < 7; ++r) {
      s[r] = s1[r].a;
      for (int cc = 0; cc < nv; ++cc) {
        double acc = 0.0;
        for (int q = 0; q < 7; ++q) acc += s1[r].v[q] * D[static_cast<std::size_t>(cc)][q];
        Dn[static_cast<std::size_t>(cc)][r] = acc;
      }
      for (int j = 0; j < 3; ++j)
        Dn[static_cast<std::size_t>(at(4 + 3 * seg + j))][r] += s1[r].v[kPieceU + j];
      Dn[static_cast<std::size_t>(at(0))][r] += s1[r].v[kPieceDur] * dseg;
    }
  }
  // Reverse over the pieces: H_half = sum_k J_k^T M_k J_k.
  ds::Mat Hc = ds::Mat::Zero(nv, nv);
  std::array<double, 7> p;
  for (int r = 0; r < 7; ++r) p[r] = (forward ? 1.0 : -1.0) * lambda[r];
  ds::Mat Jk(kPieceInputs, nv), Mk(kPieceInputs, kPieceInputs);
  for (int k = kHalf - 1; k >= 0; --k) {
    const SegmentInputs in = inputs(k);
    const int seg = forward ? k : kSegments - 1 - k;
    State7<SegmentJet> lam;
    for (int r = 0; r < 7; ++r) lam[r] = SegmentJet(p[r]);
    std::array<SegmentJet, 3> cb{};
    SegmentJet cnb, durb;
    reverse_dp45(tapes[static_cast<std::size_t>(k)], lam,
                 [&](const State7<SegmentJet>& X, const State7<SegmentJet>& kb) {
                   return rhs_vjp(X, kb, in.c.data(), in.cn, in.dur, dyn, cb.data(), cnb, durb);
                 });
    // u enters through c = y u and cn = y |u|_eps.
    for (int j = 0; j < 3; ++j) {
      const SegmentJet ub = y[0] * cb[j] + cnb * (y[0] * in.u[j] / in.nrm);
      for (int q = 0; q < kPieceInputs; ++q) Mk(kPieceU + j, q) = ub.v[q];
    }
    for (int q = 0; q < kPieceInputs; ++q) {
      for (int r = 0; r < 7; ++r) Mk(r, q) = lam[r].v[q];
      Mk(kPieceDur, q) = durb.v[q];
    }
    for (int r = 0; r < 7; ++r) p[r] = lam[r].a;
    const Dmat& D = Ds[static_cast<std::size_t>(k)];
    Jk.setZero();
    for (int cc = 0; cc < nv; ++cc)
      for (int r = 0; r < 7; ++r) Jk(r, cc) = D[static_cast<std::size_t>(cc)][r];
    for (int j = 0; j < 3; ++j) Jk(kPieceU + j, at(4 + 3 * seg + j)) = 1.0;
    Jk(kPieceDur, at(0)) = dseg;
    Hc.noalias() += Jk.transpose() * (Mk * Jk);
  }
  // The coast: d2 (p^T s)/d(duration)^2 on the diagonal of its variable (duration^2 = x^2).
  State6<CoastJet> lamc;
  for (int r = 0; r < 6; ++r) lamc[r] = CoastJet(p[r]);
  CoastJet durc, unused;
  reverse_dp45(coast_tape, lamc, [&](const State6<CoastJet>& X, const State6<CoastJet>& kb) {
    return rhs_vjp<CoastJet, 6>(X, kb, nullptr, unused, coast_dur, dyn, nullptr, unused, durc);
  });
  Hc(at(coast_var), at(coast_var)) += durc.v[0];
  for (int a = 0; a < nv; ++a)
    for (int b = 0; b < nv; ++b)
      hess(vars[static_cast<std::size_t>(a)], vars[static_cast<std::size_t>(b)]) += Hc(a, b);
  return s;
}

/// Adds the Hessian of lambda^T h (h = fw - bw, 7 multipliers) with respect to x to hess
/// (64 x 64) by the per-piece second-order adjoints of add_half_hessian.
inline void add_midpoint_hessian(const Anchors& an, const Dynamics& dyn, const double* x,
                                 const double* y, const AdaptiveSettings& st, const double* lambda,
                                 ds::Mat& hess) {
  for (const bool forward : {true, false})
    add_half_hessian(an, dyn, x, y, st, forward, lambda, hess);
}

/// The same Hessian by the former path, kept as a reference: the chained sensitivities of
/// shoot_with_jacobian on 33-wide Jets, each half seeded on the variables it depends on (forward
/// 32, backward 33), so that the Jacobian's derivatives are second derivatives (forward over
/// forward; about 60 ms). Not symmetrised.
inline void add_midpoint_hessian_by_jets(const Anchors& an, const Dynamics& dyn, const double* x,
                                         const double* y, const AdaptiveSettings& st,
                                         const double* lambda, ds::Mat& hess) {
  using J = ceres::Jet<double, 33>;
  constexpr int n = kNumVariables;
  std::vector<J> xj(n);
  MidpointJacobian<J> d;
  State7<J> mid;
  for (const bool forward : {true, false}) {
    const std::vector<int> vars = forward ? forward_variables() : backward_variables();
    for (int i = 0; i < n; ++i) xj[static_cast<std::size_t>(i)] = J(x[i]);
    for (std::size_t k = 0; k < vars.size(); ++k)
      xj[static_cast<std::size_t>(vars[k])].v[static_cast<Eigen::Index>(k)] = 1.0;
    if (forward)
      forward_half(an, dyn, xj.data(), y, st, mid, &d);
    else
      backward_half(an, dyn, xj.data(), y, st, mid, &d);
    const double sign = forward ? 1.0 : -1.0;  // h = fw - bw
    for (int r = 0; r < kNumEqualities; ++r) {
      if (lambda[r] == 0.0) continue;
      for (int c = 0; c < n; ++c)
        for (std::size_t k = 0; k < vars.size(); ++k)
          hess(c, vars[k]) += sign * lambda[r] * d[r][c].v[static_cast<Eigen::Index>(k)];
    }
  }
}

}  // namespace cr3bp_task

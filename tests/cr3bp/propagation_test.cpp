// Adaptive RK45, fixed-step RK4, STM, record/replay with double and ceres::Jet.
#include <ceres/jet.h>
#include <gtest/gtest.h>

#include <Eigen/Dense>

#include <cmath>

#include "cr3bp/cr3bp.hpp"

namespace {

using cr3bp::Mat6;
using cr3bp::Vec6;
constexpr double kMu = cr3bp::kEarthMoonMu;

Vec6 test_state() {  // a generic bounded trajectory in the L1 region
  Vec6 s;
  s << 0.82, 0.0, 0.03, 0.0, 0.14, 0.0;
  return s;
}

cr3bp::Rk45Options tight() {
  cr3bp::Rk45Options o;
  o.rtol = 1e-13;
  o.atol = 1e-13;
  return o;
}

TEST(Cr3bpPropagation, JacobiConservedWithTightTolerance) {
  const Vec6 x0 = test_state();
  auto o = tight();
  o.dense = true;
  const auto r = cr3bp::propagate(x0, 0.0, 6.0, kMu, o);
  ASSERT_TRUE(r.success) << r.message;
  const double c0 = cr3bp::jacobi(x0, kMu);
  double worst = 0.0;
  for (const auto& s : r.states) worst = std::max(worst, std::abs(cr3bp::jacobi(s, kMu) - c0));
  RecordProperty("jacobi_drift", std::to_string(worst / std::abs(c0)));
  EXPECT_LT(worst / std::abs(c0), 1e-12) << "relative Jacobi drift " << worst / std::abs(c0);
  EXPECT_EQ(r.steps.t.size(), r.states.size());
  EXPECT_EQ(r.steps.t.back(), 6.0);
}

TEST(Cr3bpPropagation, ForwardBackwardRoundTripAndRk4Agreement) {
  const Vec6 x0 = test_state();
  const auto f = cr3bp::propagate(x0, 0.0, 2.0, kMu, tight());
  const auto b = cr3bp::propagate(f.x, 2.0, 0.0, kMu, tight());
  ASSERT_TRUE(b.success);
  EXPECT_LT((b.x - x0).norm(), 1e-10);
  const Vec6 x4 = cr3bp::propagate_rk4(
      [](double, const Vec6& x) { return cr3bp::ballistic_rhs(x, kMu); }, x0, 0.0, 2.0, 4000);
  EXPECT_LT((x4 - f.x).norm(), 1e-9);
  // Loose tolerance: fewer steps, still consistent.
  cr3bp::Rk45Options loose;
  loose.rtol = 1e-8;
  loose.atol = 1e-10;
  const auto l = cr3bp::propagate(x0, 0.0, 2.0, kMu, loose);
  EXPECT_LT(l.accepted, f.accepted);
  EXPECT_LT((l.x - f.x).norm(), 1e-6);
}

TEST(Cr3bpPropagation, StmMatchesFiniteDifferences) {
  const Vec6 x0 = test_state();
  const double tf = 1.5;
  const auto s = cr3bp::propagate_with_stm(x0, 0.0, tf, kMu, tight());
  ASSERT_TRUE(s.raw.success);
  EXPECT_LT((s.x - cr3bp::propagate(x0, 0.0, tf, kMu, tight()).x).norm(), 1e-11);
  for (int j = 0; j < 6; ++j) {
    const double h = 1e-6;
    Vec6 xp = x0, xm = x0;
    xp(j) += h;
    xm(j) -= h;
    const Vec6 fd = (cr3bp::propagate(xp, 0.0, tf, kMu, tight()).x -
                     cr3bp::propagate(xm, 0.0, tf, kMu, tight()).x) /
                    (2 * h);
    EXPECT_LT((fd - s.stm.col(j)).norm(), 1e-6 * std::max(1.0, fd.norm())) << "column " << j;
  }
  // Symplecticity of the STM of a Hamiltonian flow: Phi^T J Phi = J (in canonical
  // coordinates); here simply det(Phi) = 1 (Liouville).
  EXPECT_NEAR(s.stm.determinant(), 1.0, 1e-8);
}

TEST(Cr3bpReplay, DoubleReplayReproducesAdaptiveBitForBit) {
  const Vec6 x0 = test_state();
  const auto f = [](double, const Vec6& x) { return cr3bp::ballistic_rhs(x, kMu); };
  auto o = tight();
  o.dense = true;
  const auto r = cr3bp::propagate_rk45(f, x0, 0.0, 3.0, o);
  std::vector<Vec6> states;
  const Vec6 xr = cr3bp::replay_rk45<double>(f, x0, r.steps, &states);
  EXPECT_EQ(xr, r.x);  // bit for bit
  ASSERT_EQ(states.size(), r.states.size());
  for (std::size_t i = 0; i < states.size(); ++i) EXPECT_EQ(states[i], r.states[i]);
  // Backward propagation replays too.
  const auto rb = cr3bp::propagate_rk45(f, r.x, 3.0, 0.0, tight());
  EXPECT_EQ(cr3bp::replay_rk45<double>(f, r.x, rb.steps), rb.x);
}

TEST(Cr3bpReplay, JetReplayMatchesFiniteDifferencesAndStm) {
  using J = ceres::Jet<double, 6>;
  const Vec6 x0 = test_state();
  const double tf = 2.0;
  const auto f = [](double, const Vec6& x) { return cr3bp::ballistic_rhs(x, kMu); };
  cr3bp::Rk45Options o;
  o.rtol = 1e-11;
  o.atol = 1e-12;
  const auto rec = cr3bp::propagate_rk45(f, x0, 0.0, tf, o);
  Eigen::Matrix<J, 6, 1> xj0;
  for (int i = 0; i < 6; ++i) xj0(i) = J(x0(i), i);
  const auto xjf = cr3bp::replay_rk45<J>(
      [](double, const Eigen::Matrix<J, 6, 1>& x) { return cr3bp::ballistic_rhs(x, kMu); }, xj0,
      rec.steps);
  Mat6 djet;
  for (int i = 0; i < 6; ++i) {
    EXPECT_EQ(xjf(i).a, rec.x(i));
    djet.row(i) = xjf(i).v.transpose();
  }
  // Central differences of the discrete map along the same step sequence.
  for (int j = 0; j < 6; ++j) {
    const double h = 1e-6;
    Vec6 xp = x0, xm = x0;
    xp(j) += h;
    xm(j) -= h;
    const Vec6 fd = (cr3bp::replay_rk45<double>(f, xp, rec.steps) -
                     cr3bp::replay_rk45<double>(f, xm, rec.steps)) /
                    (2 * h);
    EXPECT_LT((fd - djet.col(j)).norm(), 1e-7 * std::max(1.0, fd.norm())) << "column " << j;
  }
  // And the variational-equation STM (different discretisation): agreement to ~tolerance.
  const Mat6 stm = cr3bp::propagate_with_stm(x0, 0.0, tf, kMu, tight()).stm;
  EXPECT_LT((stm - djet).norm() / stm.norm(), 1e-7);
}

TEST(Cr3bpReplay, LowThrustJetReplay) {
  // Low-thrust arc with constant control: Jet derivative w.r.t. the control through the
  // recorded adaptive step sequence vs central differences (same steps).
  using J = ceres::Jet<double, 3>;
  const cr3bp::System em;
  cr3bp::LowThrustParams p;
  p.t_max = em.thrust_to_accel(1.0, 1000.0);
  p.c = em.isp_to_exhaust_velocity(2000.0);
  p.eps = 1e-4;
  cr3bp::Vec7 x0;
  x0 << test_state(), 1.0;
  const Eigen::Vector3d u(0.2, 0.6, -0.1);
  const auto rec = cr3bp::propagate_low_thrust(x0, u, 0.0, 1.0, p);
  ASSERT_TRUE(rec.success);
  EXPECT_LT(rec.x(6), 1.0);
  EXPECT_NEAR(rec.x(6), 1.0 - p.t_max * std::sqrt(u.squaredNorm() + p.eps * p.eps) / p.c,
              1e-12);  // constant mass flow
  Eigen::Matrix<J, 3, 1> uj;
  for (int i = 0; i < 3; ++i) uj(i) = J(u(i), i);
  Eigen::Matrix<J, 7, 1> xj0 = x0.cast<J>();
  const auto xjf = cr3bp::replay_rk45<J>(
      [&](double, const Eigen::Matrix<J, 7, 1>& x) { return cr3bp::low_thrust_rhs<J>(x, uj, p); },
      xj0, rec.steps);
  for (int j = 0; j < 3; ++j) {
    const double h = 1e-5;
    Eigen::Vector3d up = u, um = u;
    up(j) += h;
    um(j) -= h;
    auto run = [&](const Eigen::Vector3d& uu) {
      return cr3bp::replay_rk45<double>(
          [&](double, const cr3bp::Vec7& x) { return cr3bp::low_thrust_rhs<double>(x, uu, p); }, x0,
          rec.steps);
    };
    const cr3bp::Vec7 fd = (run(up) - run(um)) / (2 * h);
    for (int i = 0; i < 7; ++i) EXPECT_NEAR(xjf(i).v(j), fd(i), 1e-9) << i << "," << j;
  }
}

}  // namespace

// Equations of motion: Jacobian vs finite differences, low-thrust RHS with ceres::Jet.
#include <ceres/jet.h>
#include <gtest/gtest.h>

#include "cr3bp/cr3bp.hpp"

namespace {

using cr3bp::Mat6;
using cr3bp::Vec6;
using cr3bp::Vec7;
constexpr double kMu = cr3bp::kEarthMoonMu;

TEST(Cr3bpDynamics, JacobianMatchesFiniteDifferences) {
  Vec6 s;
  s << 0.9, 0.05, 0.1, 0.01, -0.2, 0.03;
  const Mat6 a = cr3bp::ballistic_jacobian(s, kMu);
  for (int j = 0; j < 6; ++j) {
    const double h = 1e-6;
    Vec6 sp = s, sm = s;
    sp(j) += h;
    sm(j) -= h;
    const Vec6 fd = (cr3bp::ballistic_rhs(sp, kMu) - cr3bp::ballistic_rhs(sm, kMu)) / (2 * h);
    EXPECT_LT((fd - a.col(j)).norm(), 1e-8) << "column " << j;
  }
  // Hessian is the gradient's derivative.
  const Eigen::Matrix3d hs = cr3bp::potential_hessian(s.head<3>(), kMu);
  EXPECT_LT((hs - hs.transpose()).norm(), 1e-14);
  // RHS acceleration = gradient of U plus Coriolis.
  const Eigen::Vector3d g = cr3bp::potential_gradient(s.head<3>(), kMu);
  const Vec6 f = cr3bp::ballistic_rhs(s, kMu);
  EXPECT_NEAR(f(3), g(0) + 2 * s(4), 1e-14);
  EXPECT_NEAR(f(4), g(1) - 2 * s(3), 1e-14);
  EXPECT_NEAR(f(5), g(2), 1e-14);
}

TEST(Cr3bpDynamics, LowThrustRhsWithJetMatchesFiniteDifferences) {
  using J = ceres::Jet<double, 10>;
  cr3bp::LowThrustParams p;
  p.t_max = cr3bp::System{}.thrust_to_accel(0.5, 1000.0);
  p.c = cr3bp::System{}.isp_to_exhaust_velocity(3000.0);
  p.eps = 1e-3;
  Vec7 x;
  x << 0.8, 0.1, 0.02, 0.05, 0.3, -0.01, 0.9;
  const Eigen::Vector3d u(0.3, -0.4, 0.5);
  Eigen::Matrix<J, 7, 1> xj;
  Eigen::Matrix<J, 3, 1> uj;
  for (int i = 0; i < 7; ++i) xj(i) = J(x(i), i);
  for (int i = 0; i < 3; ++i) uj(i) = J(u(i), 7 + i);
  const auto dj = cr3bp::low_thrust_rhs<J>(xj, uj, p);
  const Vec7 d = cr3bp::low_thrust_rhs<double>(x, u, p);
  for (int i = 0; i < 7; ++i) EXPECT_EQ(dj(i).a, d(i));
  // Thrust terms and mass flow in closed form.
  EXPECT_NEAR(d(6), -p.t_max * std::sqrt(u.squaredNorm() + p.eps * p.eps) / p.c, 1e-18);
  const Vec6 b = cr3bp::ballistic_rhs(Vec6(x.head<6>()), p.mu);
  EXPECT_NEAR(d(3) - b(3), p.t_max * u(0) / x(6), 1e-16);
  for (int j = 0; j < 10; ++j) {
    const double h = 1e-6;
    Vec7 xp = x, xm = x;
    Eigen::Vector3d up = u, um = u;
    if (j < 7) {
      xp(j) += h;
      xm(j) -= h;
    } else {
      up(j - 7) += h;
      um(j - 7) -= h;
    }
    const Vec7 fd =
        (cr3bp::low_thrust_rhs<double>(xp, up, p) - cr3bp::low_thrust_rhs<double>(xm, um, p)) /
        (2 * h);
    for (int i = 0; i < 7; ++i) EXPECT_NEAR(dj(i).v(j), fd(i), 1e-7) << i << "," << j;
  }
}

}  // namespace

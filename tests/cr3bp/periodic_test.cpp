// Periodic orbits (Lyapunov, halo), halo at a prescribed Jacobi constant, monodromy, manifolds.
#include <gtest/gtest.h>

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>

#include "cr3bp/cr3bp.hpp"
#include "orbit_checks.hpp"

namespace {

using cr3bp::HaloFamily;
using cr3bp::PeriodicOrbit;
using cr3bp::Vec6;
constexpr double kMu = cr3bp::kEarthMoonMu;

using cr3bp_test::closure_error;

void expect_periodic(const PeriodicOrbit& o, double tol = 1e-9) {
  EXPECT_LT(o.residual, 1e-12);
  const double e = closure_error(o);
  EXPECT_LT(e, tol) << "state error after one period";
  EXPECT_LT(cr3bp_test::jacobi_drift(o), 1e-12);  // the Jacobi constant is conserved
}

TEST(Cr3bpPeriodic, PlanarLyapunovL1) {
  // L1 planar Lyapunov orbit 0.02 LU (~7800 km) Earth-side of L1. Validated by the periodicity
  // property (Koon et al. 2011, Ch. 4, single shooting on the half-period x-axis crossing).
  const PeriodicOrbit o = cr3bp::lyapunov_orbit(1, 0.02, kMu);
  EXPECT_NEAR(o.x0(0), cr3bp::lagrange_point(1, kMu)(0) - 0.02, 1e-15);
  EXPECT_GT(o.x0(4), 0.0);
  EXPECT_EQ(o.x0(2), 0.0);
  // Small-amplitude period tends to the linear period 2 pi / lambda = 2.69 TU (lambda = 2.334
  // for Earth-Moon L1); the period grows with amplitude.
  EXPECT_GT(o.period, 2.69);
  EXPECT_LT(o.period, 2.95);
  expect_periodic(o);
}

TEST(Cr3bpPeriodic, HaloL1NorthernFromRichardson) {
  // Richardson (1980) third-order guess for an Earth-Moon L1 halo with Az = 10000 km, then
  // z0-fixed differential correction (Howell 1984, Celest. Mech. 32). L1 halos of this size
  // have periods near 12 days (~2.75 TU; Grebow 2006, Fig. 2.7).
  const double az = cr3bp::System{}.length_to_nd(10000.0);
  const PeriodicOrbit g = cr3bp::halo_richardson_guess(1, az, HaloFamily::kNorthern, kMu);
  const PeriodicOrbit o = cr3bp::correct_halo(g.x0, g.period, kMu);
  EXPECT_EQ(o.x0(2), g.x0(2));  // z0 held fixed
  EXPECT_GT(o.x0(2), 0.0);
  EXPECT_NEAR(o.x0(0), g.x0(0), 2e-3);  // the third-order guess is close
  EXPECT_NEAR(o.period, g.period, 1e-2);
  EXPECT_NEAR(o.period, 2.748, 2e-3);
  EXPECT_LT(o.iterations, 8);
  expect_periodic(o);
  // Fix x0 instead (vary z0, vy0) from a perturbed guess: lands on the same family member.
  Vec6 p = o.x0;
  p(2) += 1e-4;
  p(4) -= 1e-4;
  const PeriodicOrbit o2 = cr3bp::correct_halo(p, o.period, kMu, cr3bp::HaloFix::kX0);
  EXPECT_EQ(o2.x0(0), o.x0(0));
  EXPECT_LT((o2.x0 - o.x0).norm(), 1e-9);
}

TEST(Cr3bpPeriodic, HaloL2SouthernNrhoFromLiterature) {
  // Approximate initial state of the Earth-Moon L2 southern 9:2 near-rectilinear halo orbit at
  // apolune, (x, z, vy) = (1.0221, -0.1821, -0.1033), period ~1.51 TU (~6.6 d), as quoted in the
  // NRHO literature (Zimovan, Howell & Davis 2017; Lee 2019 Gateway orbit white paper). Only
  // these rounded digits are used: the z0-fixed corrector must converge close by, with the
  // period of the 9:2 resonance (9 T = 2 synodic months, T ~ 1.509 TU).
  Vec6 g;
  g << 1.0221, 0.0, -0.1821, 0.0, -0.1033, 0.0;
  const PeriodicOrbit o = cr3bp::correct_halo(g, 1.51, kMu);
  EXPECT_NEAR(o.x0(0), 1.0221, 2e-4);
  EXPECT_NEAR(o.x0(4), -0.1033, 2e-4);
  EXPECT_NEAR(o.period, 1.51, 5e-3);
  expect_periodic(o, 1e-10);
  // Southern family: z < 0 at apolune; the NRHO is nearly stable (small stability index
  // compared to ~1000 for L1 halos).
  const auto mon = cr3bp::monodromy(o, kMu);
  EXPECT_LT(std::abs(mon.stability_index), 10.0);
}

TEST(Cr3bpPeriodic, HaloWithPrescribedJacobi) {
  const double targets[] = {3.15, 3.10};
  for (const double c : targets) {
    const PeriodicOrbit o = cr3bp::halo_with_jacobi(1, HaloFamily::kNorthern, c, kMu);
    EXPECT_NEAR(o.jacobi, c, 1e-10);
    EXPECT_NEAR(cr3bp::jacobi(o.x0, kMu), c, 1e-10);
    EXPECT_GT(o.x0(2), 0.0);
    expect_periodic(o);
  }
  // L2: the start crossing is the one beyond L2 (farther from the Moon), where a southern halo
  // has its largest excursion, at z < 0.
  const PeriodicOrbit s = cr3bp::halo_with_jacobi(2, HaloFamily::kSouthern, 3.10, kMu);
  EXPECT_NEAR(s.jacobi, 3.10, 1e-10);
  EXPECT_LT(s.x0(2), 0.0);
  EXPECT_GT(s.x0(0), cr3bp::lagrange_point(2, kMu)(0));
  expect_periodic(s);
  {
    auto opt = cr3bp::CorrectionOptions{}.integ;
    opt.dense = true;
    double zmin = 0.0, zmax = 0.0;
    for (const auto& x : cr3bp::propagate(s.x0, 0.0, s.period, kMu, opt).states) {
      zmin = std::min(zmin, x(2));
      zmax = std::max(zmax, x(2));
    }
    EXPECT_NEAR(zmin, s.x0(2), 1e-9);
    EXPECT_LT(zmax, -0.8 * zmin);  // 0.067 at the other crossing vs 0.116
  }
  // Above the L1 halo bifurcation (C ~ 3.174) there is no halo.
  EXPECT_THROW(cr3bp::halo_with_jacobi(1, HaloFamily::kNorthern, 3.185, kMu),
               cr3bp::CorrectionError);
}

TEST(Cr3bpManifolds, MonodromyAndManifoldArcs) {
  const double az = cr3bp::System{}.length_to_nd(10000.0);
  const PeriodicOrbit g = cr3bp::halo_richardson_guess(1, az, HaloFamily::kNorthern, kMu);
  const PeriodicOrbit o = cr3bp::correct_halo(g.x0, g.period, kMu);
  const auto mon = cr3bp::monodromy(o, kMu);
  // Symplectic structure: reciprocal pair lambda_u * lambda_s = 1, a double unit eigenvalue.
  EXPECT_GT(mon.lambda_unstable, 1.0);
  EXPECT_GT(mon.lambda_unstable, 100.0);  // L1 halos are strongly unstable
  EXPECT_NEAR(mon.lambda_unstable * mon.lambda_stable, 1.0, 1e-6);
  int unit = 0;
  for (int i = 0; i < 6; ++i) unit += std::abs(mon.eigenvalues(i) - 1.0) < 1e-4;
  EXPECT_EQ(unit, 2);
  EXPECT_NEAR(mon.monodromy.determinant(), 1.0, 1e-6);
  EXPECT_LT((mon.monodromy * mon.v_unstable - mon.lambda_unstable * mon.v_unstable).norm(),
            1e-8 * mon.lambda_unstable);
  // Manifold arcs with d = 50 km.
  const double d = cr3bp::System{}.length_to_nd(50.0);
  for (const auto kind : {cr3bp::ManifoldKind::kUnstable, cr3bp::ManifoldKind::kStable}) {
    const auto arc = cr3bp::manifold_arc(o, mon, kMu, kind, +1, 0.3, d, 2.0);
    ASSERT_GE(arc.t.size(), 2u);
    EXPECT_EQ(arc.t.front(), 0.0);
    EXPECT_EQ(arc.t.back(), kind == cr3bp::ManifoldKind::kUnstable ? 2.0 : -2.0);
    const double start = (arc.x.front().head<3>() - arc.orbit_point.head<3>()).norm();
    EXPECT_LE(start, d * (1.0 + 1e-12));
    EXPECT_NEAR(start, d, 1e-15);
    // The orbit point is the orbit propagated to tau * T.
    const auto on =
        cr3bp::propagate(o.x0, 0.0, 0.3 * o.period, kMu, cr3bp::CorrectionOptions{}.integ);
    EXPECT_LT((on.x - arc.orbit_point).norm(), 1e-12);
    // Departure: after 2 TU (forward for unstable, backward for stable) the arc is far from
    // where the orbit itself goes.
    const auto ref =
        cr3bp::propagate(arc.orbit_point, 0.0, arc.t.back(), kMu, cr3bp::CorrectionOptions{}.integ);
    EXPECT_GT((arc.x.back().head<3>() - ref.x.head<3>()).norm(), 100.0 * d);
    // Jacobi constant of the arc stays that of the perturbed start.
    const double c0 = cr3bp::jacobi(arc.x.front(), kMu);
    EXPECT_NEAR(cr3bp::jacobi(arc.x.back(), kMu), c0, 1e-11);
    EXPECT_NEAR(c0, o.jacobi, 1e-3);
  }
}

}  // namespace

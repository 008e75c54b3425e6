// Constants, unit conversions, Lagrange points and Jacobi constants.
#include <gtest/gtest.h>

#include <cmath>

#include "cr3bp/cr3bp.hpp"

namespace {

using cr3bp::kEarthMoonMu;
using cr3bp::System;
using cr3bp::Vec3;

TEST(Cr3bpUnits, EarthMoonSetIsConsistent) {
  const System em = System::EarthMoon();
  // JPL SSD three-body periodic-orbit catalogue (https://ssd.jpl.nasa.gov/tools/
  // periodic_orbits.html), Earth-Moon system: mass ratio 1.215058560962404E-2,
  // LU = 389703.2648292776 km, TU = 382981.2891290545 s.
  // Checked against independent data, not against the literals the constants were typed from:
  // mu = GM_Moon / (GM_Earth + GM_Moon) and TU = sqrt(LU^3 / (GM_Earth + GM_Moon)) with the
  // JPL DE430 values GM_Earth = 398600.435436, GM_Moon = 4902.800066 km^3/s^2 (the catalogue
  // agrees with them to 1.1e-7 and 5e-9 relative).
  const double gm_earth = 398600.435436, gm_moon = 4902.800066;
  EXPECT_NEAR(em.mu / (gm_moon / (gm_earth + gm_moon)), 1.0, 2e-7);
  EXPECT_NEAR(em.tu_s / std::sqrt(std::pow(em.lu_km, 3) / (gm_earth + gm_moon)), 1.0, 1e-8);
  // The mean Earth-Moon distance is 384,400 km; the catalogue's LU is the semi-major axis of
  // the circular two-body orbit with the system's GM and period, within 1.5% of it.
  EXPECT_NEAR(em.lu_km / 384400.0, 1.0, 0.015);
  EXPECT_NEAR(em.vu_kms() * em.tu_s, em.lu_km, 1e-9 * em.lu_km);
  EXPECT_NEAR(em.time_to_days(2.0 * M_PI), 27.85, 0.01);  // catalogue period of the primaries
  EXPECT_NEAR(em.length_to_km(em.length_to_nd(12345.0)), 12345.0, 1e-9);
  EXPECT_NEAR(em.time_to_s(em.time_to_nd(1e5)), 1e5, 1e-9);
  EXPECT_NEAR(em.days_to_time(em.time_to_days(3.0)), 3.0, 1e-14);
  EXPECT_NEAR(em.velocity_to_kms(em.velocity_to_nd(1.5)), 1.5, 1e-14);
  EXPECT_NEAR(em.accel_to_kms2(em.accel_to_nd(1e-6)), 1e-6, 1e-20);
  // 1 N on 1000 kg = 1e-3 m/s^2 = 1e-6 km/s^2.
  EXPECT_NEAR(em.thrust_to_accel(1.0, 1000.0), em.accel_to_nd(1e-6), 1e-15);
  // Isp 3000 s -> c = 29.41995 km/s.
  EXPECT_NEAR(em.velocity_to_kms(em.isp_to_exhaust_velocity(3000.0)), 3000.0 * 9.80665e-3, 1e-12);
  // Mass flow at full thrust, nondimensional, equals T_max / c.
  const double t_max = em.thrust_to_accel(0.5, 1200.0);
  const double c = em.isp_to_exhaust_velocity(2500.0);
  EXPECT_NEAR(em.mass_flow_to_nd(0.5, 2500.0, 1200.0), t_max / c, 1e-15);
}

TEST(Cr3bpUnits, JplCatalogueSetIsSelfConsistent) {
  // JPL SSD Three-Body Periodic Orbits API v1.0 (https://ssd-api.jpl.nasa.gov/doc/
  // periodic_orbits.html), Earth-Moon "system" block: mass_ratio 1.215058560962404e-02,
  // lunit 389703.2648292776 km, tunit 382981.2891290545 s, radius_secondary 1737.1 km,
  // L1 0.8369151257723572, L2 1.155682165444884.
  // The IAU mean lunar radius is 1737.4 km; the catalogue gives 1737.1.
  EXPECT_NEAR(cr3bp::kJplMoonRadiusKm, 1737.4, 0.5);
  EXPECT_EQ(cr3bp::kEarthMoonTU, cr3bp::kJplEarthMoonTU);
  EXPECT_NEAR(cr3bp::lagrange_point(1, kEarthMoonMu)(0), 0.8369151257723572, 1e-15);
  EXPECT_NEAR(cr3bp::lagrange_point(2, kEarthMoonMu)(0), 1.155682165444884, 1e-15);
  // tunit = sqrt(lunit^3 / GM) with GM = G (M_Earth + M_Moon) = 403503.2335 km^3/s^2: the JPL
  // DE430 values GM_Earth = 398600.435436, GM_Moon = 4902.800066 km^3/s^2 to 5e-9 relative.
  const double gm = std::pow(cr3bp::kJplEarthMoonLU, 3) / std::pow(cr3bp::kJplEarthMoonTU, 2);
  EXPECT_NEAR(gm, 403503.2335, 1e-3);
  EXPECT_NEAR(gm / (398600.435436 + 4902.800066), 1.0, 1e-8);
  // The library's set is the catalogue's (until 2026-12 LU was rounded to 389703.0 km).
  EXPECT_EQ(cr3bp::kEarthMoonLU, cr3bp::kJplEarthMoonLU);
  // WGS 84 GM including the atmosphere, 3986004.418e8 m^3/s^2.
  EXPECT_EQ(cr3bp::kEarthGM, 398600.4418);
}

TEST(Cr3bpLagrange, CollinearPointsMatchLiterature) {
  const double mu = kEarthMoonMu;
  const Vec3 l1 = cr3bp::lagrange_point(1, mu), l2 = cr3bp::lagrange_point(2, mu),
             l3 = cr3bp::lagrange_point(3, mu);
  // Earth-Moon values for mu = 0.01215058560962404 (e.g. JPL periodic-orbit catalogue tool,
  // Koon et al. 2011 Table 2.5.1 for mu = 0.01215): L1 0.83691513, L2 1.15568216,
  // L3 -1.00506265.
  EXPECT_NEAR(l1(0), 0.83691513, 1e-8);
  EXPECT_NEAR(l2(0), 1.15568216, 1e-8);
  EXPECT_NEAR(l3(0), -1.00506265, 1e-8);
  // Equilibria: the gradient of U vanishes to machine precision.
  for (int i = 1; i <= 5; ++i) {
    const Vec3 g = cr3bp::potential_gradient(cr3bp::lagrange_point(i, mu), mu);
    EXPECT_LT(g.norm(), 2e-15) << "L" << i;
  }
  const Vec3 l4 = cr3bp::lagrange_point(4, mu), l5 = cr3bp::lagrange_point(5, mu);
  EXPECT_DOUBLE_EQ(l4(0), 0.5 - mu);
  EXPECT_DOUBLE_EQ(l4(1), std::sqrt(3.0) / 2.0);
  EXPECT_DOUBLE_EQ(l5(1), -std::sqrt(3.0) / 2.0);
  EXPECT_THROW(cr3bp::lagrange_point(6, mu), std::invalid_argument);
}

TEST(Cr3bpLagrange, JacobiConstantsMatchLiterature) {
  const double mu = kEarthMoonMu;
  // Standard convention C = 2U - v^2; Earth-Moon literature values (e.g. Grebow 2006 MSc
  // thesis, Purdue; Koon et al. 2011): C_L1 = 3.18834, C_L2 = 3.17216, C_L3 = 3.01215,
  // C_L4 = C_L5 = 3 - mu(1 - mu) = 2.98800.
  EXPECT_NEAR(cr3bp::jacobi_of_lagrange_point(1, mu), 3.18834, 1e-5);
  EXPECT_NEAR(cr3bp::jacobi_of_lagrange_point(2, mu), 3.17216, 1e-5);
  EXPECT_NEAR(cr3bp::jacobi_of_lagrange_point(3, mu), 3.01215, 1e-5);
  EXPECT_NEAR(cr3bp::jacobi_of_lagrange_point(4, mu), 3.0 - mu * (1.0 - mu), 1e-14);
  EXPECT_NEAR(cr3bp::jacobi_of_lagrange_point(5, mu), 3.0 - mu * (1.0 - mu), 1e-14);
  // C = 2 U - v^2 with U written out here (Earth at (-mu, 0, 0), Moon at (1 - mu, 0, 0)), not
  // through the library's effective_potential.
  cr3bp::Vec6 s;
  s << 0.5, 0.1, 0.05, 0.1, -0.2, 0.3;
  const double r1 = std::sqrt((0.5 + mu) * (0.5 + mu) + 0.01 + 0.0025);
  const double r2 = std::sqrt((0.5 - 1.0 + mu) * (0.5 - 1.0 + mu) + 0.01 + 0.0025);
  const double u = 0.5 * (0.25 + 0.01) + (1.0 - mu) / r1 + mu / r2;
  EXPECT_NEAR(cr3bp::jacobi(s, mu), 2.0 * u - (0.01 + 0.04 + 0.09), 1e-14);
  // And C is an integral of the library's ballistic dynamics: conserved along a trajectory
  // (this one passes 0.026 LU from the Earth; RK4's drift at 64000 steps is 3.5e-12).
  const cr3bp::Vec6 end = cr3bp::propagate_rk4(
      [mu](double, const cr3bp::Vec6& x) { return cr3bp::ballistic_rhs(x, mu); }, s, 0.0, 1.0,
      64000);
  EXPECT_NEAR(cr3bp::jacobi(end, mu), cr3bp::jacobi(s, mu), 1e-10);
}

}  // namespace

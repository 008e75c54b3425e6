// Keplerian elements and inertial <-> rotating conversions.
#include <gtest/gtest.h>

#include <Eigen/Dense>

#include <cmath>

#include "cr3bp/cr3bp.hpp"

namespace {

using cr3bp::KeplerElements;
using cr3bp::Vec6;

TEST(Cr3bpKepler, CircularOrbitRadiusAndSpeed) {
  const KeplerElements el{7000.0, 0.0, 0.9, 1.1, 0.4, 2.5};
  const Vec6 rv = cr3bp::kepler_to_inertial(el);
  EXPECT_NEAR(rv.head<3>().norm(), 7000.0, 1e-9);
  EXPECT_NEAR(rv.tail<3>().norm(), std::sqrt(cr3bp::kEarthGM / 7000.0), 1e-12);
  EXPECT_NEAR(rv.head<3>().dot(rv.tail<3>()), 0.0, 1e-9);
  // Angular momentum direction from (i, raan): h = (sin i sin raan, -sin i cos raan, cos i).
  const Eigen::Vector3d h = rv.head<3>().cross(rv.tail<3>()).normalized();
  EXPECT_NEAR(h(0), std::sin(0.9) * std::sin(1.1), 1e-14);
  EXPECT_NEAR(h(1), -std::sin(0.9) * std::cos(1.1), 1e-14);
  EXPECT_NEAR(h(2), std::cos(0.9), 1e-14);
}

TEST(Cr3bpKepler, ElementsRoundTrip) {
  const KeplerElements el{24000.0, 0.7, 0.49, 5.9, 1.3, 3.0};
  const KeplerElements back = cr3bp::inertial_to_kepler(cr3bp::kepler_to_inertial(el));
  EXPECT_NEAR(back.a, el.a, 1e-7);
  EXPECT_NEAR(back.e, el.e, 1e-13);
  EXPECT_NEAR(back.i, el.i, 1e-13);
  EXPECT_NEAR(back.raan, el.raan, 1e-13);
  EXPECT_NEAR(back.argp, el.argp, 1e-12);
  EXPECT_NEAR(back.nu, el.nu, 1e-12);
  // Vis-viva at perigee.
  const Vec6 rp = cr3bp::kepler_to_inertial({24000.0, 0.7, 0.49, 5.9, 1.3, 0.0});
  EXPECT_NEAR(rp.head<3>().norm(), 24000.0 * 0.3, 1e-8);
  EXPECT_NEAR(rp.tail<3>().norm(), std::sqrt(cr3bp::kEarthGM * (2.0 / 7200.0 - 1.0 / 24000.0)),
              1e-12);
}

TEST(Cr3bpKepler, InertialRotatingConversion) {
  const cr3bp::System em = cr3bp::System::EarthMoon();
  const KeplerElements el{42164.0, 0.0, 0.0, 0.0, 0.0, 0.3};  // equatorial circular
  const Vec6 rv = cr3bp::kepler_to_inertial(el);
  // theta = 0: axes aligned; Earth at (-mu, 0, 0).
  const Vec6 s = cr3bp::kepler_to_rotating(el, 0.0, em);
  EXPECT_NEAR(s(0), -em.mu + rv(0) / em.lu_km, 1e-15);
  EXPECT_NEAR(s(1), rv(1) / em.lu_km, 1e-15);
  // v_rot = v_in - omega x r: for a prograde equatorial circular orbit the rotating speed is
  // (sqrt(GM/a) - a/TU) in the tangential direction.
  const double v_expected = std::sqrt(cr3bp::kEarthGM / 42164.0) - 42164.0 / em.tu_s;
  EXPECT_NEAR(s.tail<3>().norm() * em.vu_kms(), v_expected, 1e-12);
  // With an epoch angle theta the rotating position is rotated by -theta.
  const double th = 0.7;
  const Vec6 s2 = cr3bp::earth_inertial_to_rotating(rv, th, em);
  EXPECT_NEAR(std::atan2(s2(1), s2(0) + em.mu), 0.3 - th, 1e-13);
  // Round trip.
  const Vec6 back = cr3bp::rotating_to_earth_inertial(s2, th, em);
  EXPECT_LT((back - rv).cwiseAbs().maxCoeff(), 1e-9);
  const KeplerElements el3{9000.0, 0.2, 1.0, 2.0, 3.0, 4.0};
  const Vec6 rv3 = cr3bp::kepler_to_inertial(el3);
  const Vec6 back3 =
      cr3bp::rotating_to_earth_inertial(cr3bp::earth_inertial_to_rotating(rv3, -2.2, em), -2.2, em);
  EXPECT_LT((back3 - rv3).cwiseAbs().maxCoeff(), 1e-10);
  // Jacobi constant of a geocentric rotating state is consistent with the inertial energy:
  // C = 2U - v_rot^2 and for r near the Earth C ~ 2(1-mu)/r1 + ... (just check it is finite
  // and the state sits at the expected distance from the Earth).
  EXPECT_NEAR((s2.head<3>() - Eigen::Vector3d(-em.mu, 0, 0)).norm() * em.lu_km, 42164.0, 1e-8);
}

}  // namespace

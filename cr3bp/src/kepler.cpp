// Keplerian elements about the Earth and inertial <-> rotating frame conversions.
#include <Eigen/Geometry>

#include <cmath>
#include <numbers>
#include <stdexcept>

#include "cr3bp/cr3bp.hpp"

namespace cr3bp {
namespace {

Eigen::Matrix3d rot3(double a) {  // active rotation about z by angle a
  Eigen::Matrix3d r;
  const double c = std::cos(a), s = std::sin(a);
  r << c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0;
  return r;
}
Eigen::Matrix3d rot1(double a) {  // active rotation about x by angle a
  Eigen::Matrix3d r;
  const double c = std::cos(a), s = std::sin(a);
  r << 1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c;
  return r;
}
double wrap_2pi(double a) {
  constexpr double kTwoPi = 2.0 * std::numbers::pi;
  a = std::fmod(a, kTwoPi);
  return a < 0.0 ? a + kTwoPi : a;
}

}  // namespace

Vec6 kepler_to_inertial(const KeplerElements& el, double gm) {
  if (!(el.a > 0.0 && el.e >= 0.0 && el.e < 1.0)) {
    throw std::invalid_argument("kepler_to_inertial: elliptic orbits only (a > 0, 0 <= e < 1)");
  }
  const double p = el.a * (1.0 - el.e * el.e);
  const double cn = std::cos(el.nu), sn = std::sin(el.nu);
  const double r = p / (1.0 + el.e * cn);
  const Vec3 r_pf(r * cn, r * sn, 0.0);
  const Vec3 v_pf = std::sqrt(gm / p) * Vec3(-sn, el.e + cn, 0.0);
  const Eigen::Matrix3d q = rot3(el.raan) * rot1(el.i) * rot3(el.argp);
  Vec6 rv;
  rv << q * r_pf, q * v_pf;
  return rv;
}

KeplerElements inertial_to_kepler(const Vec6& rv, double gm) {
  const Vec3 r = rv.head<3>(), v = rv.tail<3>();
  const Vec3 h = r.cross(v);
  const Vec3 hh = h.normalized();
  const double rn = r.norm();
  KeplerElements el;
  el.a = 1.0 / (2.0 / rn - v.squaredNorm() / gm);
  const Vec3 ev = ((v.squaredNorm() - gm / rn) * r - r.dot(v) * v) / gm;
  el.e = ev.norm();
  el.i = std::acos(std::clamp(hh(2), -1.0, 1.0));
  Vec3 n = Vec3::UnitZ().cross(h);
  if (n.norm() < 1e-12 * h.norm()) {
    n = Vec3::UnitX();  // equatorial: node line along inertial x, raan = 0
  } else {
    n.normalize();
  }
  el.raan = wrap_2pi(std::atan2(n(1), n(0)));
  Vec3 eh;
  if (el.e < 1e-12) {
    eh = n;  // circular: periapsis at the node, argp = 0, nu = argument of latitude
    el.argp = 0.0;
  } else {
    eh = ev / el.e;
    el.argp = wrap_2pi(std::atan2(n.cross(eh).dot(hh), n.dot(eh)));
  }
  el.nu = wrap_2pi(std::atan2(eh.cross(r).dot(hh), eh.dot(r)));
  return el;
}

Vec6 earth_inertial_to_rotating(const Vec6& rv_km, double theta, const System& sys) {
  const Eigen::Matrix3d rt = rot3(theta).transpose();
  const Vec3 r = rv_km.head<3>() / sys.lu_km;
  const Vec3 v = rv_km.tail<3>() / sys.vu_kms();
  const Vec3 w_cross_r(-r(1), r(0), 0.0);  // omega = z (1 per TU)
  Vec6 s;
  s.head<3>() = rt * r + Vec3(-sys.mu, 0.0, 0.0);
  s.tail<3>() = rt * (v - w_cross_r);
  return s;
}

Vec6 rotating_to_earth_inertial(const Vec6& s, double theta, const System& sys) {
  const Eigen::Matrix3d rm = rot3(theta);
  const Vec3 r = rm * (s.head<3>() - Vec3(-sys.mu, 0.0, 0.0));
  const Vec3 v = rm * s.tail<3>() + Vec3(-r(1), r(0), 0.0);
  Vec6 rv;
  rv << r * sys.lu_km, v * sys.vu_kms();
  return rv;
}

Vec6 kepler_to_rotating(const KeplerElements& el, double theta, const System& sys, double gm) {
  return earth_inertial_to_rotating(kepler_to_inertial(el, gm), theta, sys);
}

}  // namespace cr3bp

// Lagrange points, potential, Jacobi constant.
#include "cr3bp/cr3bp.hpp"

#include <cmath>
#include <stdexcept>

namespace cr3bp {
namespace {

void check_mu(double mu) {
  if (!(mu > 0.0 && mu <= 0.5)) throw std::invalid_argument("cr3bp: mu must be in (0, 1/2]");
}

// Szebehely's quintics in gamma (distance to the nearer primary), see e.g. Szebehely, "Theory
// of Orbits" (1967), Sec. 4.5, or Koon, Lo, Marsden & Ross, "Dynamical Systems, the Three-Body
// Problem and Space Mission Design", Sec. 2.5.
double quintic_newton(int which, double mu) {
  double g;
  if (which == 3) {
    g = 1.0 - 7.0 / 12.0 * mu;
  } else {
    g = std::cbrt(mu / (3.0 * (1.0 - mu)));
  }
  for (int it = 0; it < 100; ++it) {
    double p, dp;
    if (which == 1) {  // g^5 - (3-mu) g^4 + (3-2mu) g^3 - mu g^2 + 2 mu g - mu
      p = ((((g - (3.0 - mu)) * g + (3.0 - 2.0 * mu)) * g - mu) * g + 2.0 * mu) * g - mu;
      dp = (((5.0 * g - 4.0 * (3.0 - mu)) * g + 3.0 * (3.0 - 2.0 * mu)) * g - 2.0 * mu) * g +
           2.0 * mu;
    } else if (which == 2) {  // g^5 + (3-mu) g^4 + (3-2mu) g^3 - mu g^2 - 2 mu g - mu
      p = ((((g + (3.0 - mu)) * g + (3.0 - 2.0 * mu)) * g - mu) * g - 2.0 * mu) * g - mu;
      dp = (((5.0 * g + 4.0 * (3.0 - mu)) * g + 3.0 * (3.0 - 2.0 * mu)) * g - 2.0 * mu) * g -
           2.0 * mu;
    } else {  // g^5 + (2+mu) g^4 + (1+2mu) g^3 - (1-mu) g^2 - 2(1-mu) g - (1-mu)
      const double m1 = 1.0 - mu;
      p = ((((g + (2.0 + mu)) * g + (1.0 + 2.0 * mu)) * g - m1) * g - 2.0 * m1) * g - m1;
      dp = (((5.0 * g + 4.0 * (2.0 + mu)) * g + 3.0 * (1.0 + 2.0 * mu)) * g - 2.0 * m1) * g -
           2.0 * m1;
    }
    const double dg = p / dp;
    g -= dg;
    if (std::abs(dg) <= 4.0 * std::numeric_limits<double>::epsilon() * g) break;
  }
  return g;
}

}  // namespace

double lagrange_gamma(int which, double mu) {
  check_mu(mu);
  if (which < 1 || which > 3) throw std::invalid_argument("lagrange_gamma: which must be 1..3");
  return quintic_newton(which, mu);
}

Vec3 lagrange_point(int which, double mu) {
  check_mu(mu);
  switch (which) {
    case 1:
      return Vec3(1.0 - mu - quintic_newton(1, mu), 0.0, 0.0);
    case 2:
      return Vec3(1.0 - mu + quintic_newton(2, mu), 0.0, 0.0);
    case 3:
      return Vec3(-mu - quintic_newton(3, mu), 0.0, 0.0);
    case 4:
      return Vec3(0.5 - mu, std::sqrt(3.0) / 2.0, 0.0);
    case 5:
      return Vec3(0.5 - mu, -std::sqrt(3.0) / 2.0, 0.0);
    default:
      throw std::invalid_argument("lagrange_point: which must be 1..5");
  }
}

double effective_potential(const Vec3& r, double mu) {
  const double r1 = std::sqrt((r(0) + mu) * (r(0) + mu) + r(1) * r(1) + r(2) * r(2));
  const double r2 = std::sqrt((r(0) - 1.0 + mu) * (r(0) - 1.0 + mu) + r(1) * r(1) + r(2) * r(2));
  return 0.5 * (r(0) * r(0) + r(1) * r(1)) + (1.0 - mu) / r1 + mu / r2;
}

double jacobi(const Vec6& s, double mu) {
  return 2.0 * effective_potential(s.head<3>(), mu) - s.tail<3>().squaredNorm();
}

double jacobi_of_lagrange_point(int which, double mu) {
  return 2.0 * effective_potential(lagrange_point(which, mu), mu);
}

Vec3 potential_gradient(const Vec3& r, double mu) {
  const Vec3 d1(r(0) + mu, r(1), r(2));
  const Vec3 d2(r(0) - 1.0 + mu, r(1), r(2));
  const double r1 = d1.norm(), r2 = d2.norm();
  Vec3 g(r(0), r(1), 0.0);
  g -= (1.0 - mu) / (r1 * r1 * r1) * d1 + mu / (r2 * r2 * r2) * d2;
  return g;
}

Eigen::Matrix3d potential_hessian(const Vec3& r, double mu) {
  const Vec3 d1(r(0) + mu, r(1), r(2));
  const Vec3 d2(r(0) - 1.0 + mu, r(1), r(2));
  const double r1s = d1.squaredNorm(), r2s = d2.squaredNorm();
  const double r1 = std::sqrt(r1s), r2 = std::sqrt(r2s);
  const double m1 = (1.0 - mu) / (r1s * r1), m2 = mu / (r2s * r2);
  Eigen::Matrix3d h = Eigen::Vector3d(1.0, 1.0, 0.0).asDiagonal();
  h += m1 * (3.0 / r1s * d1 * d1.transpose() - Eigen::Matrix3d::Identity());
  h += m2 * (3.0 / r2s * d2 * d2.transpose() - Eigen::Matrix3d::Identity());
  return h;
}

}  // namespace cr3bp

// Variational equations and the CR3BP propagation wrappers.
#include "cr3bp/cr3bp.hpp"

namespace cr3bp {

Mat6 ballistic_jacobian(const Vec6& s, double mu) {
  Mat6 a = Mat6::Zero();
  a.block<3, 3>(0, 3).setIdentity();
  a.block<3, 3>(3, 0) = potential_hessian(s.head<3>(), mu);
  a(3, 4) = 2.0;
  a(4, 3) = -2.0;
  return a;
}

Vec42 with_identity_stm(const Vec6& x) {
  Vec42 s;
  s.head<6>() = x;
  Eigen::Map<Mat6>(s.data() + 6).setIdentity();
  return s;
}

Vec42 variational_rhs(const Vec42& s, double mu) {
  const Vec6 x = s.head<6>();
  Vec42 d;
  d.head<6>() = ballistic_rhs<double>(x, mu);
  const Mat6 a = ballistic_jacobian(x, mu);
  Eigen::Map<Mat6>(d.data() + 6).noalias() = a * Eigen::Map<const Mat6>(s.data() + 6);
  return d;
}

Rk45Result<6> propagate(const Vec6& x0, double t0, double tf, double mu, const Rk45Options& opt) {
  return propagate_rk45([mu](double, const Vec6& x) { return ballistic_rhs<double>(x, mu); }, x0,
                        t0, tf, opt);
}

StmResult propagate_with_stm(const Vec6& x0, double t0, double tf, double mu,
                             const Rk45Options& opt) {
  StmResult r;
  r.raw = propagate_rk45([mu](double, const Vec42& s) { return variational_rhs(s, mu); },
                         with_identity_stm(x0), t0, tf, opt);
  r.x = state_of(r.raw.x);
  r.stm = stm_of(r.raw.x);
  return r;
}

Rk45Result<7> propagate_low_thrust(const Vec7& x0, const Vec3& u, double t0, double tf,
                                   const LowThrustParams& p, const Rk45Options& opt) {
  return propagate_rk45([&p, &u](double, const Vec7& x) { return low_thrust_rhs<double>(x, u, p); },
                        x0, t0, tf, opt);
}

}  // namespace cr3bp

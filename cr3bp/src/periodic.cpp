// Differential correction and continuation of xz-symmetric periodic orbits (Lyapunov, halo).
#include <Eigen/Dense>

#include <cmath>
#include <numbers>
#include <string>

#include "cr3bp/cr3bp.hpp"

namespace cr3bp {
namespace {

using Vec3d = Eigen::Vector3d;
using Mat3d = Eigen::Matrix3d;

// State at the first y = 0 crossing after departing y = 0, with the STM Phi(t_half, 0).
struct HalfPeriod {
  double t = 0.0;
  Vec6 x;
  Mat6 stm;
  Eigen::Matrix<double, 2, 3> jac;  // d(vx_f, vz_f) / d(x0, z0, vy0), crossing time adjusted
  Eigen::Vector2d f;                // (vx_f, vz_f)
};

HalfPeriod half_period(const Vec6& x0, double period_guess, double mu, const Rk45Options& integ) {
  Rk45Options o = integ;
  o.dense = true;
  auto rhs = [mu](double, const Vec42& s) { return variational_rhs(s, mu); };
  const double chunk = period_guess > 0.0 ? 0.6 * period_guess : 2.0;
  double ta = 0.0;
  Vec42 sa = with_identity_stm(x0);
  // Sign of y right after departure (y(0) = 0): that of vy0, or of the first stored step.
  double tk = 0.0;
  Vec42 sk;
  bool found = false;
  bool first = true;
  double sign0 = 0.0;
  for (int c = 0; c < 12 && !found; ++c) {
    const auto r = propagate_rk45(rhs, sa, ta, ta + chunk, o);
    if (!r.success) throw CorrectionError("half_period: propagation failed: " + r.message);
    for (std::size_t i = 1; i < r.states.size(); ++i) {
      const double y = r.states[i](1);
      if (first) {
        sign0 = y > 0.0 ? 1.0 : -1.0;
        first = false;
        continue;
      }
      if (y * sign0 <= 0.0) {
        tk = r.steps.t[i - 1];
        sk = r.states[i - 1];
        found = true;
        break;
      }
    }
    ta = r.t;
    sa = r.x;
  }
  if (!found) throw CorrectionError("half_period: no y = 0 crossing found");
  // Newton on the crossing time, each iterate propagated from the last step before it.
  double tc = tk;
  Vec42 sc = sk;
  for (int it = 0; it < 30; ++it) {
    const double y = sc(1), vy = sc(4);
    const double dt = -y / vy;
    tc += dt;
    const auto r = propagate_rk45(rhs, sk, tk, tc, integ);
    sc = r.x;
    if (std::abs(dt) < 1e-15 * std::max(1.0, std::abs(tc)) || std::abs(sc(1)) < 1e-15) break;
  }
  HalfPeriod hp;
  hp.t = tc;
  hp.x = state_of(sc);
  hp.stm = stm_of(sc);
  const Vec6 xd = ballistic_rhs<double>(hp.x, mu);
  const int cols[3] = {0, 2, 4};
  const int rows[2] = {3, 5};
  for (int r = 0; r < 2; ++r) {
    for (int c = 0; c < 3; ++c) {
      hp.jac(r, c) = hp.stm(rows[r], cols[c]) - xd(rows[r]) / hp.x(4) * hp.stm(1, cols[c]);
    }
  }
  hp.f << hp.x(3), hp.x(5);
  return hp;
}

Vec6 from_params(const Vec3d& p) {
  Vec6 x = Vec6::Zero();
  x(0) = p(0);
  x(2) = p(1);
  x(4) = p(2);
  return x;
}
Vec3d to_params(const Vec6& x) {
  return Vec3d(x(0), x(2), x(4));
}

Vec3d jacobi_gradient(const Vec3d& p, double mu) {  // dC / d(x0, z0, vy0) on y = vx = vz = 0
  const Vec3 g = potential_gradient(Vec3(p(0), 0.0, p(1)), mu);
  return Vec3d(2.0 * g(0), 2.0 * g(2), -2.0 * p(2));
}

PeriodicOrbit make_orbit(const Vec6& x0, const HalfPeriod& hp, int iters, double mu) {
  PeriodicOrbit o;
  o.x0 = x0;
  o.period = 2.0 * hp.t;
  o.jacobi = jacobi(x0, mu);
  o.iterations = iters;
  o.residual = hp.f.cwiseAbs().maxCoeff();
  return o;
}

// In-plane linear frequency and amplitude ratio at a collinear point.
void linear_collinear(int which, double mu, double* lambda, double* kappa) {
  const Vec3 l = lagrange_point(which, mu);
  const double c2 =
      mu / std::pow(std::abs(l(0) - 1.0 + mu), 3) + (1.0 - mu) / std::pow(std::abs(l(0) + mu), 3);
  const double lam = std::sqrt((2.0 - c2 + std::sqrt(9.0 * c2 * c2 - 8.0 * c2)) / 2.0);
  *lambda = lam;
  *kappa = (lam * lam + 1.0 + 2.0 * c2) / (2.0 * lam);
}

// 3x3 Newton on (vx, vz, g(p)) = 0 with an extra scalar constraint g (value, gradient).
template <typename G>
bool newton3(Vec3d* p, double period_guess, double mu, const CorrectionOptions& opt, G&& g,
             HalfPeriod* hp_out, int* iters) {
  double tg = period_guess;
  for (int it = 0; it <= opt.max_iter; ++it) {
    const HalfPeriod hp = half_period(from_params(*p), tg, mu, opt.integ);
    tg = 2.0 * hp.t;
    double gv;
    Vec3d gg;
    g(*p, &gv, &gg);
    const double res = std::max(hp.f.cwiseAbs().maxCoeff(), std::abs(gv));
    if (res < opt.tol) {
      *hp_out = hp;
      *iters = it;
      return true;
    }
    Mat3d a;
    a.topRows<2>() = hp.jac;
    a.row(2) = gg.transpose();
    Eigen::Vector3d b(-hp.f(0), -hp.f(1), -gv);
    const Vec3d dp = a.fullPivLu().solve(b);
    if (!dp.allFinite()) return false;
    *p += dp;
  }
  return false;
}

}  // namespace

PeriodicOrbit correct_lyapunov(double x0, double vy0_guess, double period_guess, double mu,
                               const CorrectionOptions& opt) {
  Vec6 x = Vec6::Zero();
  x(0) = x0;
  x(4) = vy0_guess;
  double tg = period_guess;
  for (int it = 0; it <= opt.max_iter; ++it) {
    const HalfPeriod hp = half_period(x, tg, mu, opt.integ);
    tg = 2.0 * hp.t;
    if (std::abs(hp.f(0)) < opt.tol) return make_orbit(x, hp, it, mu);
    x(4) -= hp.f(0) / hp.jac(0, 2);
  }
  throw CorrectionError("correct_lyapunov: no convergence");
}

PeriodicOrbit lyapunov_orbit(int which, double ax, double mu, const CorrectionOptions& opt) {
  if (which != 1 && which != 2) throw std::invalid_argument("lyapunov_orbit: which must be 1 or 2");
  double lam, kap;
  linear_collinear(which, mu, &lam, &kap);
  const double xl = lagrange_point(which, mu)(0);
  const int n = std::max(1, static_cast<int>(std::ceil(std::abs(ax) / 0.005)));
  double period = 2.0 * std::numbers::pi / lam;
  double v_prev = 0.0, v_prev2 = 0.0;
  PeriodicOrbit orb;
  for (int k = 1; k <= n; ++k) {
    const double a = ax * k / n;
    double vguess = kap * lam * a;  // linear solution x = -a cos(lam t), y = kap a sin(lam t)
    if (k >= 3)
      vguess = 2.0 * v_prev - v_prev2;
    else if (k == 2)
      vguess = v_prev * 2.0;
    orb = correct_lyapunov(xl - a, vguess, period, mu, opt);
    period = orb.period;
    v_prev2 = v_prev;
    v_prev = orb.x0(4);
  }
  return orb;
}

PeriodicOrbit halo_richardson_guess(int which, double az_nd, HaloFamily family, double mu) {
  // Richardson, "Analytic construction of periodic orbits about the collinear points",
  // Celestial Mechanics 22 (1980) 241-253; coefficients as in Koon, Lo, Marsden & Ross (2011),
  // and Grebow (2006, MSc thesis, Purdue), Appendix. Lengths scaled by gamma, origin at L_i,
  // x axis along the rotating x axis.
  if (which != 1 && which != 2) throw std::invalid_argument("halo_richardson_guess: L1 or L2");
  const double g = lagrange_gamma(which, mu);
  auto cn = [&](int n) {
    const double sgn = (n % 2 == 0) ? 1.0 : -1.0;
    if (which == 1) {
      return (mu + sgn * (1.0 - mu) * std::pow(g / (1.0 - g), n + 1)) / (g * g * g);
    }
    return (sgn * mu + sgn * (1.0 - mu) * std::pow(g / (1.0 + g), n + 1)) / (g * g * g);
  };
  const double c2 = cn(2), c3 = cn(3), c4 = cn(4);
  const double lam = std::sqrt((2.0 - c2 + std::sqrt(9.0 * c2 * c2 - 8.0 * c2)) / 2.0);
  const double l2 = lam * lam;
  const double k = (l2 + 1.0 + 2.0 * c2) / (2.0 * lam);
  const double k2 = k * k;
  const double delta = l2 - c2;
  const double d1 = 3.0 * l2 / k * (k * (6.0 * l2 - 1.0) - 2.0 * lam);
  const double d2 = 8.0 * l2 / k * (k * (11.0 * l2 - 1.0) - 2.0 * lam);
  const double a21 = 3.0 * c3 * (k2 - 2.0) / (4.0 * (1.0 + 2.0 * c2));
  const double a22 = 3.0 * c3 / (4.0 * (1.0 + 2.0 * c2));
  const double a23 =
      -3.0 * c3 * lam / (4.0 * k * d1) * (3.0 * k2 * k * lam - 6.0 * k * (k - lam) + 4.0);
  const double a24 = -3.0 * c3 * lam / (4.0 * k * d1) * (2.0 + 3.0 * k * lam);
  const double b21 = -3.0 * c3 * lam / (2.0 * d1) * (3.0 * k * lam - 4.0);
  const double b22 = 3.0 * c3 * lam / d1;
  const double d21 = -c3 / (2.0 * l2);
  const double a31 = -9.0 * lam / (4.0 * d2) * (4.0 * c3 * (k * a23 - b21) + k * c4 * (4.0 + k2)) +
                     (9.0 * l2 + 1.0 - c2) / (2.0 * d2) *
                         (3.0 * c3 * (2.0 * a23 - k * b21) + c4 * (2.0 + 3.0 * k2));
  const double a32 = -1.0 / d2 *
                     (9.0 * lam / 4.0 * (4.0 * c3 * (k * a24 - b22) + k * c4) +
                      1.5 * (9.0 * l2 + 1.0 - c2) * (c3 * (k * b22 + d21 - 2.0 * a24) - c4));
  const double b31 =
      3.0 / (8.0 * d2) *
      (8.0 * lam * (3.0 * c3 * (k * b21 - 2.0 * a23) - c4 * (2.0 + 3.0 * k2)) +
       (9.0 * l2 + 1.0 + 2.0 * c2) * (4.0 * c3 * (k * a23 - b21) + k * c4 * (4.0 + k2)));
  const double b32 =
      1.0 / d2 *
      (9.0 * lam * (c3 * (k * b22 + d21 - 2.0 * a24) - c4) +
       3.0 / 8.0 * (9.0 * l2 + 1.0 + 2.0 * c2) * (4.0 * c3 * (k * a24 - b22) + k * c4));
  const double d31 = 3.0 / (64.0 * l2) * (4.0 * c3 * a24 + c4);
  const double d32 = 3.0 / (64.0 * l2) * (4.0 * c3 * (a23 - d21) + c4 * (4.0 + k2));
  const double den = 2.0 * lam * (lam * (1.0 + k2) - 2.0 * k);
  const double s1 = (1.5 * c3 * (2.0 * a21 * (k2 - 2.0) - a23 * (k2 + 2.0) - 2.0 * k * b21) -
                     3.0 / 8.0 * c4 * (3.0 * k2 * k2 - 8.0 * k2 + 8.0)) /
                    den;
  const double s2 =
      (1.5 * c3 * (2.0 * a22 * (k2 - 2.0) + a24 * (k2 + 2.0) + 2.0 * k * b22 + 5.0 * d21) +
       3.0 / 8.0 * c4 * (12.0 - k2)) /
      den;
  const double a1 = -1.5 * c3 * (2.0 * a21 + a23 + 5.0 * d21) - 3.0 / 8.0 * c4 * (12.0 - k2);
  const double a2 = 1.5 * c3 * (a24 - 2.0 * a22) + 9.0 / 8.0 * c4;
  const double l1c = a1 + 2.0 * l2 * s1;
  const double l2c = a2 + 2.0 * l2 * s2;
  const double az = az_nd / g;
  const double ax2 = -(l2c * az * az + delta) / l1c;
  if (!(ax2 > 0.0)) throw CorrectionError("halo_richardson_guess: amplitude below bifurcation");
  const double ax = std::sqrt(ax2);
  const double omega = 1.0 + s1 * ax2 + s2 * az * az;
  const double dm = family == HaloFamily::kNorthern ? 1.0 : -1.0;  // 2 - m, m = 1 or 3
  // Phase tau1 = 0: the xz-plane crossing.
  const double x = a21 * ax2 + a22 * az * az - ax + (a23 * ax2 - a24 * az * az) +
                   (a31 * ax2 * ax - a32 * ax * az * az);
  const double z =
      dm * az + dm * d21 * ax * az * (1.0 - 3.0) + dm * (d32 * az * ax2 - d31 * az * az * az);
  const double vy =
      lam * omega *
      (k * ax + 2.0 * (b21 * ax2 - b22 * az * az) + 3.0 * (b31 * ax2 * ax - b32 * ax * az * az));
  const double xl = lagrange_point(which, mu)(0);
  PeriodicOrbit o;
  o.x0 << xl + g * x, 0.0, g * z, 0.0, g * vy, 0.0;
  o.period = 2.0 * std::numbers::pi / (lam * omega);
  o.jacobi = jacobi(o.x0, mu);
  return o;
}

PeriodicOrbit correct_halo(const Vec6& guess, double period_guess, double mu, HaloFix fix,
                           const CorrectionOptions& opt) {
  Vec6 x = guess;
  x(1) = x(3) = x(5) = 0.0;
  const int ca = fix == HaloFix::kZ0 ? 0 : 1;  // column in (x0, z0, vy0) that is varied
  const int ia = fix == HaloFix::kZ0 ? 0 : 2;  // matching state index
  double tg = period_guess;
  for (int it = 0; it <= opt.max_iter; ++it) {
    const HalfPeriod hp = half_period(x, tg, mu, opt.integ);
    tg = 2.0 * hp.t;
    if (hp.f.cwiseAbs().maxCoeff() < opt.tol) return make_orbit(x, hp, it, mu);
    Eigen::Matrix2d a;
    a.col(0) = hp.jac.col(ca);
    a.col(1) = hp.jac.col(2);
    const Eigen::Vector2d d = a.fullPivLu().solve(-hp.f);
    if (!d.allFinite()) break;
    x(ia) += d(0);
    x(4) += d(1);
  }
  throw CorrectionError("correct_halo: no convergence");
}

PeriodicOrbit halo_with_jacobi(int which, HaloFamily family, double c_target, double mu,
                               const CorrectionOptions& opt) {
  // Work with the northern family and mirror at the end (the families are z-mirror images).
  auto finish = [&](PeriodicOrbit o) {
    if (family == HaloFamily::kSouthern) o.x0(2) = -o.x0(2);
    return o;
  };
  auto jac_constraint = [&](const Vec3d& p, double* v, Vec3d* gr) {
    *v = jacobi(from_params(p), mu) - c_target;
    *gr = jacobi_gradient(p, mu);
  };
  auto solve_at_target = [&](Vec3d p, double period, PeriodicOrbit* out) {
    HalfPeriod hp;
    int iters = 0;
    bool ok = false;
    try {
      ok = newton3(&p, period, mu, opt, jac_constraint, &hp, &iters);
    } catch (const CorrectionError&) {
      ok = false;
    }
    if (ok && p(1) > 0.0) *out = finish(make_orbit(from_params(p), hp, iters, mu));
    return ok && p(1) > 0.0;
  };
  PeriodicOrbit result;
  CorrectionOptions cont = opt;  // looser tolerances for intermediate orbits
  cont.integ.rtol = std::max(opt.integ.rtol, 1e-10);
  cont.integ.atol = std::max(opt.integ.atol, 1e-10);
  cont.tol = std::max(opt.tol, 1e-9);
  // 1) Direct: the Richardson amplitude whose approximate C is c_target, then the 3x3 Newton.
  auto guess_c = [&](double az) {
    try {
      return halo_richardson_guess(which, az, HaloFamily::kNorthern, mu).jacobi;
    } catch (const CorrectionError&) {
      return std::numeric_limits<double>::quiet_NaN();
    }
  };
  double lo = 0.002;
  double az_target = 0.0;  // 0: the Richardson approximation never reaches c_target
  for (int k = 1; k <= 60; ++k) {
    const double hi = 0.002 + 0.2 * k / 60.0;
    const double clo = guess_c(lo), chi = guess_c(hi);
    if (std::isfinite(clo) && std::isfinite(chi) && (clo - c_target) * (chi - c_target) <= 0.0) {
      double a = lo, b = hi;
      for (int it = 0; it < 40; ++it) {
        const double m = 0.5 * (a + b);
        if ((guess_c(a) - c_target) * (guess_c(m) - c_target) <= 0.0) {
          b = m;
        } else {
          a = m;
        }
      }
      az_target = 0.5 * (a + b);
      break;
    }
    lo = hi;
  }
  // Correct Richardson guesses from az_target downwards until the corrected orbit stays close
  // to its guess (the third-order guess degrades for large amplitudes, notably at L2).
  PeriodicOrbit cur;
  bool have_start = false;
  for (double az = az_target; az > 0.009; az *= 0.8) {
    try {
      const PeriodicOrbit g = halo_richardson_guess(which, az, HaloFamily::kNorthern, mu);
      const PeriodicOrbit h = correct_halo(g.x0, g.period, mu, HaloFix::kZ0, cont);
      if (std::abs(h.jacobi - g.jacobi) > 5e-3 || h.x0(2) <= 0.0) continue;
      if (std::abs(h.jacobi - c_target) < 5e-3 &&
          solve_at_target(to_params(h.x0), h.period, &result)) {
        return result;
      }
      cur = h;
      have_start = true;
      break;
    } catch (const CorrectionError&) {
    }
  }
  // 2) Otherwise continue along the family from there, or from a small halo near the
  //    bifurcation (looser tolerances while continuing, opt for the final solve).
  if (!have_start) {
    const PeriodicOrbit g = halo_richardson_guess(which, 0.01, HaloFamily::kNorthern, mu);
    cur = correct_halo(g.x0, g.period, mu, HaloFix::kZ0, cont);
  }
  // Pseudo-arclength continuation in p = (x0, z0, vy0).
  HalfPeriod hp = half_period(cur.x0, cur.period, mu, cont.integ);
  Vec3d p = to_params(cur.x0);
  auto tangent = [](const Eigen::Matrix<double, 2, 3>& j) {
    Vec3d t = Vec3d(j.row(0).transpose()).cross(Vec3d(j.row(1).transpose()));
    return Vec3d(t.normalized());
  };
  Vec3d tan = tangent(hp.jac);
  const double dir = c_target > cur.jacobi ? 1.0 : -1.0;
  if (jacobi_gradient(p, mu).dot(tan) * dir < 0.0) tan = -tan;
  double ds = 0.01;
  double c_prev = cur.jacobi;
  double period = cur.period;
  for (int step = 0; step < 2000; ++step) {
    const Vec3d pred = p + ds * tan;
    Vec3d q = pred;
    HalfPeriod hq;
    int iters = 0;
    const Vec3d t_fixed = tan;
    bool ok = false;
    try {
      ok = newton3(
          &q, period, mu, cont,
          [&](const Vec3d& x, double* v, Vec3d* gr) {
            *v = t_fixed.dot(x - pred);
            *gr = t_fixed;
          },
          &hq, &iters);
    } catch (const CorrectionError&) {
      ok = false;
    }
    if (!ok || q(1) <= 0.0) {
      ds *= 0.5;
      if (ds < 1e-7) throw CorrectionError("halo_with_jacobi: continuation step underflow");
      continue;
    }
    const double cq = jacobi(from_params(q), mu);
    if ((cq - c_target) * (c_prev - c_target) <= 0.0) {
      const double w = (c_target - c_prev) / (cq - c_prev);
      if (solve_at_target(p + w * (q - p), 2.0 * hq.t, &result)) return result;
      throw CorrectionError("halo_with_jacobi: final Newton solve failed");
    }
    if ((cq - c_prev) * dir < 0.0 && step > 0) {
      throw CorrectionError("halo_with_jacobi: Jacobi constant turned away from the target");
    }
    Vec3d tn = tangent(hq.jac);
    if (tn.dot(tan) < 0.0) tn = -tn;
    tan = tn;
    p = q;
    c_prev = cq;
    period = 2.0 * hq.t;
    if (iters <= 3) ds = std::min(1.5 * ds, 0.05);
  }
  throw CorrectionError("halo_with_jacobi: target Jacobi constant not reached");
}

}  // namespace cr3bp

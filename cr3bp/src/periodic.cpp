// Differential correction and continuation of xz-symmetric periodic orbits (Lyapunov, halo).
#include <Eigen/Dense>

#include <algorithm>
#include <array>
#include <cmath>
#include <complex>
#include <limits>
#include <numbers>
#include <string>
#include <utility>
#include <vector>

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
  std::vector<double> ts;           // accepted-step times on [0, t], then t (samples only)
  std::vector<Vec6> xs;             // states at ts (samples only)
};

HalfPeriod half_period(const Vec6& x0, double period_guess, double mu, const Rk45Options& integ,
                       bool samples = false) {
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
  std::vector<double> ts;
  std::vector<Vec6> xs;
  for (int c = 0; c < 12 && !found; ++c) {
    const auto r = propagate_rk45(rhs, sa, ta, ta + chunk, o);
    if (!r.success) throw CorrectionError("half_period: propagation failed: " + r.message);
    std::size_t end = r.states.size();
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
        end = i;
        break;
      }
    }
    if (samples) {
      for (std::size_t i = (c == 0 ? 0 : 1); i < end; ++i) {
        ts.push_back(r.steps.t[i]);
        xs.push_back(state_of(r.states[i]));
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
  if (samples) {
    ts.push_back(tc);
    xs.push_back(hp.x);
    hp.ts = std::move(ts);
    hp.xs = std::move(xs);
  }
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
    HalfPeriod hp = half_period(from_params(*p), tg, mu, opt.integ, true);
    tg = 2.0 * hp.t;
    double gv;
    Vec3d gg;
    g(*p, &gv, &gg);
    const double res = std::max(hp.f.cwiseAbs().maxCoeff(), std::abs(gv));
    if (res < opt.tol) {
      *hp_out = std::move(hp);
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

// ---- Halo families ------------------------------------------------------------------------

// Cubic Hermite interpolation of the position between two states h apart in time, s in [0, 1].
Vec3 hermite_position(const Vec6& a, const Vec6& b, double h, double s) {
  const double s2 = s * s, s3 = s2 * s;
  return Vec3((2.0 * s3 - 3.0 * s2 + 1.0) * a.head<3>() + (s3 - 2.0 * s2 + s) * h * a.tail<3>() +
              (-2.0 * s3 + 3.0 * s2) * b.head<3>() + (s3 - s2) * h * b.tail<3>());
}

// Minimum of f(position) along sampled states: the smallest sample, refined by golden-section
// search on the Hermite interpolant of the steps on either side of it.
template <typename F>
double min_along(const std::vector<double>& ts, const std::vector<Vec6>& xs, F&& f) {
  std::size_t k = 0;
  double best = f(Vec3(xs[0].head<3>()));
  for (std::size_t i = 1; i < xs.size(); ++i) {
    const double v = f(Vec3(xs[i].head<3>()));
    if (v < best) {
      best = v;
      k = i;
    }
  }
  const double g = 0.5 * (std::sqrt(5.0) - 1.0);
  for (std::size_t j = (k > 0 ? k - 1 : 0); j <= k && j + 1 < xs.size(); ++j) {
    const double h = ts[j + 1] - ts[j];
    auto fs = [&](double s) { return f(hermite_position(xs[j], xs[j + 1], h, s)); };
    double a = 0.0, b = 1.0;
    double c = b - g * (b - a), d = a + g * (b - a);
    double fc = fs(c), fd = fs(d);
    for (int it = 0; it < 40; ++it) {
      if (fc < fd) {
        b = d;
        d = c;
        fd = fc;
        c = b - g * (b - a);
        fc = fs(c);
      } else {
        a = c;
        c = d;
        fc = fd;
        d = a + g * (b - a);
        fd = fs(d);
      }
    }
    best = std::min(best, std::min(fc, fd));
  }
  return best;
}

// Stability indices from the half-period STM of an x-z symmetric orbit:
// M = G Phi(T/2)^-1 G Phi(T/2) (time-reversal symmetry), trivial pair = the two eigenvalues
// closest to 1, the other four paired into reciprocal pairs (the pairing with products
// closest to 1).
void stability_from_half(const Mat6& phi_h, HaloMember* m) {
  Vec6 gd;
  gd << 1.0, -1.0, 1.0, -1.0, 1.0, -1.0;
  const Mat6 g = gd.asDiagonal();
  const Mat6 mon = g * phi_h.fullPivLu().inverse() * g * phi_h;
  Eigen::EigenSolver<Mat6> es(mon, false);
  const Eigen::Matrix<std::complex<double>, 6, 1> ev = es.eigenvalues();
  std::array<int, 6> idx = {0, 1, 2, 3, 4, 5};
  std::sort(idx.begin(), idx.end(),
            [&](int a, int b) { return std::abs(ev(a) - 1.0) < std::abs(ev(b) - 1.0); });
  const std::array<std::complex<double>, 4> l = {ev(idx[2]), ev(idx[3]), ev(idx[4]), ev(idx[5])};
  const int pairs[3][4] = {{0, 1, 2, 3}, {0, 2, 1, 3}, {0, 3, 1, 2}};
  int best = 0;
  double best_cost = std::numeric_limits<double>::infinity();
  for (int k = 0; k < 3; ++k) {
    const double cost = std::abs(l[pairs[k][0]] * l[pairs[k][1]] - 1.0) +
                        std::abs(l[pairs[k][2]] * l[pairs[k][3]] - 1.0);
    if (cost < best_cost) {
      best_cost = cost;
      best = k;
    }
  }
  const std::complex<double> k1 = 0.5 * (l[pairs[best][0]] + l[pairs[best][1]]);
  const std::complex<double> k2 = 0.5 * (l[pairs[best][2]] + l[pairs[best][3]]);
  m->complex_instability = std::abs(k1.imag()) > 1e-6 * std::max(1.0, std::abs(k1)) ||
                           std::abs(k2.imag()) > 1e-6 * std::max(1.0, std::abs(k2));
  m->broucke = {k1.real(), k2.real()};
  if (std::abs(m->broucke[1]) > std::abs(m->broucke[0])) std::swap(m->broucke[0], m->broucke[1]);
  double lmax = 0.0;
  for (const auto& li : l) lmax = std::max(lmax, std::abs(li));
  m->stability_index = 0.5 * (lmax + 1.0 / lmax);
}

// az, perilune and stability of the orbit through x0 from its half-period data (the other
// half is the mirror image y -> -y, so it has the same extrema).
HaloMember describe(const Vec6& x0, const HalfPeriod& hp, int iters, double mu) {
  HaloMember m;
  m.orbit = make_orbit(x0, hp, iters, mu);
  m.az = -min_along(hp.ts, hp.xs, [](const Vec3& r) { return -std::abs(r(2)); });
  const Vec3 moon(1.0 - mu, 0.0, 0.0);
  m.perilune =
      std::sqrt(min_along(hp.ts, hp.xs, [&](const Vec3& r) { return (r - moon).squaredNorm(); }));
  stability_from_half(hp.stm, &m);
  return m;
}

Vec3d family_tangent(const Eigen::Matrix<double, 2, 3>& j) {
  return Vec3d(j.row(0).transpose()).cross(Vec3d(j.row(1).transpose())).normalized();
}

// One Illinois update of the bracket [lo, hi] (points with the function's value in .g) by the
// new point mid: mid replaces the end whose g has its sign. When the same end is replaced twice
// in a row, the other end's g is halved. side is the end replaced last (-1 lo, 1 hi, 0 none).
template <typename Pt>
void illinois_update(Pt& lo, Pt& hi, const Pt& mid, int& side) {
  if ((mid.g > 0.0) == (lo.g > 0.0)) {
    lo = mid;
    if (side == -1) hi.g *= 0.5;
    side = -1;
  } else {
    hi = mid;
    if (side == 1) lo.g *= 0.5;
    side = 1;
  }
}

// A point of the (northern) family: parameters, unit tangent, half-period data, properties.
struct FamilyNode {
  Vec3d p;
  Vec3d tan;
  HalfPeriod hp;
  HaloMember member;
};

// The planar Lyapunov orbit where the halo family of L<which> bifurcates, started on its
// crossing farther from the Moon: the Lyapunov family (x0 = x_L - ax, natural-parameter steps
// in ax) is scanned for a sign change of d vz / d z0 at the half period, which is refined by
// Illinois iterations on ax.
FamilyNode halo_bifurcation(int which, double mu, const CorrectionOptions& scan,
                            const CorrectionOptions& fine) {
  double lam, kap;
  linear_collinear(which, mu, &lam, &kap);
  const double xl = lagrange_point(which, mu)(0);
  struct Sample {
    double ax, g, vy, period;
  };
  auto eval = [&](double ax, double vy_guess, double period, const CorrectionOptions& o) {
    const PeriodicOrbit orb = correct_lyapunov(xl - ax, vy_guess, period, mu, o);
    const HalfPeriod hp = half_period(orb.x0, orb.period, mu, o.integ);
    return Sample{ax, hp.jac(1, 1), orb.x0(4), orb.period};
  };
  const double dax = 0.004;
  std::vector<Sample> hist;
  Sample lo{}, hi{};
  bool bracket = false;
  for (int k = 1; k <= 100 && !bracket; ++k) {
    const double ax = dax * k;
    double vy = kap * lam * ax, period = 2.0 * std::numbers::pi / lam;
    const std::size_t n = hist.size();
    if (n >= 2) {
      vy = 2.0 * hist[n - 1].vy - hist[n - 2].vy;
      period = 2.0 * hist[n - 1].period - hist[n - 2].period;
    } else if (n == 1) {
      vy = 2.0 * hist[0].vy;
      period = hist[0].period;
    }
    hist.push_back(eval(ax, vy, period, scan));
    if (n >= 1 && hist[n - 1].g * hist[n].g <= 0.0) {
      lo = hist[n - 1];
      hi = hist[n];
      bracket = true;
    }
  }
  if (!bracket) throw CorrectionError("halo_family: no halo bifurcation on the Lyapunov family");
  lo = eval(lo.ax, lo.vy, lo.period, fine);
  hi = eval(hi.ax, hi.vy, hi.period, fine);
  int side = 0;
  Sample mid = lo;
  for (int it = 0; it < 60; ++it) {
    double ax = (lo.ax * hi.g - hi.ax * lo.g) / (hi.g - lo.g);
    if (!(ax > std::min(lo.ax, hi.ax) && ax < std::max(lo.ax, hi.ax))) ax = 0.5 * (lo.ax + hi.ax);
    const double w = (ax - lo.ax) / (hi.ax - lo.ax);
    mid = eval(ax, lo.vy + w * (hi.vy - lo.vy), lo.period + w * (hi.period - lo.period), fine);
    if (mid.g == 0.0 || std::abs(hi.ax - lo.ax) < 1e-14) break;
    illinois_update(lo, hi, mid, side);
    if (std::abs(mid.g) < 1e-13) break;
  }
  Vec6 x0 = Vec6::Zero();
  x0(0) = xl - mid.ax;
  x0(4) = mid.vy;
  HalfPeriod hp = half_period(x0, mid.period, mu, fine.integ, true);
  if (which == 2) {  // start on the far-side crossing, x > x_L2
    x0(0) = hp.x(0);
    x0(4) = hp.x(4);
    hp = half_period(x0, 2.0 * hp.t, mu, fine.integ, true);
  }
  FamilyNode node;
  node.p = to_params(x0);
  node.tan = Vec3d(0.0, 1.0, 0.0);  // the halo branch leaves the planar family along z0
  node.member = describe(x0, hp, 0, mu);
  node.hp = std::move(hp);
  return node;
}

// Pseudo-arclength corrector: the point of the family on the hyperplane
// tan . (p - base) = sigma, from the guess *p.
bool arclength_correct(Vec3d* p, const Vec3d& base, const Vec3d& tan, double sigma,
                       double period_guess, double mu, const CorrectionOptions& opt, HalfPeriod* hp,
                       int* iters) {
  try {
    return newton3(
        p, period_guess, mu, opt,
        [&](const Vec3d& q, double* v, Vec3d* gr) {
          *v = tan.dot(q - base) - sigma;
          *gr = tan;
        },
        hp, iters);
  } catch (const CorrectionError&) {
    return false;
  }
}

// Continues the northern halo family of L<which> from its bifurcation; visit(prev, cur) is
// called for each member (prev == nullptr for the bifurcation orbit) and stops the
// continuation by returning false.
template <typename Visit>
void trace_family(int which, double mu, const HaloFamilyOptions& fo, Visit&& visit) {
  if (which != 1 && which != 2) throw std::invalid_argument("halo_family: which must be 1 or 2");
  CorrectionOptions fine;  // the bifurcation itself is located with the default tolerances
  FamilyNode cur = halo_bifurcation(which, mu, fo.corr, fine);
  if (cur.member.perilune < fo.min_perilune || !visit(static_cast<const FamilyNode*>(nullptr), cur))
    return;
  const double cos_turn = std::cos(fo.max_turn_deg * std::numbers::pi / 180.0);
  double ds = fo.ds;
  for (int m = 1; m < fo.max_members;) {
    const Vec3d pred = cur.p + ds * cur.tan;
    Vec3d q = pred;
    HalfPeriod hq;
    int iters = 0;
    bool ok = arclength_correct(&q, pred, cur.tan, 0.0, 2.0 * cur.hp.t, mu, fo.corr, &hq, &iters);
    Vec3d tn = cur.tan;
    if (ok) {
      tn = family_tangent(hq.jac);
      if (tn.dot(cur.tan) < 0.0) tn = -tn;
      ok = q(1) > 0.0 && tn.allFinite() && tn.dot(cur.tan) >= cos_turn;
    }
    if (!ok) {
      ds *= 0.5;
      if (ds < fo.ds_min) return;  // continuation cannot proceed: the family ends here
      continue;
    }
    FamilyNode nx;
    nx.p = q;
    nx.tan = tn;
    nx.member = describe(from_params(q), hq, iters, mu);
    nx.member.arclength = cur.member.arclength + ds;
    nx.hp = std::move(hq);
    if (nx.member.perilune < fo.min_perilune) {
      // Past the end: shorten the step until the last member is within ~1% of the limit.
      if (cur.member.perilune > 1.01 * fo.min_perilune && ds > 16.0 * fo.ds_min) {
        ds *= 0.5;
        continue;
      }
      return;
    }
    const bool go = visit(&cur, nx);
    cur = std::move(nx);
    ++m;
    if (!go) return;
    if (iters <= 3) ds = std::min(1.5 * ds, fo.ds_max);
  }
}

HaloMember mirrored(HaloMember m, HaloFamily family) {
  if (family == HaloFamily::kSouthern) m.orbit.x0(2) = -m.orbit.x0(2);
  return m;
}

// Value of a HaloParameter of a northern member (z0 of the northern family).
double parameter_of(HaloParameter param, const HaloMember& m) {
  switch (param) {
    case HaloParameter::kJacobi:
      return m.orbit.jacobi;
    case HaloParameter::kPeriod:
      return m.orbit.period;
    case HaloParameter::kX0:
      return m.orbit.x0(0);
    case HaloParameter::kZ0:
      return m.orbit.x0(2);
    case HaloParameter::kAz:
      return m.az;
    case HaloParameter::kPerilune:
      return m.perilune;
  }
  return 0.0;
}

// Refines a sign change of parameter - value between consecutive members a and b: Illinois
// iterations on the arclength sigma from a (hyperplane a.tan . (p - a.p) = sigma), each point
// corrected with opt; for kJacobi, kX0 and kZ0 the result is polished by the square Newton
// solve with that constraint.
bool refine_between(const FamilyNode& a, const FamilyNode& b, HaloParameter param, double value,
                    double mu, const CorrectionOptions& opt, HaloMember* out) {
  struct Pt {
    double sigma, g;
    Vec3d p;
    double period;
  };
  Pt lo{0.0, parameter_of(param, a.member) - value, a.p, a.member.orbit.period};
  Pt hi{a.tan.dot(b.p - a.p), parameter_of(param, b.member) - value, b.p, b.member.orbit.period};
  Vec3d p_best = a.p;
  HalfPeriod hp_best;
  int it_best = 0;
  double sigma_best = 0.0;
  bool have = false;
  int side = 0;
  for (int it = 0; it < 80; ++it) {
    double sigma = (lo.sigma * hi.g - hi.sigma * lo.g) / (hi.g - lo.g);
    const double smin = std::min(lo.sigma, hi.sigma), smax = std::max(lo.sigma, hi.sigma);
    if (!(sigma > smin && sigma < smax)) sigma = 0.5 * (lo.sigma + hi.sigma);
    Vec3d q;
    HalfPeriod hq;
    int iters = 0;
    bool ok = false;
    for (int attempt = 0; attempt < 2 && !ok; ++attempt) {  // then retry at the midpoint
      if (attempt == 1) sigma = 0.5 * (lo.sigma + hi.sigma);
      const double w = (sigma - lo.sigma) / (hi.sigma - lo.sigma);
      q = lo.p + w * (hi.p - lo.p);
      ok = arclength_correct(&q, a.p, a.tan, sigma, lo.period + w * (hi.period - lo.period), mu,
                             opt, &hq, &iters);
    }
    if (!ok) return false;
    const HaloMember mq = describe(from_params(q), hq, iters, mu);
    const double gq = parameter_of(param, mq) - value;
    p_best = q;
    hp_best = std::move(hq);
    it_best = iters;
    sigma_best = sigma;
    have = true;
    if (std::abs(gq) < opt.tol || smax - smin < 1e-14) break;
    const Pt np{sigma, gq, q, mq.orbit.period};
    illinois_update(lo, hi, np, side);
  }
  if (!have) return false;
  if (param == HaloParameter::kJacobi || param == HaloParameter::kX0 ||
      param == HaloParameter::kZ0) {
    Vec3d q = p_best;
    HalfPeriod hq;
    int iters = 0;
    bool ok = false;
    try {
      ok = newton3(
          &q, 2.0 * hp_best.t, mu, opt,
          [&](const Vec3d& x, double* v, Vec3d* gr) {
            if (param == HaloParameter::kJacobi) {
              *v = jacobi(from_params(x), mu) - value;
              *gr = jacobi_gradient(x, mu);
            } else {
              const int i = param == HaloParameter::kX0 ? 0 : 1;
              *v = x(i) - value;
              *gr = Vec3d::Unit(i);
            }
          },
          &hq, &iters);
    } catch (const CorrectionError&) {
      ok = false;
    }
    if (ok && (q - p_best).norm() < 1e-6) {
      p_best = q;
      hp_best = std::move(hq);
      it_best = iters;
    }
  }
  *out = describe(from_params(p_best), hp_best, it_best, mu);
  out->arclength = a.member.arclength + sigma_best;
  return true;
}

// All (or the first) northern members with parameter == value.
std::vector<HaloMember> solve_on_family(int which, HaloParameter param, double value, double mu,
                                        const HaloFamilyOptions& fo, const CorrectionOptions& opt,
                                        bool first_only) {
  std::vector<HaloMember> found;
  trace_family(which, mu, fo, [&](const FamilyNode* prev, const FamilyNode& cur) {
    const double gc = parameter_of(param, cur.member) - value;
    if (prev == nullptr) {
      if (gc == 0.0) found.push_back(cur.member);
      return !(first_only && !found.empty());
    }
    const double gp = parameter_of(param, prev->member) - value;
    if (gc == 0.0 || (gp != 0.0 && (gp > 0.0) != (gc > 0.0))) {
      HaloMember m;
      if (refine_between(*prev, cur, param, value, mu, opt, &m)) found.push_back(m);
    }
    return !(first_only && !found.empty());
  });
  return found;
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

// Long on purpose: Richardson's third-order coefficients, written out as in the paper.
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
  // Start crossing of the HaloFamily convention: phase tau1 = 0 (x < x_L) for L1, tau1 = pi
  // (x > x_L) for L2, where |z| is largest (the d21 term has the sign of -c3). Northern (z > 0
  // there) is class I (delta_m = 2 - m = 1) for L1 and class II (delta_m = -1) for L2.
  const double c1 = which == 1 ? 1.0 : -1.0;  // cos(tau1), cos(3 tau1); cos(2 tau1) = 1
  const double north = family == HaloFamily::kNorthern ? 1.0 : -1.0;
  const double dm = north * c1;
  const double x = a21 * ax2 + a22 * az * az - ax * c1 + (a23 * ax2 - a24 * az * az) +
                   (a31 * ax2 * ax - a32 * ax * az * az) * c1;
  const double z = dm * az * c1 + dm * d21 * ax * az * (1.0 - 3.0) +
                   dm * (d32 * az * ax2 - d31 * az * az * az) * c1;
  const double vy = lam * omega *
                    (k * ax * c1 + 2.0 * (b21 * ax2 - b22 * az * az) +
                     3.0 * (b31 * ax2 * ax - b32 * ax * az * az) * c1);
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
  for (double az = az_target; az > 0.009; az *= 0.8) {
    try {
      const PeriodicOrbit g = halo_richardson_guess(which, az, HaloFamily::kNorthern, mu);
      const PeriodicOrbit h = correct_halo(g.x0, g.period, mu, HaloFix::kZ0, cont);
      if (std::abs(h.jacobi - g.jacobi) > 5e-3 || h.x0(2) <= 0.0) continue;
      if (std::abs(h.jacobi - c_target) < 5e-3 &&
          solve_at_target(to_params(h.x0), h.period, &result)) {
        return result;
      }
      break;
    } catch (const CorrectionError&) {
    }
  }
  // 2) Otherwise continue the family from its bifurcation until C brackets c_target, then
  //    refine the bracket along the family (looser tolerances while continuing, opt after).
  const std::vector<HaloMember> found =
      solve_on_family(which, HaloParameter::kJacobi, c_target, mu, HaloFamilyOptions{}, opt, true);
  if (found.empty()) {
    throw CorrectionError("halo_with_jacobi: target Jacobi constant not reached on the family");
  }
  return finish(found.front().orbit);
}

std::vector<HaloMember> halo_family(int which, HaloFamily family, const HaloFamilyOptions& opt,
                                    double mu) {
  std::vector<HaloMember> out;
  trace_family(which, mu, opt, [&](const FamilyNode*, const FamilyNode& cur) {
    out.push_back(mirrored(cur.member, family));
    return true;
  });
  return out;
}

std::vector<HaloMember> halos_with(int which, HaloFamily family, HaloParameter param, double value,
                                   double mu, const HaloFamilyOptions& fopt,
                                   const CorrectionOptions& opt) {
  // The northern family is continued; a southern z0 is matched on its mirror image.
  const double v =
      (param == HaloParameter::kZ0 && family == HaloFamily::kSouthern) ? -value : value;
  std::vector<HaloMember> found = solve_on_family(which, param, v, mu, fopt, opt, false);
  for (auto& m : found) m = mirrored(std::move(m), family);
  return found;
}

namespace {
HaloMember first_with(int which, HaloFamily family, HaloParameter param, double value, double mu,
                      const CorrectionOptions& opt, const char* what) {
  std::vector<HaloMember> found =
      solve_on_family(which, param, value, mu, HaloFamilyOptions{}, opt, true);
  if (found.empty()) throw CorrectionError(std::string(what) + ": value not reached on the family");
  return mirrored(std::move(found.front()), family);
}
}  // namespace

HaloMember halo_with_amplitude(int which, HaloFamily family, double az, double mu,
                               const CorrectionOptions& opt) {
  return first_with(which, family, HaloParameter::kAz, az, mu, opt, "halo_with_amplitude");
}

HaloMember halo_with_perilune(int which, HaloFamily family, double rp, double mu,
                              const CorrectionOptions& opt) {
  return first_with(which, family, HaloParameter::kPerilune, rp, mu, opt, "halo_with_perilune");
}

HaloMember describe_halo(const PeriodicOrbit& orbit, double mu, const Rk45Options& integ) {
  Vec6 x0 = orbit.x0;
  x0(1) = x0(3) = x0(5) = 0.0;
  const HalfPeriod hp = half_period(x0, orbit.period, mu, integ, true);
  HaloMember m = describe(x0, hp, orbit.iterations, mu);
  m.orbit = orbit;
  return m;
}

}  // namespace cr3bp

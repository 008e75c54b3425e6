// cr3bp: circular restricted three-body problem toolkit (Earth-Moon focus).
//
// Conventions used throughout this header (state them once, rely on them everywhere):
//
//  * Nondimensional units: length unit LU = distance between the primaries, time unit TU such
//    that the angular rate of the primaries is 1 (period 2*pi TU), mass parameter
//    mu = m2 / (m1 + m2). For the Earth-Moon system the numbers are those of the JPL Solar
//    System Dynamics "Three-Body Periodic Orbits" catalogue (https://ssd.jpl.nasa.gov/tools/
//    periodic_orbits.html): mu = 1.215058560962404e-2, LU = 389703.2648292776 km,
//    TU = 382981.2891290545 s; see section 1.
//  * Rotating barycentric frame: x axis from the Earth (larger primary, at (-mu, 0, 0)) to the
//    Moon (at (1 - mu, 0, 0)), z along the orbital angular momentum, y completes the triad.
//    The frame rotates with angular velocity omega = (0, 0, 1) with respect to inertial space.
//  * State vectors are [x, y, z, vx, vy, vz] (6-state), [r, v, m] (7-state, low thrust) and
//    [x; vec(Phi)] (42-state, STM Phi stored column-major after the 6-state).
//  * Effective potential U = (x^2 + y^2) / 2 + (1 - mu) / r1 + mu / r2 and Jacobi constant
//    C = 2 U - (vx^2 + vy^2 + vz^2) (so C is larger for slower/lower-energy motion, the
//    "standard" convention of Szebehely; with it C(L1) > C(L2) > C(L3) > C(L4) = C(L5), and
//    C(L4) = 3 - mu (1 - mu)).
//  * Equations of motion: x'' - 2 y' = dU/dx, y'' + 2 x' = dU/dy, z'' = dU/dz.
//
// All functions are thread-safe (no global state). Template functions are header-only and are
// written as straight-line code over the scalar type (double, ceres::Jet, ...).
#pragma once

#include <Eigen/Core>

#include <algorithm>
#include <array>
#include <cmath>
#include <complex>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

namespace cr3bp {

using Vec3 = Eigen::Matrix<double, 3, 1>;
using Vec6 = Eigen::Matrix<double, 6, 1>;
using Vec7 = Eigen::Matrix<double, 7, 1>;
using Vec42 = Eigen::Matrix<double, 42, 1>;
using Mat6 = Eigen::Matrix<double, 6, 6>;

// ------------------------------------------------------------------------------------------
// 1. Constants and unit conversions
// ------------------------------------------------------------------------------------------

// Where the numbers come from (one source per constant):
//  * kG0: standard acceleration of gravity, 9.80665 m/s^2 exactly (3rd CGPM, 1901; BIPM SI
//    Brochure). Only used to turn a specific impulse into an exhaust velocity.
//  * kEarthGM: WGS 84 geocentric gravitational constant including the atmosphere,
//    GM = 3986004.418e8 m^3/s^2 (NIMA TR8350.2, 3rd ed., Amendment 1, 2000, Table 3.1; the same
//    value as the IERS Conventions 2010). It is used only by the two-body (Kepler) helpers of
//    section 7, never inside the CR3BP, whose time unit fixes G (m1 + m2) = LU^3 / TU^2.
//  * Earth-Moon mu, LU, TU: the JPL Solar System Dynamics "Three-Body Periodic Orbits"
//    catalogue / API v1.0 (https://ssd-api.jpl.nasa.gov/doc/periodic_orbits.html, "system"
//    block of every Earth-Moon answer): mass_ratio = 1.215058560962404e-02,
//    lunit = 389703.2648292776 km, tunit = 382981.2891290545 s, radius_secondary = 1737.1 km.
//    This set is self-consistent: lunit^3 / tunit^2 = 403503.2335 km^3/s^2, the JPL DE430
//    G (M_Earth + M_Moon) = 398600.435436 + 4902.800066 to 5e-9 relative. kEarthMoonLU and
//    kEarthMoonTU are these values exactly (until 2026-12 kEarthMoonLU was lunit rounded to
//    389703.0 km, -6.8e-7 relative), so System::EarthMoon() is the catalogue set.
//    Nondimensional results (orbits, periods in TU, Jacobi constants, stability indices) depend on
//    mu only.

// Standard gravity [m/s^2] (used to turn a specific impulse [s] into an exhaust velocity).
inline constexpr double kG0 = 9.80665;
// Earth gravitational parameter [km^3/s^2] (WGS 84, see above).
inline constexpr double kEarthGM = 398600.4418;
// Earth-Moon mass ratio from the JPL three-body periodic-orbit catalogue.
inline constexpr double kEarthMoonMu = 1.215058560962404e-2;
// Earth-Moon length unit [km] and time unit [s]: the catalogue's lunit and tunit (see above).
inline constexpr double kEarthMoonLU = 389703.2648292776;
inline constexpr double kEarthMoonTU = 382981.2891290545;
// The JPL catalogue's Earth-Moon lunit [km], tunit [s] and Moon radius [km] at full precision.
inline constexpr double kJplEarthMoonLU = 389703.2648292776;
inline constexpr double kJplEarthMoonTU = 382981.2891290545;
inline constexpr double kJplMoonRadiusKm = 1737.1;
inline constexpr double kSecondsPerDay = 86400.0;

// A consistent set of CR3BP units: mass parameter and the dimensional length and time units.
// Every conversion goes through lu_km and tu_s, so the set is self-consistent by construction.
//
// Example:
//   const cr3bp::System em = cr3bp::System::EarthMoon();
//   double a_nd  = em.thrust_to_accel(0.5, 1000.0);  // 0.5 N on a 1000 kg spacecraft
//   double c_nd  = em.isp_to_exhaust_velocity(3000.0);  // Isp = 3000 s
//   double t_nd  = em.days_to_time(10.0);              // 10 days in TU (~2.256)
struct System {
  double mu = kEarthMoonMu;     // m2 / (m1 + m2) [-]
  double lu_km = kEarthMoonLU;  // length unit [km]
  double tu_s = kEarthMoonTU;   // time unit [s]

  // The Earth-Moon set of the JPL catalogue (mu, LU = 389703.2648292776 km,
  // TU = 382981.2891290545 s), see section 1.
  static constexpr System EarthMoon() { return System{}; }

  // Velocity unit [km/s] (~1.01755) and acceleration unit [km/s^2] (~2.6569e-6).
  constexpr double vu_kms() const { return lu_km / tu_s; }
  constexpr double au_kms2() const { return lu_km / (tu_s * tu_s); }

  // Length: km <-> LU.
  constexpr double length_to_nd(double km) const { return km / lu_km; }
  constexpr double length_to_km(double nd) const { return nd * lu_km; }
  // Time: s <-> TU and days <-> TU.
  constexpr double time_to_nd(double s) const { return s / tu_s; }
  constexpr double time_to_s(double nd) const { return nd * tu_s; }
  constexpr double days_to_time(double days) const { return days * kSecondsPerDay / tu_s; }
  constexpr double time_to_days(double nd) const { return nd * tu_s / kSecondsPerDay; }
  // Velocity: km/s <-> LU/TU.
  constexpr double velocity_to_nd(double kms) const { return kms / vu_kms(); }
  constexpr double velocity_to_kms(double nd) const { return nd * vu_kms(); }
  // Acceleration: km/s^2 <-> LU/TU^2.
  constexpr double accel_to_nd(double kms2) const { return kms2 / au_kms2(); }
  constexpr double accel_to_kms2(double nd) const { return nd * au_kms2(); }
  // Thrust [N] on a spacecraft of mass [kg] -> nondimensional acceleration T / m in LU/TU^2.
  // With the mass normalised by the initial mass m0, this is the T_max of LowThrustParams.
  constexpr double thrust_to_accel(double thrust_n, double mass_kg) const {
    return thrust_n / mass_kg * 1e-3 / au_kms2();
  }
  // Specific impulse [s] -> nondimensional exhaust velocity c = Isp g0 in LU/TU.
  constexpr double isp_to_exhaust_velocity(double isp_s) const {
    return isp_s * kG0 * 1e-3 / vu_kms();
  }
  // Mass flow rate at full thrust, nondimensional: |dm/dt| in (m0 per TU) for thrust [N],
  // Isp [s] and reference mass m0 [kg]:  T * TU / (Isp g0 m0).  Equal to
  // thrust_to_accel(T, m0) / isp_to_exhaust_velocity(Isp) (checked in the tests).
  constexpr double mass_flow_to_nd(double thrust_n, double isp_s, double m0_kg) const {
    return thrust_n / (isp_s * kG0) * tu_s / m0_kg;
  }
};

// ------------------------------------------------------------------------------------------
// 2. Lagrange points and the Jacobi constant
// ------------------------------------------------------------------------------------------

// Position of Lagrange point L<which> (which = 1..5) in the rotating barycentric frame [LU].
// L1 lies between the primaries, L2 beyond the Moon, L3 beyond the Earth; the collinear points
// are found by Newton iteration on Szebehely's quintic in the distance gamma to the nearer
// primary (converged to |d gamma| <= 4 eps); L4 (y > 0) / L5 (y < 0) = (1/2 - mu, +-sqrt(3)/2).
// Throws std::invalid_argument for which outside 1..5 or mu outside (0, 1/2].
//
// Example:
//   Vec3 l1 = cr3bp::lagrange_point(1, cr3bp::kEarthMoonMu);  // (0.836915..., 0, 0)
Vec3 lagrange_point(int which, double mu);

// Distance gamma [LU] from L<which> (1, 2 or 3) to its nearest primary (Moon for L1/L2, Earth
// for L3). This is the length scale of Richardson's expansion.
double lagrange_gamma(int which, double mu);

// Effective potential U(r) = (x^2+y^2)/2 + (1-mu)/r1 + mu/r2 [LU^2/TU^2].
double effective_potential(const Vec3& r, double mu);

// Jacobi constant C = 2 U - |v|^2 of a 6-state [LU^2/TU^2].
//
// Example:
//   double c = cr3bp::jacobi(state, mu);
double jacobi(const Vec6& state, double mu);

// Jacobi constant of Lagrange point L<which> (zero velocity): 2 U(L).
double jacobi_of_lagrange_point(int which, double mu);

// Gradient of U and its Hessian (the lower-left block of the variational matrix).
Vec3 potential_gradient(const Vec3& r, double mu);
Eigen::Matrix3d potential_hessian(const Vec3& r, double mu);

// ------------------------------------------------------------------------------------------
// 3. Equations of motion
// ------------------------------------------------------------------------------------------

// Ballistic CR3BP right-hand side d/dt [r, v] for any scalar type T (double, ceres::Jet, ...).
// Straight-line code, no branches on values. Units: LU, LU/TU.
//
// Example:
//   Vec6 xdot = cr3bp::ballistic_rhs(Vec6(x), mu);
//   using J = ceres::Jet<double, 6>;  Eigen::Matrix<J, 6, 1> xj = ...;
//   auto xjdot = cr3bp::ballistic_rhs(xj, mu);
template <typename T>
Eigen::Matrix<T, 6, 1> ballistic_rhs(const Eigen::Matrix<T, 6, 1>& s, double mu) {
  using std::sqrt;
  const T dx1 = s(0) + mu;
  const T dx2 = s(0) - (1.0 - mu);
  const T yz2 = s(1) * s(1) + s(2) * s(2);
  const T r1sq = dx1 * dx1 + yz2;
  const T r2sq = dx2 * dx2 + yz2;
  const T r1 = sqrt(r1sq);
  const T r2 = sqrt(r2sq);
  const T k1 = (1.0 - mu) / (r1sq * r1);
  const T k2 = mu / (r2sq * r2);
  Eigen::Matrix<T, 6, 1> d;
  d(0) = s(3);
  d(1) = s(4);
  d(2) = s(5);
  d(3) = 2.0 * s(4) + s(0) - k1 * dx1 - k2 * dx2;
  d(4) = -2.0 * s(3) + s(1) - (k1 + k2) * s(1);
  d(5) = -(k1 + k2) * s(2);
  return d;
}

// Ballistic right-hand side plus the variational equations Phi' = A(x) Phi for the 42-state
// [x; vec(Phi)] (Phi column-major). Start with Phi(t0) = I to get the state transition matrix.
//
// Example:
//   Vec42 s0 = cr3bp::with_identity_stm(x0);
//   Vec42 ds = cr3bp::variational_rhs(s0, mu);
Vec42 variational_rhs(const Vec42& s, double mu);

// Variational (Jacobian) matrix A = d f / d x of the ballistic RHS at a 6-state.
Mat6 ballistic_jacobian(const Vec6& s, double mu);

// [x; vec(I)]: the 42-state that starts an STM propagation.
Vec42 with_identity_stm(const Vec6& x);
// Split a 42-state into the state and the STM.
inline Vec6 state_of(const Vec42& s) {
  return s.head<6>();
}
inline Mat6 stm_of(const Vec42& s) {
  return Eigen::Map<const Mat6>(s.data() + 6);
}

// Parameters of the low-thrust model (all nondimensional).
//   t_max : maximum thrust acceleration per unit (normalised) mass [LU/TU^2], i.e.
//           System::thrust_to_accel(T_N, m0_kg) with the mass normalised by m0.
//   c     : exhaust velocity [LU/TU], System::isp_to_exhaust_velocity(Isp).
//   eps   : smoothing of |u|, see low_thrust_rhs. eps = 0 gives the exact |u| (whose
//           derivative is singular at u = 0).
struct LowThrustParams {
  double mu = kEarthMoonMu;
  double t_max = 0.0;
  double c = 1.0;
  double eps = 0.0;
};

// Low-thrust CR3BP right-hand side for the 7-state [r, v, m] (m normalised by m0) and the
// control u = throttle * direction (|u| <= 1 expected, not enforced), for any scalar type:
//   r' = v,   v' = ballistic + t_max * u / m,   m' = -t_max * |u|_eps / c,
// with |u|_eps = sqrt(u.u + eps^2) (smooth everywhere for eps > 0; overestimates the mass flow
// by at most eps * t_max / c, reached when coasting). Straight-line code: instantiate with
// double, ceres::Jet, or any type providing +, -, *, / and an ADL-visible sqrt.
//
// Example:
//   cr3bp::LowThrustParams p{mu, em.thrust_to_accel(0.5, 1000.0),
//                            em.isp_to_exhaust_velocity(3000.0), 1e-6};
//   Vec7 d = cr3bp::low_thrust_rhs(Vec7(x), Vec3(u), p);
template <typename T>
Eigen::Matrix<T, 7, 1> low_thrust_rhs(const Eigen::Matrix<T, 7, 1>& s,
                                      const Eigen::Matrix<T, 3, 1>& u, const LowThrustParams& p) {
  using std::sqrt;
  const Eigen::Matrix<T, 6, 1> rv = s.template head<6>();
  const Eigen::Matrix<T, 6, 1> b = ballistic_rhs<T>(rv, p.mu);
  const T inv_m = 1.0 / s(6);
  const T unorm = sqrt(u(0) * u(0) + u(1) * u(1) + u(2) * u(2) + p.eps * p.eps);
  Eigen::Matrix<T, 7, 1> d;
  d.template head<3>() = b.template head<3>();
  d(3) = b(3) + p.t_max * u(0) * inv_m;
  d(4) = b(4) + p.t_max * u(1) * inv_m;
  d(5) = b(5) + p.t_max * u(2) * inv_m;
  d(6) = -p.t_max * unorm / p.c;
  return d;
}

// ------------------------------------------------------------------------------------------
// 4. Propagation
// ------------------------------------------------------------------------------------------

// Options of the adaptive Dormand-Prince 5(4) propagator.
//   rtol, atol : per-component tolerances, error norm = RMS of e_i / (atol + rtol max|x_i|).
//   h_initial  : first step magnitude (0 = automatic, Hairer's starting-step heuristic).
//   h_max      : maximum step magnitude (0 = unlimited).
//   max_steps  : accepted+rejected step budget; exceeding it sets success = false.
//   dense      : store every accepted state in Rk45Result::states (times are always stored).
struct Rk45Options {
  double rtol = 1e-10;
  double atol = 1e-12;
  double h_initial = 0.0;
  double h_max = 0.0;
  int max_steps = 200000;
  bool dense = false;
};

// The accepted step sequence of an adaptive propagation: t[0] = t0, ..., t.back() = tf.
// Replaying it with replay_rk45 repeats the same arithmetic with another scalar type.
struct StepSequence {
  std::vector<double> t;
  std::size_t size() const { return t.empty() ? 0 : t.size() - 1; }  // number of steps
};

template <int N>
struct Rk45Result {
  Eigen::Matrix<double, N, 1> x;  // state at t (= tf on success)
  double t = 0.0;                 // final time reached
  bool success = false;
  std::string message;                              // reason for failure, empty on success
  StepSequence steps;                               // accepted step times (always recorded)
  std::vector<Eigen::Matrix<double, N, 1>> states;  // states at steps.t (only if dense)
  int accepted = 0, rejected = 0, rhs_evals = 0;
};

namespace detail {
// Dormand-Prince 5(4) coefficients (Dormand & Prince 1980; Hairer, Norsett & Wanner,
// "Solving ODEs I", Table 5.2).
inline constexpr double kC2 = 1.0 / 5, kC3 = 3.0 / 10, kC4 = 4.0 / 5, kC5 = 8.0 / 9;
inline constexpr double kA21 = 1.0 / 5;
inline constexpr double kA31 = 3.0 / 40, kA32 = 9.0 / 40;
inline constexpr double kA41 = 44.0 / 45, kA42 = -56.0 / 15, kA43 = 32.0 / 9;
inline constexpr double kA51 = 19372.0 / 6561, kA52 = -25360.0 / 2187, kA53 = 64448.0 / 6561,
                        kA54 = -212.0 / 729;
inline constexpr double kA61 = 9017.0 / 3168, kA62 = -355.0 / 33, kA63 = 46732.0 / 5247,
                        kA64 = 49.0 / 176, kA65 = -5103.0 / 18656;
inline constexpr double kB1 = 35.0 / 384, kB3 = 500.0 / 1113, kB4 = 125.0 / 192,
                        kB5 = -2187.0 / 6784, kB6 = 11.0 / 84;
// Error coefficients b5 - b4 (b4 = 5179/57600, 0, 7571/16695, 393/640, -92097/339200,
// 187/2100, 1/40).
inline constexpr double kE1 = 71.0 / 57600, kE3 = -71.0 / 16695, kE4 = 71.0 / 1920,
                        kE5 = -17253.0 / 339200, kE6 = 22.0 / 525, kE7 = -1.0 / 40;

// One Dormand-Prince step from (t, x) to t_next with k1 = f(t, x). Returns the 5th-order
// solution; *k7 = f(t_next, x5) (FSAL); *err = h * sum(e_i k_i) if err != nullptr.
// Shared by the adaptive propagator and replay_rk45, so both do the same arithmetic.
template <typename V, typename F>
V dp45_step(F& f, double t, double t_next, const V& x, const V& k1, V* k7, V* err) {
  const double h = t_next - t;
  const V k2 = f(t + kC2 * h, V(x + h * (kA21 * k1)));
  const V k3 = f(t + kC3 * h, V(x + h * (kA31 * k1 + kA32 * k2)));
  const V k4 = f(t + kC4 * h, V(x + h * (kA41 * k1 + kA42 * k2 + kA43 * k3)));
  const V k5 = f(t + kC5 * h, V(x + h * (kA51 * k1 + kA52 * k2 + kA53 * k3 + kA54 * k4)));
  const V k6 = f(t_next, V(x + h * (kA61 * k1 + kA62 * k2 + kA63 * k3 + kA64 * k4 + kA65 * k5)));
  V x5 = x + h * (kB1 * k1 + kB3 * k3 + kB4 * k4 + kB5 * k5 + kB6 * k6);
  *k7 = f(t_next, x5);
  if (err != nullptr) {
    *err = h * (kE1 * k1 + kE3 * k3 + kE4 * k4 + kE5 * k5 + kE6 * k6 + kE7 * (*k7));
  }
  return x5;
}

// The PI step-size control of propagate_rk45 (Hairer's DOPRI5: beta = 0.04, safety 0.9, factors
// in [0.2, 10], no growth right after a rejection). err is the scaled error norm of the step
// just tried; both return the factor for the next step size. Shared with the cr3bp task's array
// integrator, so both take the same steps.
struct PiStepControl {
  static constexpr double kBeta = 0.04, kAlpha = 0.2 - kBeta * 0.75, kSafety = 0.9;
  double err_old = 1e-4;
  bool last_rejected = false;
  double accept(double err) {
    double fac = kSafety * std::pow(err, -kAlpha) * std::pow(err_old, kBeta);
    if (!std::isfinite(fac)) fac = 10.0;
    fac = std::clamp(fac, 0.2, 10.0);
    if (last_rejected) fac = std::min(fac, 1.0);
    err_old = std::max(err, 1e-4);
    last_rejected = false;
    return fac;
  }
  double reject(double err) {
    last_rejected = true;
    return std::max(0.2, kSafety * std::pow(err, -kAlpha));
  }
};
}  // namespace detail

// Adaptive Dormand-Prince 5(4) propagation (local extrapolation, FSAL, PI step-size control
// with beta = 0.04, safety 0.9, factors in [0.2, 10], as in Hairer's DOPRI5) of x' = f(t, x)
// from (t0, x0) to tf; tf < t0 integrates backward. Event-free. f is any callable
// f(double t, const Eigen::Matrix<double, N, 1>& x) -> Eigen::Matrix<double, N, 1>.
// The accepted step times are always returned in result.steps (for replay_rk45).
//
// Example:
//   auto f = [mu](double, const Vec6& x) { return cr3bp::ballistic_rhs(x, mu); };
//   cr3bp::Rk45Options opt;  opt.rtol = opt.atol = 1e-12;  opt.dense = true;
//   auto res = cr3bp::propagate_rk45(f, x0, 0.0, 3.0, opt);  // res.x, res.steps, res.states
// One piece on purpose, as the method is written (Hairer's DOPRI5): the stages, the error
// norm, the step control and the dense output share the step's state.
template <int N, typename F>
Rk45Result<N> propagate_rk45(F&& f, const Eigen::Matrix<double, N, 1>& x0, double t0, double tf,
                             const Rk45Options& opt = {}) {
  using V = Eigen::Matrix<double, N, 1>;
  using std::abs;
  Rk45Result<N> res;
  res.x = x0;
  res.t = t0;
  res.steps.t.push_back(t0);
  if (opt.dense) res.states.push_back(x0);
  if (!(opt.rtol >= 0.0 && opt.atol >= 0.0 && opt.rtol + opt.atol > 0.0)) {
    res.message = "invalid tolerances";
    return res;
  }
  if (tf == t0) {
    res.success = true;
    return res;
  }
  const double dir = tf > t0 ? 1.0 : -1.0;
  const double span = abs(tf - t0);
  const Eigen::Index n = x0.size();
  auto scaled_norm = [&](const V& e, const V& xa, const V& xb) {
    double s = 0.0;
    for (Eigen::Index i = 0; i < n; ++i) {
      const double sc = opt.atol + opt.rtol * std::max(abs(xa(i)), abs(xb(i)));
      const double q = e(i) / sc;
      s += q * q;
    }
    return std::sqrt(s / static_cast<double>(n));
  };

  V x = x0;
  double t = t0;
  V k1 = f(t, x);
  res.rhs_evals = 1;

  double h = opt.h_initial;
  if (!(h > 0.0)) {  // Hairer, Norsett & Wanner, Sec. II.4 starting step size
    const double d0 = scaled_norm(x, x, x);
    const double d1 = scaled_norm(k1, x, x);
    double h0 = (d0 < 1e-5 || d1 < 1e-5) ? 1e-6 : 0.01 * d0 / d1;
    h0 = std::min(h0, span);
    const V x1 = x + dir * h0 * k1;
    const V f1 = f(t + dir * h0, x1);
    ++res.rhs_evals;
    const double d2 = scaled_norm(V(f1 - k1), x, x) / h0;
    const double dm = std::max(d1, d2);
    const double h1 = dm <= 1e-15 ? std::max(1e-6, h0 * 1e-3) : std::pow(0.01 / dm, 0.2);
    h = std::min(100.0 * h0, h1);
  }
  if (opt.h_max > 0.0) h = std::min(h, opt.h_max);

  detail::PiStepControl control;
  V k7, e;
  while (true) {
    if (res.accepted + res.rejected >= opt.max_steps) {
      res.message = "maximum number of steps reached";
      break;
    }
    const double remaining = abs(tf - t);
    double t_next;
    if (h >= remaining) {
      t_next = tf;
    } else {
      t_next = t + dir * h;
    }
    if (t_next == t) {
      res.message = "step size underflow";
      break;
    }
    const V x5 = detail::dp45_step<V>(f, t, t_next, x, k1, &k7, &e);
    res.rhs_evals += 6;
    const double h_used = abs(t_next - t);
    double err = scaled_norm(e, x, x5);
    if (!std::isfinite(err)) err = 1e10;
    if (err <= 1.0) {
      const double fac = control.accept(err);
      t = t_next;
      x = x5;
      k1 = k7;
      ++res.accepted;
      res.steps.t.push_back(t);
      if (opt.dense) res.states.push_back(x);
      if (t == tf) {
        res.success = true;
        break;
      }
      h = h_used * fac;
    } else {
      ++res.rejected;
      h = h_used * control.reject(err);
    }
    if (opt.h_max > 0.0) h = std::min(h, opt.h_max);
  }
  res.x = x;
  res.t = t;
  return res;
}

// Replays a recorded step sequence (from propagate_rk45) with the same Dormand-Prince
// arithmetic for any scalar type T: with T = double it reproduces the adaptive result bit for
// bit (same f, same steps); with T = ceres::Jet it gives the exact derivatives of the discrete
// propagation map along that fixed step sequence. rhs(double t, const Eigen::Matrix<T, N, 1>&)
// must return Eigen::Matrix<T, N, 1>. Time stays double (for a free final time, scale time
// inside rhs: x' = tf * f(tau * tf, x) on tau in [0, 1]).
//
// Example:
//   auto rec = cr3bp::propagate_rk45(f_double, x0, 0.0, tf, opt);
//   using J = ceres::Jet<double, 6>;
//   Eigen::Matrix<J, 6, 1> xj0;  for (int i = 0; i < 6; ++i) xj0(i) = J(x0(i), i);
//   auto xjf = cr3bp::replay_rk45<J>(
//       [mu](double, const Eigen::Matrix<J, 6, 1>& x) { return cr3bp::ballistic_rhs(x, mu); },
//       xj0, rec.steps);                       // xjf(i).v = row i of the STM
template <typename T, int N, typename F>
Eigen::Matrix<T, N, 1> replay_rk45(F&& rhs, const Eigen::Matrix<T, N, 1>& x0,
                                   const StepSequence& steps,
                                   std::vector<Eigen::Matrix<T, N, 1>>* states = nullptr) {
  using V = Eigen::Matrix<T, N, 1>;
  V x = x0;
  if (states != nullptr) states->assign(1, x0);
  if (steps.t.size() < 2) return x;
  V k1 = rhs(steps.t[0], x);
  V k7;
  for (std::size_t i = 0; i + 1 < steps.t.size(); ++i) {
    x = detail::dp45_step<V>(rhs, steps.t[i], steps.t[i + 1], x, k1, &k7, static_cast<V*>(nullptr));
    k1 = k7;
    if (states != nullptr) states->push_back(x);
  }
  return x;
}

// Fixed-step classical RK4 from t0 to tf in n_steps equal steps (tf < t0 allowed), for any
// scalar type T and dimension N. Optionally stores the n_steps + 1 states.
//
// Example:
//   Vec6 xf = cr3bp::propagate_rk4([mu](double, const Vec6& x) {
//     return cr3bp::ballistic_rhs(x, mu); }, x0, 0.0, 1.0, 1000);
template <typename T, int N, typename F>
Eigen::Matrix<T, N, 1> propagate_rk4(F&& f, const Eigen::Matrix<T, N, 1>& x0, double t0, double tf,
                                     int n_steps,
                                     std::vector<Eigen::Matrix<T, N, 1>>* states = nullptr) {
  using V = Eigen::Matrix<T, N, 1>;
  if (n_steps < 1) throw std::invalid_argument("propagate_rk4: n_steps must be >= 1");
  const double h = (tf - t0) / n_steps;
  V x = x0;
  if (states != nullptr) states->assign(1, x0);
  for (int i = 0; i < n_steps; ++i) {
    const double t = t0 + i * h;
    const V k1 = f(t, x);
    const V k2 = f(t + 0.5 * h, V(x + (0.5 * h) * k1));
    const V k3 = f(t + 0.5 * h, V(x + (0.5 * h) * k2));
    const V k4 = f(t + h, V(x + h * k3));
    x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
    if (states != nullptr) states->push_back(x);
  }
  return x;
}

// Ballistic propagation of a 6-state from t0 to tf (forward or backward).
//
// Example:
//   auto r = cr3bp::propagate(x0, 0.0, period, mu);   // r.x: final state
Rk45Result<6> propagate(const Vec6& x0, double t0, double tf, double mu,
                        const Rk45Options& opt = {});

// Ballistic propagation with the 6x6 state transition matrix Phi(tf, t0) (the 42-state is
// integrated; the STM entries take part in the error control).
struct StmResult {
  Vec6 x;              // final state
  Mat6 stm;            // Phi(tf, t0)
  Rk45Result<42> raw;  // full 42-state result (steps, dense states if requested)
};
StmResult propagate_with_stm(const Vec6& x0, double t0, double tf, double mu,
                             const Rk45Options& opt = {});

// Low-thrust propagation of a 7-state with a control u(t) constant in the rotating frame.
Rk45Result<7> propagate_low_thrust(const Vec7& x0, const Vec3& u, double t0, double tf,
                                   const LowThrustParams& p, const Rk45Options& opt = {});

// ------------------------------------------------------------------------------------------
// 5. Periodic orbits (differential correction, continuation)
// ------------------------------------------------------------------------------------------

// A periodic orbit symmetric about the xz plane, started on y = 0 with vx = vz = 0.
struct PeriodicOrbit {
  Vec6 x0 = Vec6::Zero();  // initial state [LU, LU/TU]: (x0, 0, z0, 0, vy0, 0)
  double period = 0.0;     // [TU]
  double jacobi = 0.0;     // C(x0)
  int iterations = 0;      // differential-correction iterations of the last correction
  double residual = 0.0;   // max(|vx|, |vz|) at the half-period y = 0 crossing
};

// Options of the differential correctors: integration tolerances, convergence tolerance on
// the half-period residual max(|vx|, |vz|) [LU/TU], iteration budget.
struct CorrectionOptions {
  Rk45Options integ = [] {
    Rk45Options o;
    o.rtol = 1e-13;
    o.atol = 1e-13;
    return o;
  }();
  double tol = 1e-12;
  int max_iter = 30;
};

// Thrown when a corrector or continuation does not converge.
struct CorrectionError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Which initial coordinate is held fixed by correct_halo.
enum class HaloFix { kZ0, kX0 };
// Halo family, named as in the JPL three-body periodic-orbit catalogue and the NRHO literature
// (e.g. the Artemis/Gateway "L2 southern NRHO"): kNorthern orbits reach their largest
// out-of-plane excursion |z| at z > 0, kSouthern ones at z < 0; the two families are mirror
// images under z -> -z. Halo states in this library start on the x-z plane crossing farther
// from the Moon (y = 0, vx = vz = 0), continued from the planar Lyapunov orbit the family
// bifurcates from: for L1 the crossing at x0 < x_L1 (Earth side), for L2 the one at
// x0 > x_L2 near the bifurcation, which moves to the apolune (x0 < x_L2) of the NRHOs. |z| is
// largest there, so z0 > 0 for kNorthern and z0 < 0 for kSouthern. For L1, kNorthern is
// Richardson's class I; for L2 it is his class II.
enum class HaloFamily { kNorthern, kSouthern };

// Planar Lyapunov orbit through (x0, 0, 0, 0, vy0, 0): x0 fixed, vy0 corrected by single
// shooting to the half-period crossing (first sign change of y after departing y = 0, refined
// by Newton on the crossing time), targeting vx = 0 there. period_guess only sets the search
// window (0.6 * period_guess per chunk; <= 0 means 2 TU chunks).
//
// Example:
//   auto lyap = cr3bp::correct_lyapunov(0.8234, 0.1263, 2.69, mu);
PeriodicOrbit correct_lyapunov(double x0, double vy0_guess, double period_guess, double mu,
                               const CorrectionOptions& opt = {});

// Planar Lyapunov orbit about L1 or L2 (which = 1, 2) started at x0 = x_L - ax (ax > 0 [LU]:
// start on the Earth side of the Lagrange point, vy0 > 0), obtained from the linear solution
// and natural-parameter continuation in x0 (steps of at most 0.005 LU).
PeriodicOrbit lyapunov_orbit(int which, double ax, double mu, const CorrectionOptions& opt = {});

// Third-order Richardson (1980) analytic approximation of a halo orbit about L1 or L2 with
// out-of-plane amplitude az [LU] (Az in Richardson's paper is az / gamma). Returns the state at
// the start crossing of the HaloFamily convention (y = 0; phase tau1 = 0 for L1, tau1 = pi for
// L2) and the approximate period.
PeriodicOrbit halo_richardson_guess(int which, double az, HaloFamily family, double mu);

// Halo orbit by differential correction from a guess: y = 0 start, fix z0 (vary x0, vy0) or
// fix x0 (vary z0, vy0), target vx = vz = 0 at the half-period y = 0 crossing.
//
// Example:
//   auto g = cr3bp::halo_richardson_guess(2, cr3bp::System{}.length_to_nd(20000.0),
//                                         cr3bp::HaloFamily::kSouthern, mu);
//   auto halo = cr3bp::correct_halo(g.x0, g.period, mu);
PeriodicOrbit correct_halo(const Vec6& guess, double period_guess, double mu,
                           HaloFix fix = HaloFix::kZ0, const CorrectionOptions& opt = {});

// Halo of the given family about L1/L2 with Jacobi constant c_target (|C - c_target| below
// opt.tol = 1e-12, ~1e-15 in practice): the member closest to the bifurcation when the family
// takes that value more than once (Earth-Moon L2: C falls from 3.1521 at the bifurcation to a
// minimum of 3.0156 and rises again towards the Moon; L1 has a minimum 2.9978 and a maximum
// 3.0039 before it falls to 2.9782 at the lunar surface; halos_with returns all members). Method:
// find the Richardson amplitude whose approximate C equals c_target, correct that guess (z0 fixed;
// smaller amplitudes if it jumps off the family), then solve the square 3x3 Newton system (vx, vz,
// C - c_target) = 0 in (x0, z0, vy0) at the half period. If the target is not within 5e-3 of a
// corrected Richardson orbit, the family is continued from its bifurcation (halo_family with
// default options) until C brackets c_target, and the bracket is refined along the family (see
// halos_with). Throws CorrectionError if the target is not reached (C above the bifurcation, 3.1743
// for Earth-Moon L1 and 3.1521 for L2, or below the family's minimum before its perilune reaches
// the lunar surface: 2.9782 for L1, 3.0156 for L2).
//
// Example:
//   auto h = cr3bp::halo_with_jacobi(1, cr3bp::HaloFamily::kNorthern, 3.10, mu);
PeriodicOrbit halo_with_jacobi(int which, HaloFamily family, double c_target, double mu,
                               const CorrectionOptions& opt = {});

// A member of a halo family with the quantities catalogues list for it.
//   orbit           : x0 (start crossing, HaloFamily convention), period [TU], Jacobi C
//                     [LU^2/TU^2], corrector residual.
//   az              : largest out-of-plane excursion max |z| over the orbit [LU].
//   perilune        : smallest distance to the secondary (the Moon), min |r - (1 - mu, 0, 0)|
//                     [LU].
//   stability_index : (|lambda_max| + 1 / |lambda_max|) / 2 with lambda_max the monodromy
//                     eigenvalue of largest modulus outside the trivial pair at 1: the index
//                     of the JPL catalogue, >= 1, and 1 for a linearly stable orbit.
//   broucke         : the two Broucke-type indices nu_i = (lambda_i + 1 / lambda_i) / 2 of the
//                     non-trivial reciprocal eigenvalue pairs (real parts; |nu_i| <= 1: that
//                     pair is on the unit circle), sorted by decreasing |nu_i|.
//   complex_instability : the four non-trivial eigenvalues form a complex quadruplet off the
//                     unit circle (then broucke holds real parts of complex numbers).
//   arclength       : pseudo-arclength in (x0, z0, vy0) from the bifurcation (halo_family).
// All quantities are nondimensional (System converts them: e.g. length_to_km(perilune)).
struct HaloMember {
  PeriodicOrbit orbit;
  double az = 0.0;
  double perilune = 0.0;
  double stability_index = 0.0;
  std::array<double, 2> broucke = {0.0, 0.0};
  bool complex_instability = false;
  double arclength = 0.0;
};

// Options of halo_family (pseudo-arclength continuation, see there).
//   ds, ds_min, ds_max : first, smallest and largest step in (x0, z0, vy0) [LU, LU/TU]; the
//                        step grows (x1.5) after easy corrections and halves after failures.
//   max_turn_deg       : largest angle between consecutive tangents of an accepted step.
//   max_members        : at most this many members (the bifurcation orbit included).
//   min_perilune       : the family ends before the first member whose perilune is below this
//                        [LU]; default: the Moon's radius in the JPL catalogue units
//                        (1737.1 km / 389703.2648 km), i.e. the family ends at the lunar
//                        surface. Set it for other systems.
//   corr               : corrector options of the members (looser than CorrectionOptions{}:
//                        residual 1e-10 with rtol = atol = 1e-11); members used as brackets are
//                        refined with the caller's options.
struct HaloFamilyOptions {
  double ds = 1e-3;
  double ds_min = 1e-7;
  double ds_max = 2e-2;
  double max_turn_deg = 20.0;
  int max_members = 300;
  double min_perilune = kJplMoonRadiusKm / kJplEarthMoonLU;
  CorrectionOptions corr = [] {
    CorrectionOptions o;
    o.integ.rtol = 1e-11;
    o.integ.atol = 1e-11;
    o.tol = 1e-10;
    o.max_iter = 12;
    return o;
  }();
};

// A whole halo family about L1 or L2 (which = 1, 2), ordered from the bifurcation outward.
// Member 0 is the planar Lyapunov orbit where the family bifurcates (z0 = 0; found where the
// out-of-plane entry d vz / d z0 of the half-period STM of the Lyapunov family changes sign,
// i.e. where the out-of-plane stability index of the Lyapunov family crosses 1). The family is
// then continued by pseudo-arclength continuation on the symmetric half-period correction
// (unknowns x0, z0, vy0 of the start crossing; residuals vx = vz = 0 at the next y = 0
// crossing; the arclength condition closes the square Newton system, so folds in z0, x0 or C
// are passed), up to the lunar surface (opt.min_perilune) or opt.max_members. Earth-Moon,
// default options: L1, 36 members from C = 3.1743 (T = 2.743 TU) to NRHO-like orbits with
// T = 1.80-1.94 TU at the surface; L2, 32 members from C = 3.1521 (T = 3.4155 TU) through the
// NRHOs (9:2 NRHO: T = 1.502 TU, perilune ~3,190 km) to T = 1.361 TU at the surface; ~0.1 s
// each (Release). C is not monotonic along either family. kSouthern members are the mirror
// images (z -> -z) of kNorthern.
// Throws CorrectionError if the bifurcation is not found.
//
// Example:
//   auto fam = cr3bp::halo_family(2, cr3bp::HaloFamily::kSouthern, {}, mu);
//   for (const auto& m : fam)  // m.orbit.x0, m.orbit.period, m.orbit.jacobi, m.stability_index
//     std::printf("%g %g %g\n", m.orbit.jacobi, m.orbit.period, em.length_to_km(m.perilune));
std::vector<HaloMember> halo_family(int which, HaloFamily family, const HaloFamilyOptions& opt,
                                    double mu);

// What halos_with matches: the Jacobi constant, the period [TU], the start-crossing x0 or z0
// [LU] (signed state components: z0 < 0 for kSouthern), max |z| (HaloMember::az) [LU] or the
// perilune distance [LU].
enum class HaloParameter { kJacobi, kPeriod, kX0, kZ0, kAz, kPerilune };

// All members of the family (as continued by halo_family with fopt) where the parameter equals
// value, ordered from the bifurcation outward; empty if there is none. Each sign change of
// (parameter - value) between consecutive members is refined along the family (Illinois
// iterations on the arclength from the first member, each point corrected with opt), and for
// kJacobi, kX0, kZ0 polished by a square Newton solve with that constraint; |parameter - value|
// is below opt.tol (1e-12) in practice. Values at folds (e.g. the largest z0 of the L2 family)
// are returned once or twice depending on the sampling.
//
// Example:  the 9:2 L2 southern NRHO by its apolune x0 (Zimovan-Spreen 2021: x0 = 1.02134)
//   auto nrho = cr3bp::halos_with(2, cr3bp::HaloFamily::kSouthern, cr3bp::HaloParameter::kX0,
//                                 1.02134, mu);  // nrho[0].orbit.period ~1.502 TU
std::vector<HaloMember> halos_with(int which, HaloFamily family, HaloParameter param, double value,
                                   double mu, const HaloFamilyOptions& fopt = {},
                                   const CorrectionOptions& opt = {});

// The member closest to the bifurcation with largest out-of-plane excursion max |z| = az [LU]
// (halo_with_amplitude) or with perilune distance rp [LU] (halo_with_perilune). Throws
// CorrectionError if the family has none.
//
// Example:
//   const cr3bp::System em;
//   auto h = cr3bp::halo_with_amplitude(1, cr3bp::HaloFamily::kNorthern,
//                                       em.length_to_nd(30000.0), mu);
//   auto n = cr3bp::halo_with_perilune(2, cr3bp::HaloFamily::kSouthern,
//                                      em.length_to_nd(3200.0), mu);
HaloMember halo_with_amplitude(int which, HaloFamily family, double az, double mu,
                               const CorrectionOptions& opt = {});
HaloMember halo_with_perilune(int which, HaloFamily family, double rp, double mu,
                              const CorrectionOptions& opt = {});

// The HaloMember quantities (az, perilune, stability indices) of a periodic orbit symmetric
// about the x-z plane started on it (x0 = (x, 0, z, 0, vy, 0)), from one half-period
// propagation with the STM (monodromy M = G Phi(T/2)^-1 G Phi(T/2), G = diag(1,-1,1,-1,1,-1)).
// The orbit itself is not corrected; arclength is 0.
//
// Example:
//   auto m = cr3bp::describe_halo(cr3bp::halo_with_jacobi(1, cr3bp::HaloFamily::kNorthern,
//                                                         3.10, mu), mu);
HaloMember describe_halo(const PeriodicOrbit& orbit, double mu,
                         const Rk45Options& integ = CorrectionOptions{}.integ);

// ------------------------------------------------------------------------------------------
// 6. Monodromy matrix and invariant manifolds
// ------------------------------------------------------------------------------------------

struct MonodromyAnalysis {
  Mat6 monodromy;  // Phi(T, 0)
  Eigen::Matrix<std::complex<double>, 6, 1> eigenvalues;
  double lambda_unstable = 0.0;  // real eigenvalue of largest modulus (|.| > 1: unstable)
  double lambda_stable = 0.0;    // real eigenvalue of smallest modulus (~ 1 / lambda_unstable)
  Vec6 v_unstable, v_stable;     // eigenvectors at tau = 0, position part normalised to 1
  double stability_index = 0.0;  // (lambda_u + 1 / lambda_u) / 2 (|.| > 1: unstable)
};

// Monodromy matrix of a periodic orbit and its dominant (un)stable eigenpairs.
MonodromyAnalysis monodromy(const PeriodicOrbit& orbit, double mu,
                            const Rk45Options& opt = CorrectionOptions{}.integ);

enum class ManifoldKind { kStable, kUnstable };

struct ManifoldArc {
  std::vector<double> t;  // time [TU] since departing the orbit (negative for stable arcs)
  std::vector<Vec6> x;    // states at t (accepted steps of the propagation)
  Vec6 orbit_point;       // point of the periodic orbit at phase tau
  Vec6 direction;         // eigenvector at tau, position part of unit norm, sign applied
};

// Manifold arc: perturb the orbit point at phase tau (fraction of the period, [0, 1)) by
// d [LU] (position displacement exactly d; e.g. System{}.length_to_nd(50.0) for 50 km) along
// +-the unstable/stable eigenvector transported by the STM, and propagate for `duration` [TU]
// (> 0) forward (unstable) or backward (stable). side = +1 or -1 picks the branch.
//
// Example:
//   auto mon = cr3bp::monodromy(halo, mu);
//   auto arc = cr3bp::manifold_arc(halo, mon, mu, cr3bp::ManifoldKind::kUnstable, +1, 0.25,
//                                  50.0 / cr3bp::kEarthMoonLU, 3.0);
ManifoldArc manifold_arc(const PeriodicOrbit& orbit, const MonodromyAnalysis& mon, double mu,
                         ManifoldKind kind, int side, double tau, double d, double duration,
                         const Rk45Options& opt = CorrectionOptions{}.integ);

// ------------------------------------------------------------------------------------------
// 7. Keplerian elements and frame conversions
// ------------------------------------------------------------------------------------------

// Classical elements about the Earth: a [km] (> 0, elliptic), e in [0, 1), angles [rad].
struct KeplerElements {
  double a = 0.0, e = 0.0, i = 0.0, raan = 0.0, argp = 0.0, nu = 0.0;
};

// Elements -> Earth-centred inertial position [km] and velocity [km/s] (perifocal-to-inertial
// rotation R3(-raan) R1(-i) R3(-argp)). gm in km^3/s^2.
//
// Example:
//   Vec6 rv = cr3bp::kepler_to_inertial({6778.0, 0.0, 0.5, 0.0, 0.0, 0.0});
Vec6 kepler_to_inertial(const KeplerElements& el, double gm = kEarthGM);
// Inverse of kepler_to_inertial (elliptic, non-equatorial, non-circular handled; for
// circular/equatorial orbits the undefined angles are set to 0 and absorbed in nu).
KeplerElements inertial_to_kepler(const Vec6& rv, double gm = kEarthGM);

// Earth-centred inertial [km, km/s] -> nondimensional rotating barycentric 6-state.
// theta [rad] is the angle of the rotating x axis (Earth -> Moon) from the inertial x axis at
// the epoch (theta = theta0 + t in TU; inertial and rotating axes coincide when theta = 0):
//   r_rot = R3(theta)^T r_in / LU + (-mu, 0, 0),   v_rot = R3(theta)^T (v_in - omega x r_in)
// with omega = (0, 0, 1/TU) (the Earth's motion about the barycentre cancels in v_rot).
//
// Example:
//   Vec6 s = cr3bp::earth_inertial_to_rotating(rv_km, 0.0, cr3bp::System::EarthMoon());
Vec6 earth_inertial_to_rotating(const Vec6& rv_km, double theta, const System& sys);
// Inverse of earth_inertial_to_rotating.
Vec6 rotating_to_earth_inertial(const Vec6& s, double theta, const System& sys);
// kepler_to_inertial followed by earth_inertial_to_rotating (gm = kEarthGM).
Vec6 kepler_to_rotating(const KeplerElements& el, double theta, const System& sys,
                        double gm = kEarthGM);

}  // namespace cr3bp

// cr3bp task: start state and halo against their definitions, exact Jet derivatives of the
// adaptive record/replay path against finite differences, fixed-step RK4 against adaptive
// RK45, hand-checkable constraint values, the protocol conditions, rollout and scene.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "cr3bp_hessian.hpp"
#include "cr3bp_sensitivity.hpp"
#include "cr3bp_transfer.hpp"
#include "diffusolve/autodiff_task.hpp"
#include "diffusolve/loader.hpp"
#include "test_support.hpp"

namespace {

using namespace cr3bp_task;

const cr3bp_task::Setup& setup() {
  static const cr3bp_task::Setup su = build_setup();
  return su;
}

std::shared_ptr<ds::Task> load_cr3bp() {
  return ds::load_task(ds::test::plugin_path("libcr3bp.so"));
}

/// A moderate point: 4 TU of burn, short coasts, mid-size controls.
std::vector<double> moderate_x() {
  std::vector<double> x(kNumVariables);
  x[0] = 4.0;
  x[1] = 0.7;
  x[2] = 1.3;
  x[3] = 0.7;
  for (int i = 0; i < kSegments; ++i) {
    x[4 + 3 * i] = 0.5 * std::sin(0.7 * i);
    x[5 + 3 * i] = 0.4 * std::cos(1.3 * i);
    x[6 + 3 * i] = 0.2 * std::sin(2.1 * i + 0.3);
  }
  return x;
}

/// h = forward - backward midpoint mismatch.
template <typename T>
std::array<T, 7> midpoint(const T* x, double y, bool adaptive, int steps,
                          const AdaptiveSettings& st = AdaptiveSettings{}) {
  State7<T> fw, bw;
  const double yy[1] = {y};
  shoot(setup().anchors, setup().dyn, x, yy, adaptive, st, steps, fw, bw);
  std::array<T, 7> h;
  for (int i = 0; i < 7; ++i) h[i] = fw[i] - bw[i];
  return h;
}

TEST(Cr3bpTask, StartStateMatchesItsDefinition) {
  const cr3bp_task::Setup& su = setup();
  const cr3bp::System sys = cr3bp::System::EarthMoon();
  // The spiral starts at the GTO apogee.
  const cr3bp::KeplerElements el =
      cr3bp::inertial_to_kepler(cr3bp::rotating_to_earth_inertial(su.gto_apogee, 0.0, sys));
  EXPECT_NEAR(el.a, 24510.0, 1e-6);
  EXPECT_NEAR(el.e, 0.7234598, 1e-10);
  EXPECT_NEAR(el.i, 15.0 * M_PI / 180.0, 1e-12);
  const double r_apogee = 24510.0 * (1 + 0.7234598);
  EXPECT_NEAR(cr3bp::rotating_to_earth_inertial(su.gto_apogee, 0.0, sys).head<3>().norm(), r_apogee,
              1e-6);
  // It ends where the Jacobi constant first reaches C(L1) + 0.1.
  cr3bp::Vec6 s;
  for (int i = 0; i < 6; ++i) s(i) = su.anchors.start[i];
  EXPECT_NEAR(cr3bp::jacobi(s, sys.mu), su.c_l1 + 0.1, 1e-9);
  for (std::size_t k = 0; k + 1 < su.spiral.size(); ++k)
    EXPECT_GT(cr3bp::jacobi(cr3bp::Vec6(su.spiral[k].head<6>()), sys.mu), su.c_l1 + 0.1);
  // Constant 1 N: the mass falls linearly, by the Isp mass flow.
  const double flow = sys.mass_flow_to_nd(1.0, kIspS, kInitialMassKg);
  EXPECT_NEAR(su.anchors.start_mass, 1.0 - flow * su.spiral_duration, 1e-9);
  EXPECT_GT(su.anchors.start_mass, kDryMassKg / kInitialMassKg);
  // Figures recorded in README.md.
  EXPECT_NEAR(sys.time_to_days(su.spiral_duration), 27.5, 0.5);
  EXPECT_NEAR(su.anchors.start_mass * kInitialMassKg, 757.0, 2.0);
}

TEST(Cr3bpTask, HaloClosesWithTheIntendedJacobiConstant) {
  const cr3bp_task::Setup& su = setup();
  const double mu = cr3bp::kEarthMoonMu;
  EXPECT_NEAR(su.halo.jacobi, su.c_l1 - 0.02, 1e-11);
  EXPECT_NEAR(cr3bp::jacobi(su.halo.x0, mu), su.c_l1 - 0.02, 1e-11);
  cr3bp::Rk45Options o;
  o.rtol = o.atol = 1e-13;
  const cr3bp::Vec6 end = cr3bp::propagate(su.halo.x0, 0.0, su.halo.period, mu, o).x;
  EXPECT_LT((end - su.halo.x0).norm(), 1e-8);
  EXPECT_GT(su.halo.x0(2), 0.0);  // northern
  EXPECT_GT(std::abs(su.mon.lambda_unstable), 100.0);
  // The manifold anchor is d = 50 km from the halo point at tau, on the Earth side, and has the
  // halo's Jacobi constant up to the O(d) perturbation.
  cr3bp::Vec6 a;
  for (int i = 0; i < 6; ++i) a(i) = su.anchors.manifold[i];
  EXPECT_NEAR((a - su.arc.orbit_point).head<3>().norm() * cr3bp::kEarthMoonLU, 50.0, 1e-6);
  EXPECT_NEAR(cr3bp::jacobi(a, mu), su.halo.jacobi, 1e-3);
  // Backward along the arc the spacecraft reaches the Earth region (r_E < 150000 km).
  double rmin = 1e300;
  for (const cr3bp::Vec6& s : su.arc.x)
    rmin = std::min(rmin, (s.head<3>() - cr3bp::Vec3(-mu, 0, 0)).norm() * cr3bp::kEarthMoonLU);
  EXPECT_LT(rmin, 150000.0);
}

TEST(Cr3bpTask, JetReplayEqualsFiniteDifferences) {
  // At rtol 1e-11: central differences over 2e-6 also see the step sequence change, whose
  // jump (about rtol / 1e-6) must stay below the tolerance.
  AdaptiveSettings tight;
  tight.rtol = 1e-11;
  tight.atol = 1e-13;
  using J = ceres::Jet<double, 8>;
  const std::vector<double> x = moderate_x();
  const int seeds[8] = {0, 1, 2, 3, 4, 20, 35, 63};
  std::vector<J> xj(x.begin(), x.end());
  for (int k = 0; k < 8; ++k) xj[seeds[k]].v[k] = 1.0;
  const std::array<J, 7> hj = midpoint<J>(xj.data(), 0.15, true, 0, tight);
  const std::array<double, 7> h0 = midpoint<double>(x.data(), 0.15, true, 0, tight);
  for (int r = 0; r < 7; ++r) EXPECT_NEAR(hj[r].a, h0[r], 1e-13) << r;
  for (int k = 0; k < 8; ++k) {
    const double step = 1e-6 * std::max(1.0, std::abs(x[seeds[k]]));
    std::vector<double> xp = x, xm = x;
    xp[seeds[k]] += step;
    xm[seeds[k]] -= step;
    const auto hp = midpoint<double>(xp.data(), 0.15, true, 0, tight);
    const auto hm = midpoint<double>(xm.data(), 0.15, true, 0, tight);
    for (int r = 0; r < 7; ++r) {
      const double fd = (hp[r] - hm[r]) / (2 * step);
      EXPECT_NEAR(hj[r].v[k], fd, 1e-6 * (1 + std::abs(fd)))
          << "dh[" << r << "]/dx[" << seeds[k] << "]";
    }
  }
}

/// The generic reference: the full Jacobian of h by 16-wide Jets through the adaptive
/// record/replay path (4 passes), as ds::AutoDiffTask computes it.
void reference_jacobian(const std::vector<double>& x, double y, const AdaptiveSettings& st,
                        std::array<double, 7>& h,
                        std::array<std::array<double, kNumVariables>, 7>& jac) {
  using J = ceres::Jet<double, 16>;
  const double yy[1] = {y};
  for (int start = 0; start < kNumVariables; start += 16) {
    std::vector<J> xj(x.begin(), x.end());
    for (int k = 0; k < 16 && start + k < kNumVariables; ++k) xj[start + k].v[k] = 1.0;
    State7<J> fw, bw;
    shoot(setup().anchors, setup().dyn, xj.data(), yy, true, st, 0, fw, bw);
    for (int r = 0; r < 7; ++r) {
      h[r] = (fw[r] - bw[r]).a;
      for (int k = 0; k < 16 && start + k < kNumVariables; ++k)
        jac[r][start + k] = (fw[r] - bw[r]).v[k];
    }
  }
}

/// Points for the derivative checks: the moderate point, random points of the box (with the
/// default bounds), a point with zero coasts and zero controls, at several thrusts.
std::vector<std::pair<std::vector<double>, double>> derivative_points() {
  std::vector<std::pair<std::vector<double>, double>> pts{{moderate_x(), 0.15}};
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0), w(0.0, 1.0);
  for (double y : {0.1, 0.15, 0.6, 1.0}) {
    std::vector<double> x(kNumVariables);
    x[0] = 10.0 * w(rng);
    x[1] = 5.0 * w(rng);
    x[2] = 5.0 * w(rng);
    x[3] = 0.3 + 0.45 * w(rng);
    for (int i = 4; i < kNumVariables; ++i) x[i] = u(rng);
    pts.emplace_back(x, y);
  }
  std::vector<double> z = moderate_x();
  z[1] = z[2] = 0.0;
  for (int i = 4; i < kNumVariables; ++i) z[i] = 0.0;
  pts.emplace_back(z, 0.3);
  return pts;
}

TEST(Cr3bpTask, ChainedSensitivitiesEqualTheJetReference) {
  AdaptiveSettings fallback;  // a budget so small that every piece ends in the fallback steps
  fallback.max_steps = 3;
  fallback.fallback_steps = 17;
  AdaptiveSettings tight, dp5;  // the conformance suite's setting; equal steps (integrator=dp5)
  tight.rtol = 1e-11;
  tight.atol = 1e-13;
  dp5.fixed_steps = 5;
  dp5.fixed_coast_steps = 9;
  for (const AdaptiveSettings& st : {AdaptiveSettings{}, tight, fallback, dp5}) {
    for (const auto& [x, y] : derivative_points()) {
      std::array<double, 7> h_ref;
      std::array<std::array<double, kNumVariables>, 7> jac_ref;
      reference_jacobian(x, y, st, h_ref, jac_ref);
      State7<double> fw, bw, fw0, bw0;
      MidpointJacobian<> dfw, dbw;
      const double yy[1] = {y};
      shoot_with_jacobian(setup().anchors, setup().dyn, x.data(), yy, st, fw, bw, &dfw, &dbw);
      shoot_with_jacobian(setup().anchors, setup().dyn, x.data(), yy, st, fw0, bw0, nullptr,
                          nullptr);
      double scale = 0.0;
      for (int r = 0; r < 7; ++r)
        for (int c = 0; c < kNumVariables; ++c) scale = std::max(scale, std::abs(jac_ref[r][c]));
      for (int r = 0; r < 7; ++r) {
        // Values: bit for bit the replay's (Jet values are the double arithmetic), with and
        // without the derivative work.
        EXPECT_EQ(fw[r] - bw[r], h_ref[r]) << "h[" << r << "], max_steps " << st.max_steps;
        EXPECT_EQ(fw0[r] - bw0[r], h_ref[r]) << "h[" << r << "] (values only)";
        for (int c = 0; c < kNumVariables; ++c) {
          const double a = dfw[r][c] - dbw[r][c], b = jac_ref[r][c];
          EXPECT_NEAR(a, b, 1e-9 * std::max(std::abs(b), 1e-3 * scale))
              << "dh[" << r << "]/dx[" << c << "] at y = " << y << ", x[0] = " << x[0]
              << ", max_steps " << st.max_steps;
        }
      }
    }
  }
}

TEST(Cr3bpTask, JetSensitivitiesCarryTheJacobianAndItsDerivatives) {
  // shoot_with_jacobian on Jets (the Hessian path): the values of its Jacobian are the double
  // path's (the double update may use FMA, hence 1e-12), and its derivatives in x[c] equal
  // central differences of the double Jacobian (rtol 1e-11, where steps do not jump).
  AdaptiveSettings tight;
  tight.rtol = 1e-11;
  tight.atol = 1e-13;
  using J = ceres::Jet<double, 4>;
  const std::vector<double> x = moderate_x();
  const int seeds[4] = {0, 2, 3, 40};
  std::vector<J> xj(x.begin(), x.end());
  for (int k = 0; k < 4; ++k) xj[seeds[k]].v[k] = 1.0;
  const double yy[1] = {0.15};
  State7<J> fwj, bwj;
  MidpointJacobian<J> dfwj, dbwj;
  shoot_with_jacobian(setup().anchors, setup().dyn, xj.data(), yy, tight, fwj, bwj, &dfwj, &dbwj);
  auto jacobian = [&](const std::vector<double>& xv) {
    State7<double> fw, bw;
    MidpointJacobian<> dfw, dbw;
    shoot_with_jacobian(setup().anchors, setup().dyn, xv.data(), yy, tight, fw, bw, &dfw, &dbw);
    MidpointJacobian<> d;
    for (int r = 0; r < 7; ++r)
      for (int c = 0; c < kNumVariables; ++c) d[r][c] = dfw[r][c] - dbw[r][c];
    return d;
  };
  const MidpointJacobian<> d0 = jacobian(x);
  int checked = 0;
  for (int k = 0; k < 4; ++k) {
    const double step = 1e-6 * std::max(1.0, std::abs(x[seeds[k]]));
    std::vector<double> xp = x, xm = x;
    xp[seeds[k]] += step;
    xm[seeds[k]] -= step;
    const MidpointJacobian<> dp = jacobian(xp), dm = jacobian(xm);
    for (int r = 0; r < 7; ++r)
      for (int c = 0; c < kNumVariables; ++c) {
        const J d = dfwj[r][c] - dbwj[r][c];
        EXPECT_NEAR(d.a, d0[r][c], 1e-12 * (1 + std::abs(d0[r][c])));
        const double fd = (dp[r][c] - dm[r][c]) / (2 * step);
        EXPECT_NEAR(d.v[k], fd, 1e-5 * (1 + std::abs(fd)))
            << "d2 h[" << r << "] / dx[" << c << "] dx[" << seeds[k] << "]";
        checked += fd != 0.0 ? 1 : 0;
      }
  }
  EXPECT_GT(checked, 500);  // the check is not vacuous
}

/// The generic reference of the Hessian: the task's Lagrangian through shoot() (record/replay) on
/// ds::AutoDiffTask's forward-over-reverse Jets, what Cr3bpTask::reference_lagrangian_hessian
/// computes, at any AdaptiveSettings (spec: the plugin's).
class GenericCr3bp final : public ds::AutoDiffTask<GenericCr3bp> {
 public:
  using AutoDiffTask::constraints;
  using AutoDiffTask::objective;
  GenericCr3bp(const AdaptiveSettings& st, ds::TaskSpec spec)
      : AutoDiffTask(std::move(spec)), st_(st) {}
  template <typename T, typename P>
  T objective(const T* x, const P* /*y*/) const {
    return -x[3];
  }
  template <typename T, typename P>
  void constraints(const T* x, const P* y, T* g, T* h) const {
    for (int i = 0; i < kSegments; ++i) {
      const T* u = x + 4 + 3 * i;
      g[i] = u[0] * u[0] + u[1] * u[1] + u[2] * u[2] - 1.0;
    }
    const std::array<T, 7> mid = midpoint<T>(x, y[0], true, 0, st_);
    for (int i = 0; i < 7; ++i) h[i] = mid[i];
  }

 private:
  AdaptiveSettings st_;
};

/// max |a - b| / max(|b|, 1e-3 max |b|) over the entries: the relative error with the floor of
/// the Jacobian checks.
double relative_mismatch(const ds::Mat& a, const ds::Mat& b) {
  const double floor = 1e-3 * b.cwiseAbs().maxCoeff();
  double worst = 0.0;
  for (Eigen::Index r = 0; r < b.rows(); ++r)
    for (Eigen::Index c = 0; c < b.cols(); ++c)
      worst = std::max(worst, std::abs(a(r, c) - b(r, c)) / std::max(std::abs(b(r, c)), floor));
  return worst;
}

TEST(Cr3bpTask, AdjointHessianEqualsTheJetReferences) {
  // The per-piece second-order adjoints (what lagrangian_hessian computes for the adaptive and
  // dp5 integrators) against the chained sensitivities on 33-wide Jets (the former path) at the
  // points and settings of the Jacobian checks, to 1e-8 relative; the plugin's whole Lagrangian
  // Hessian (non-zero sigma, lambda_g and lambda_h) at the matching options likewise; and the
  // generic forward-over-reverse Jets. The generic path is not exact to 1e-8 everywhere: at the
  // zero-control point it halves the (u_20x, m_f) entry (finite differences side with both
  // sensitivity paths), and with the step budget exhausted it is 1e-3 away from both (which agree
  // to 1e-12), so it is compared where it agrees with the 33-wide Jets, to 1e-7.
  AdaptiveSettings fallback;
  fallback.max_steps = 3;
  fallback.fallback_steps = 17;
  AdaptiveSettings tight, dp5;
  tight.rtol = 1e-11;
  tight.atol = tight.rtol * 1e-2;  // as the plugin sets it (not the literal 1e-13)
  dp5.fixed_steps = 5;
  dp5.fixed_coast_steps = 9;
  struct Setting {
    AdaptiveSettings st;
    std::vector<std::pair<std::string, std::string>> options;
    bool plugin;  // an option setting of the plugin reaches st
  };
  const std::vector<Setting> settings = {
      {AdaptiveSettings{}, {}, true},
      {tight, {{"rtol", "1e-11"}}, true},
      {fallback, {}, false},
      {dp5, {{"integrator", "dp5"}, {"dp5_steps", "5"}, {"dp5_coast_steps", "9"}}, true}};
  ds::Vec lambda_h(kNumEqualities), lambda_g(kNumInequalities);
  for (int r = 0; r < kNumEqualities; ++r) lambda_h[r] = (r % 2 ? -0.4 : 0.9) + 0.1 * r;
  for (int i = 0; i < kNumInequalities; ++i) lambda_g[i] = 0.05 * (i + 1);
  const double sigma = 0.7;
  double worst_jets = 0.0, worst_plugin = 0.0, worst_generic = 0.0;
  for (const Setting& set : settings) {
    const AdaptiveSettings& st = set.st;
    const auto plugin = load_cr3bp();
    const GenericCr3bp generic(st, plugin->spec());
    for (const auto& [name, value] : set.options) plugin->set_option(name, value);
    const auto points = derivative_points();
    for (std::size_t p = 0; p < points.size(); ++p) {
      const auto& [xs, y] = points[p];
      const std::string where = "y = " + std::to_string(y) + ", x[0] = " + std::to_string(xs[0]) +
                                ", rtol " + std::to_string(st.rtol) + ", max_steps " +
                                std::to_string(st.max_steps) + ", fixed_steps " +
                                std::to_string(st.fixed_steps);
      const double yy[1] = {y};
      ds::Mat adjoint = ds::Mat::Zero(kNumVariables, kNumVariables), jets = adjoint;
      // The halves' midpoint values are the value path's, bit for bit (the same steps).
      State7<double> fw, bw;
      shoot_with_jacobian(setup().anchors, setup().dyn, xs.data(), yy, st, fw, bw, nullptr,
                          nullptr);
      const State7<double> fwa = add_half_hessian(setup().anchors, setup().dyn, xs.data(), yy, st,
                                                  true, lambda_h.data(), adjoint);
      const State7<double> bwa = add_half_hessian(setup().anchors, setup().dyn, xs.data(), yy, st,
                                                  false, lambda_h.data(), adjoint);
      for (int r = 0; r < 7; ++r) {
        EXPECT_EQ(fwa[r], fw[r]) << r << ", " << where;
        EXPECT_EQ(bwa[r], bw[r]) << r << ", " << where;
      }
      add_midpoint_hessian_by_jets(setup().anchors, setup().dyn, xs.data(), yy, st, lambda_h.data(),
                                   jets);
      adjoint = 0.5 * (adjoint + adjoint.transpose()).eval();
      jets = 0.5 * (jets + jets.transpose()).eval();
      ASSERT_GT(jets.cwiseAbs().maxCoeff(), 0.0);
      const double e_jets = relative_mismatch(adjoint, jets);
      EXPECT_LE(e_jets, 1e-8) << "vs the 33-wide Jets at " << where;
      worst_jets = std::max(worst_jets, e_jets);
      // The whole Lagrangian Hessian: the g terms are 2 lambda_g on the diagonal of their u.
      for (int i = 0; i < kSegments; ++i)
        for (int j = 0; j < 3; ++j) jets(4 + 3 * i + j, 4 + 3 * i + j) += 2.0 * lambda_g[i];
      const ds::Vec x = Eigen::Map<const ds::Vec>(xs.data(), kNumVariables);
      const ds::Vec yv = ds::Vec::Constant(1, y);
      if (set.plugin) {
        ds::Mat got;
        plugin->lagrangian_hessian(x, yv, sigma, lambda_g, lambda_h, got);
        const double e_plugin = relative_mismatch(got, jets);
        EXPECT_LE(e_plugin, 1e-8) << "the plugin's Hessian vs the 33-wide Jets at " << where;
        worst_plugin = std::max(worst_plugin, e_plugin);
      }
      const bool zero_controls = p + 1 == points.size();
      if (st.max_steps == fallback.max_steps || zero_controls) continue;
      ds::Mat ref;
      generic.lagrangian_hessian(x, yv, sigma, lambda_g, lambda_h, ref);
      const double e_generic = relative_mismatch(jets, ref);
      EXPECT_LE(e_generic, 1e-7) << "vs the generic Jets at " << where;
      worst_generic = std::max(worst_generic, e_generic);
    }
  }
  std::printf(
      "worst relative mismatch: %.3g (vs the 33-wide Jets), %.3g (the plugin's), %.3g (the "
      "33-wide Jets vs the generic)\n",
      worst_jets, worst_plugin, worst_generic);
}

TEST(Cr3bpTask, FixedStepRk4AgreesWithAdaptive) {
  const std::vector<double> x = moderate_x();
  AdaptiveSettings tight;  // the reference: adaptive at rtol 1e-12
  tight.rtol = 1e-12;
  tight.atol = 1e-14;
  const auto ha = midpoint<double>(x.data(), 0.15, true, 0, tight);
  const auto h1 = midpoint<double>(x.data(), 0.15, false, 400);
  const auto h2 = midpoint<double>(x.data(), 0.15, false, 100);
  double e1 = 0, e2 = 0;
  for (int r = 0; r < 7; ++r) {
    e1 = std::max(e1, std::abs(h1[r] - ha[r]));
    e2 = std::max(e2, std::abs(h2[r] - ha[r]));
  }
  EXPECT_LT(e1, 1e-7) << "400 RK4 steps per piece";
  EXPECT_LT(e2, 1e-4) << "100 RK4 steps per piece";
  EXPECT_LT(e1, e2);
}

TEST(Cr3bpTask, HandCheckedConstraintValues) {
  const cr3bp_task::Setup& su = setup();
  std::vector<double> x(kNumVariables, 0.0);
  x[3] = su.anchors.start_mass;
  // No burn, no coasts: h = start - manifold anchor, mass agrees.
  auto h = midpoint<double>(x.data(), 0.5, true, 0);
  for (int i = 0; i < 6; ++i)
    EXPECT_NEAR(h[i], su.anchors.start[i] - su.anchors.manifold[i], 1e-15);
  EXPECT_NEAR(h[6], 0.0, 1e-15);
  // Zero controls: the forward half is the ballistic start orbit over t_ci + t_burn / 2 and the
  // backward half the manifold backward over t_cf + t_burn / 2; the mass differs only by the
  // smoothing eps of |u| (y eps flow t_burn).
  x[0] = 2.0;
  x[1] = 0.5;
  x[2] = 1.5;
  h = midpoint<double>(x.data(), 0.5, true, 0);
  const double mu = cr3bp::kEarthMoonMu;
  cr3bp::Vec6 s, a;
  for (int i = 0; i < 6; ++i) {
    s(i) = su.anchors.start[i];
    a(i) = su.anchors.manifold[i];
  }
  cr3bp::Rk45Options o;
  o.rtol = o.atol = 1e-13;
  const cr3bp::Vec6 f = cr3bp::propagate(s, 0.0, 1.5, mu, o).x;
  const cr3bp::Vec6 b = cr3bp::propagate(a, 0.0, -2.5, mu, o).x;
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(h[i], f(i) - b(i), 1e-7) << i;
  EXPECT_NEAR(h[6], -0.5 * kThrottleEps * su.dyn.flow_per_newton * 2.0, 1e-12);
}

TEST(Cr3bpTask, PluginSpecConditionsRolloutScene) {
  const auto task = load_cr3bp();
  EXPECT_EQ(task->num_variables(), 64);
  EXPECT_EQ(task->num_inequalities(), 20);
  EXPECT_EQ(task->num_equalities(), 7);
  const auto one = task->test_conditions();
  ASSERT_EQ(one.size(), 1u);
  EXPECT_EQ(one[0][0], 0.15);
  const auto five = task->test_conditions(5);
  ASSERT_EQ(five.size(), 5u);
  EXPECT_EQ(five[0][0], 0.15);
  EXPECT_NEAR(five[1][0], 0.1, 1e-15);
  EXPECT_NEAR(five[4][0], 1.0, 1e-15);
  const auto grid = training_grid();
  for (double v : grid) EXPECT_GT(std::abs(v - 0.15), 0.03);
  EXPECT_NEAR(grid.front(), 0.1, 1e-15);
  EXPECT_NEAR(grid.back(), 1.0, 1e-15);

  const std::vector<double> xs = moderate_x();
  const ds::Vec x = Eigen::Map<const ds::Vec>(xs.data(), kNumVariables);
  const ds::Vec y = ds::Vec::Constant(1, 0.15);
  const ds::Trajectory tr = task->rollout(x, y);
  ASSERT_GT(tr.times.size(), 20);
  EXPECT_EQ(tr.states.cols(), 7);
  EXPECT_EQ(tr.emphasis.size(), tr.times.size());
  EXPECT_NEAR(tr.times[tr.times.size() - 1], 4.0 + 0.7 + 1.3, 1e-12);
  EXPECT_GT(tr.emphasis.sum(), 0.0);
  ASSERT_EQ(tr.paths.size(), 1u);
  // The rollout starts at the start state and ends at the manifold anchor.
  for (int i = 0; i < 6; ++i) {
    EXPECT_NEAR(tr.states(0, i), setup().anchors.start[i], 1e-14);
    EXPECT_NEAR(tr.states(tr.states.rows() - 1, i), setup().anchors.manifold[i], 1e-14);
  }
  const ds::Scene sc = task->scene(y);
  EXPECT_EQ(sc.dims, 3);
  int bodies = 0, polylines = 0;
  for (const auto& it : sc.items) {
    bodies += it.role == "body";
    polylines += it.kind == ds::SceneItem::Kind::kPolyline;
  }
  EXPECT_EQ(bodies, 2);
  EXPECT_EQ(polylines, 4);
  const auto d = task->diagnostics(x, y);
  EXPECT_NEAR(d.at("transfer_time_days"), cr3bp::System{}.time_to_days(6.0), 1e-9);
}

}  // namespace

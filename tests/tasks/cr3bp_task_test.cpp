// cr3bp task: start state and halo against their definitions, exact Jet derivatives of the
// adaptive record/replay path against finite differences, fixed-step RK4 against adaptive
// RK45, hand-checkable constraint values, the protocol conditions, rollout and scene.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

#include "cr3bp_transfer.hpp"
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
std::array<T, 7> midpoint(const T* x, double y, bool adaptive, int steps) {
  State7<T> fw, bw;
  const double yy[1] = {y};
  shoot(setup().anchors, setup().dyn, x, yy, adaptive, AdaptiveSettings{}, steps, fw, bw);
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
  using J = ceres::Jet<double, 8>;
  const std::vector<double> x = moderate_x();
  const int seeds[8] = {0, 1, 2, 3, 4, 20, 35, 63};
  std::vector<J> xj(x.begin(), x.end());
  for (int k = 0; k < 8; ++k) xj[seeds[k]].v[k] = 1.0;
  const std::array<J, 7> hj = midpoint<J>(xj.data(), 0.15, true, 0);
  const std::array<double, 7> h0 = midpoint<double>(x.data(), 0.15, true, 0);
  for (int r = 0; r < 7; ++r) EXPECT_NEAR(hj[r].a, h0[r], 1e-13) << r;
  for (int k = 0; k < 8; ++k) {
    const double step = 1e-6 * std::max(1.0, std::abs(x[seeds[k]]));
    std::vector<double> xp = x, xm = x;
    xp[seeds[k]] += step;
    xm[seeds[k]] -= step;
    const auto hp = midpoint<double>(xp.data(), 0.15, true, 0);
    const auto hm = midpoint<double>(xm.data(), 0.15, true, 0);
    for (int r = 0; r < 7; ++r) {
      const double fd = (hp[r] - hm[r]) / (2 * step);
      EXPECT_NEAR(hj[r].v[k], fd, 1e-6 * (1 + std::abs(fd)))
          << "dh[" << r << "]/dx[" << seeds[k] << "]";
    }
  }
}

TEST(Cr3bpTask, FixedStepRk4AgreesWithAdaptive) {
  const std::vector<double> x = moderate_x();
  const auto ha = midpoint<double>(x.data(), 0.15, true, 0);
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

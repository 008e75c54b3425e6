// Halo families over their whole range (bifurcation -> NRHOs at the lunar surface), checked
// against published orbits and against physical invariants.
//
// Published references used here (all Earth-Moon, mu = 1.215058560962404e-2; nondimensional
// values depend on mu only):
//  [JPL]  JPL Solar System Dynamics, Three-Body Periodic Orbits catalogue / API v1.0,
//         https://ssd.jpl.nasa.gov/tools/periodic_orbits.html and
//         https://ssd-api.jpl.nasa.gov/doc/periodic_orbits.html. Rows quoted by their catalogue
//         ID (columns x0, z0, vy0, Jacobi constant, period [TU], stability index
//         (|lambda_max| + 1/|lambda_max|) / 2):
//           L1 northern ID 1147 (as quoted with its full row in the public "cislunar" orbit
//             viewer sources, GitHub), the member next to the bifurcation;
//           L2 northern ID 1524 (quoted with a 2026-02-24 download date in a GitHub CR3BP halo
//             family script), the member next to the bifurcation;
//           L2 northern members 1..39 of a catalogue download (x0, z0, vy0, period) quoted by
//             P. de la Hogue Moran's halo-family script (GitHub, 2024);
//           L2 southern ID 723, an NRHO (x0, z0, vy0, period; quoted in Y. Shimane's luna2 /
//             paladin test suites, GitHub);
//           the API documentation's example answer for earth-moon/halo/L1/N: "limits": jacobi
//             max 3.1743435193301153, period min 1.8036720655626510, stability max
//             1180.4065333857613.
//  [ZS]   E. M. Zimovan-Spreen, "Trajectory design and targeting for applications to the
//         exploration program in cislunar space", PhD dissertation, Purdue University, 2021,
//         pp. 245-246 (as quoted in a GitHub "Solve_NRHOs.py" example): 9:2 L2 southern NRHO
//         x0 = 1.02134, z0 = -0.18162, vy0 = -0.10176, T = 1.50206 TU, C = 3.04719; 4:1 L2
//         southern NRHO x0 = 1.03545, z0 = -0.19003, vy0 = -0.13071, T = 1.68981 TU,
//         C = 3.03476 (5 digits: rounding of x0 alone moves T by up to 7e-5).
//  [BB79] J. V. Breakwell, J. V. Brown, "The 'halo' family of 3-dimensional periodic orbits in
//         the Earth-Moon restricted 3-body problem", Celestial Mechanics 20 (1979) 389-404,
//         abstract: a narrow band of stable orbits roughly halfway to the Moon in each family;
//         the L2 family becomes stable again shortly before penetrating the lunar surface.
//  [Gateway] The 9:2 L2 southern NRHO has a perilune radius of about 3,200 km (NASA/ESA
//         Gateway descriptions; only used as a coarse range check).
#include <gtest/gtest.h>

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <vector>

#include "cr3bp/cr3bp.hpp"
#include "orbit_checks.hpp"

namespace {

using cr3bp::HaloFamily;
using cr3bp::HaloMember;
using cr3bp::HaloParameter;
using cr3bp::PeriodicOrbit;
using cr3bp::Vec6;
constexpr double kMu = cr3bp::kEarthMoonMu;
// The catalogue's own units, for the few dimensional checks.
const cr3bp::System kJpl{cr3bp::kEarthMoonMu, cr3bp::kJplEarthMoonLU, cr3bp::kJplEarthMoonTU};

// The four families, each continued once (on first use) for the whole suite.
class HaloFamilies : public ::testing::Test {
 protected:
  static const std::vector<HaloMember>& fam(int which, HaloFamily f) {
    static std::vector<HaloMember> cache[4];
    static bool done[4] = {false, false, false, false};
    const int k = 2 * (which - 1) + (f == HaloFamily::kNorthern ? 0 : 1);
    if (!done[k]) {
      cache[k] = cr3bp::halo_family(which, f, {}, kMu);
      done[k] = true;
    }
    return cache[k];
  }
};

// The one member with parameter == value (fails the test if there is not exactly one).
HaloMember only(int which, HaloFamily f, HaloParameter p, double value) {
  const std::vector<HaloMember> v = cr3bp::halos_with(which, f, p, value, kMu);
  EXPECT_EQ(v.size(), 1u);
  return v.empty() ? HaloMember{} : v.front();
}

using cr3bp_test::closure_error;

// ---------------------------------------------------------------------------------------------
// Published orbits, bifurcation ends.

TEST(HaloFamilyPublished, L1NorthernBifurcationEndMatchesJplId1147) {
  // [JPL] L1 N ID 1147: x0 8.2339081983651485E-1, z0 9.8941366235910004E-4,
  // vy0 1.2634272983881797E-1, C 3.1743435193301202, T 2.7430007981241529 TU (12.1588 d),
  // stability 1180.4065333857600 (also the catalogue family's max C and max stability).
  const HaloMember m = only(1, HaloFamily::kNorthern, HaloParameter::kZ0, 9.8941366235910004e-4);
  EXPECT_NEAR(m.orbit.x0(2), 9.8941366235910004e-4, 1e-15);
  EXPECT_NEAR(m.orbit.x0(0), 8.2339081983651485e-1, 1e-10);
  EXPECT_NEAR(m.orbit.x0(4), 1.2634272983881797e-1, 1e-10);
  EXPECT_NEAR(m.orbit.jacobi, 3.1743435193301202, 1e-10);
  EXPECT_NEAR(m.orbit.period, 2.7430007981241529, 1e-10);
  EXPECT_NEAR(m.stability_index, 1180.4065333857600, 1e-6 * 1180.4);
  EXPECT_NEAR(kJpl.time_to_days(m.orbit.period), 12.158772936893689, 1e-8);
  EXPECT_LT(m.orbit.residual, 1e-12);
}

TEST(HaloFamilyPublished, L2NorthernBifurcationEndMatchesJplId1524) {
  // [JPL] L2 N ID 1524: x0 1.1808985497899205, z0 1.0295054075242347E-4,
  // vy0 -1.5585631393981156E-1, T 3.4155308065628454 TU. x0 > x_L2: the start crossing of the
  // HaloFamily convention, with z0 > 0 for the northern family.
  const HaloMember m = only(2, HaloFamily::kNorthern, HaloParameter::kZ0, 1.0295054075242347e-4);
  EXPECT_NEAR(m.orbit.x0(0), 1.1808985497899205, 1e-10);
  EXPECT_NEAR(m.orbit.x0(4), -1.5585631393981156e-1, 1e-10);
  EXPECT_NEAR(m.orbit.period, 3.4155308065628454, 1e-10);
  EXPECT_GT(m.orbit.x0(0), cr3bp::lagrange_point(2, kMu)(0));
  EXPECT_GT(m.stability_index, 500.0);  // strongly unstable next to the bifurcation
}

// ---------------------------------------------------------------------------------------------
// Published orbits, large amplitudes and NRHOs.

TEST(HaloFamilyPublished, L2NorthernMidFamilyMatchesJplCatalogue) {
  // [JPL] L2 N catalogue members (x0 -> z0, vy0, T), from the middle of the family to where
  // z0 is largest (its fold): members 10, 22 and 39 of the 39-member download.
  struct Row {
    double x0, z0, vy0, t;
  };
  const Row rows[] = {
      {1.1699952083306175, 9.4422999379980818e-2, -1.9261435418133890e-1, 3.3378824002096996},
      {1.1369842439274436, 1.6773758461592672e-1, -2.2436040946170996e-1, 3.0800303869394452},
      {1.0831337559276397, 2.0231055618100155e-1, -2.0121168055184560e-1, 2.3861839336103214}};
  for (const Row& r : rows) {
    const HaloMember m = only(2, HaloFamily::kNorthern, HaloParameter::kX0, r.x0);
    EXPECT_NEAR(m.orbit.x0(2), r.z0, 1e-9) << r.x0;
    EXPECT_NEAR(m.orbit.x0(4), r.vy0, 1e-9) << r.x0;
    EXPECT_NEAR(m.orbit.period, r.t, 1e-9) << r.x0;
  }
}

TEST(HaloFamilyPublished, L2SouthernNrhoMatchesJplId723) {
  // [JPL] L2 S ID 723, an NRHO: x0 1.0134037728554581, z0 -1.7536227281091840E-1,
  // vy0 -8.3688427472776439E-2, T 1.3960732332950263 TU.
  const HaloMember m = only(2, HaloFamily::kSouthern, HaloParameter::kX0, 1.0134037728554581);
  EXPECT_NEAR(m.orbit.x0(2), -1.7536227281091840e-1, 1e-10);
  EXPECT_NEAR(m.orbit.x0(4), -8.3688427472776439e-2, 1e-10);
  EXPECT_NEAR(m.orbit.period, 1.3960732332950263, 1e-10);
  // Near-rectilinear: perilune about 2,000 km, and nearly stable [BB79].
  EXPECT_GT(kJpl.length_to_km(m.perilune), 1900.0);
  EXPECT_LT(kJpl.length_to_km(m.perilune), 2200.0);
  EXPECT_LT(m.stability_index, 1.2);
}

TEST(HaloFamilyPublished, L2SouthernNrhosMatchZimovanSpreen) {
  // [ZS] 9:2 and 4:1 synodic-resonant L2 southern NRHOs (apolune states, 5 digits).
  struct Row {
    double x0, z0, vy0, t, c;
  };
  const Row rows[] = {{1.02134, -0.18162, -0.10176, 1.50206, 3.04719},
                      {1.03545, -0.19003, -0.13071, 1.68981, 3.03476}};
  for (const Row& r : rows) {
    const HaloMember m = only(2, HaloFamily::kSouthern, HaloParameter::kX0, r.x0);
    EXPECT_NEAR(m.orbit.x0(2), r.z0, 2e-5) << r.x0;
    EXPECT_NEAR(m.orbit.x0(4), r.vy0, 2e-5) << r.x0;
    EXPECT_NEAR(m.orbit.period, r.t, 1e-4) << r.x0;
    EXPECT_NEAR(m.orbit.jacobi, r.c, 2e-5) << r.x0;
    EXPECT_LT(m.orbit.x0(0), cr3bp::lagrange_point(2, kMu)(0));  // apolune: Moon side of L2
  }
  // [Gateway] perilune radius ~3,200 km (3,187 km here with the catalogue's LU); the NRHOs are
  // nearly stable compared with the ~600-1200 of halos near the bifurcations.
  const HaloMember nrho = only(2, HaloFamily::kSouthern, HaloParameter::kX0, 1.02134);
  EXPECT_GT(kJpl.length_to_km(nrho.perilune), 3000.0);
  EXPECT_LT(kJpl.length_to_km(nrho.perilune), 3400.0);
  EXPECT_LT(nrho.stability_index, 2.0);
}

TEST_F(HaloFamilies, L1NorthernPeriodMinimumMatchesJplLimits) {
  // [JPL] The catalogue's L1 N family has its shortest period 1.8036720655626510 TU (the
  // minimum over its discrete members, so the true minimum is at most that and only slightly
  // below it), among the L1 NRHOs. Locate the minimum: golden section in x0 between the members
  // around the sampled minimum, each point corrected with x0 fixed.
  const auto& f = fam(1, HaloFamily::kNorthern);
  std::size_t k = 1;
  for (std::size_t i = 1; i + 1 < f.size(); ++i)
    if (f[i].orbit.period < f[k].orbit.period) k = i;
  ASSERT_GT(k, 0u);
  ASSERT_LT(k + 1, f.size());
  const PeriodicOrbit& a = f[k - 1].orbit;
  const PeriodicOrbit& b = f[k + 1].orbit;
  auto period_at = [&](double x) {
    const double w = (x - a.x0(0)) / (b.x0(0) - a.x0(0));
    Vec6 g = a.x0 + w * (b.x0 - a.x0);
    g(0) = x;
    return cr3bp::correct_halo(g, a.period + w * (b.period - a.period), kMu, cr3bp::HaloFix::kX0)
        .period;
  };
  const double gr = 0.5 * (std::sqrt(5.0) - 1.0);
  double lo = a.x0(0), hi = b.x0(0);
  double c = hi - gr * (hi - lo), d = lo + gr * (hi - lo);
  double fc = period_at(c), fd = period_at(d);
  for (int it = 0; it < 30; ++it) {
    if (fc < fd) {
      hi = d, d = c, fd = fc, c = hi - gr * (hi - lo), fc = period_at(c);
    } else {
      lo = c, c = d, fc = fd, d = lo + gr * (hi - lo), fd = period_at(d);
    }
  }
  const double tmin = std::min(fc, fd);
  EXPECT_LE(tmin, 1.8036720655626510 + 1e-12);
  EXPECT_GT(tmin, 1.8036720655626510 - 1e-6);
  // An NRHO-like member: perilune ~4,300 km, well inside the lunar region of the family.
  const HaloMember m = only(1, HaloFamily::kNorthern, HaloParameter::kX0, c);
  EXPECT_LT(kJpl.length_to_km(m.perilune), 5000.0);
}

// ---------------------------------------------------------------------------------------------
// Physical invariants over whole families.

TEST_F(HaloFamilies, FamiliesSpanBifurcationToLunarSurface) {
  const double r_moon = cr3bp::kJplMoonRadiusKm / cr3bp::kJplEarthMoonLU;
  for (int which : {1, 2}) {
    for (const HaloFamily fm : {HaloFamily::kNorthern, HaloFamily::kSouthern}) {
      const auto& f = fam(which, fm);
      ASSERT_GE(f.size(), 20u);
      EXPECT_LE(f.size(), 80u);  // modest step count
      // Member 0 is the planar bifurcation orbit; the last one is at the lunar surface.
      EXPECT_EQ(f.front().orbit.x0(2), 0.0);
      EXPECT_GE(f.back().perilune, r_moon);
      EXPECT_LT(f.back().perilune, 1.02 * r_moon) << "L" << which;
      const double xl = cr3bp::lagrange_point(which, kMu)(0);
      // Start crossing: Earth side of L1, far side of L2 at the bifurcation.
      if (which == 1) {
        EXPECT_LT(f.front().orbit.x0(0), xl);
      } else {
        EXPECT_GT(f.front().orbit.x0(0), xl);
      }
      for (std::size_t i = 1; i < f.size(); ++i) {
        const HaloMember& m = f[i];
        // Family sign: z0 is the largest excursion, of the family's sign.
        const double sign = fm == HaloFamily::kNorthern ? 1.0 : -1.0;
        EXPECT_GT(sign * m.orbit.x0(2), 0.0);
        EXPECT_NEAR(std::abs(m.orbit.x0(2)), m.az, 1e-6 * m.az + 1e-12) << "L" << which << " " << i;
        // Ordered from the bifurcation outward: arclength grows, the orbit approaches the Moon.
        EXPECT_GT(m.arclength, f[i - 1].arclength);
        EXPECT_LT(m.perilune, f[i - 1].perilune) << "L" << which << " " << i;
        // Corrected symmetric periodic orbit (half-period residual vx = vz = 0 at y = 0).
        EXPECT_LT(m.orbit.residual, 1e-10);
        // Mirror image of the other family.
        const HaloMember& o = fam(
            which, fm == HaloFamily::kNorthern ? HaloFamily::kSouthern : HaloFamily::kNorthern)[i];
        EXPECT_EQ(o.orbit.x0(2), -m.orbit.x0(2));
        EXPECT_EQ(o.orbit.period, m.orbit.period);
      }
    }
  }
}

TEST_F(HaloFamilies, MembersArePeriodicAndConserveJacobi) {
  for (int which : {1, 2}) {
    const auto& f = fam(which, HaloFamily::kSouthern);
    for (std::size_t i = 0; i < f.size(); i += 3) {
      const PeriodicOrbit& o = f[i].orbit;
      // Closure after one full period (errors of the 1e-10 corrector grow by up to ~|lambda|).
      EXPECT_LT(closure_error(o), 1e-7) << "L" << which << " member " << i;
      EXPECT_LT(cr3bp_test::jacobi_drift(o), 1e-11);
      // az and perilune against a finely sampled propagation (h <= 1e-4 TU: the sampled
      // extrema are within ~1e-6 LU of the true ones and never beyond them, up to the ~1e-10
      // differences between this propagation and the continuation's looser one).
      auto fine = cr3bp::CorrectionOptions{}.integ;
      fine.dense = true;
      fine.h_max = 1e-4;
      double zmax = 0.0, rmin = 1e9;
      for (const auto& s : cr3bp::propagate(o.x0, 0.0, o.period, kMu, fine).states) {
        zmax = std::max(zmax, std::abs(s(2)));
        rmin = std::min(rmin, (s.head<3>() - cr3bp::Vec3(1.0 - kMu, 0.0, 0.0)).norm());
      }
      EXPECT_GE(f[i].az, zmax - 1e-9);
      EXPECT_LT(f[i].az, zmax + 1e-6);
      EXPECT_LE(f[i].perilune, rmin + 1e-9) << "L" << which << " member " << i;
      EXPECT_GT(f[i].perilune, rmin - 5e-6) << "L" << which << " member " << i;
      // x-z symmetry: the state at T/2 is on the plane (y = vx = vz = 0).
      const auto h =
          cr3bp::propagate(o.x0, 0.0, 0.5 * o.period, kMu, cr3bp::CorrectionOptions{}.integ);
      EXPECT_LT(std::abs(h.x(1)) + std::abs(h.x(3)) + std::abs(h.x(5)), 1e-8);
    }
  }
}

TEST_F(HaloFamilies, JacobiConstantAlongTheFamilies) {
  // C is largest at the bifurcation (3.1743 L1, 3.1521 L2) but not monotonic along either
  // family: L2 falls to a single minimum (~3.0156, where z0 is largest) and rises again towards
  // the Moon; L1 falls to a minimum (~2.998, in its stable band), rises to a maximum (~3.004)
  // and falls again at the lunar surface. Count the turning points.
  for (int which : {1, 2}) {
    const auto& f = fam(which, HaloFamily::kNorthern);
    const double c0 = f.front().orbit.jacobi;
    EXPECT_NEAR(c0, which == 1 ? 3.17435 : 3.15212, 1e-5);
    int turns = 0;
    for (std::size_t i = 1; i < f.size(); ++i) {
      EXPECT_LT(f[i].orbit.jacobi, c0);
      if (i >= 2 && (f[i].orbit.jacobi - f[i - 1].orbit.jacobi) *
                            (f[i - 1].orbit.jacobi - f[i - 2].orbit.jacobi) <
                        0.0)
        ++turns;
    }
    EXPECT_EQ(turns, which == 1 ? 2 : 1) << "L" << which;
    // Strictly decreasing from the bifurcation over the first part of the family.
    for (std::size_t i = 1; i < f.size() / 2; ++i)
      EXPECT_LT(f[i].orbit.jacobi, f[i - 1].orbit.jacobi);
  }
}

TEST_F(HaloFamilies, BifurcatesFromPlanarLyapunovWhereVerticalIndexCrossesOne) {
  // Member 0 is a planar Lyapunov orbit at which the out-of-plane stability index
  // (M_zz + M_vzvz) / 2 of the Lyapunov family crosses 1 (the halo bifurcation).
  for (int which : {1, 2}) {
    const PeriodicOrbit& b = fam(which, HaloFamily::kNorthern).front().orbit;
    EXPECT_EQ(b.x0(2), 0.0);
    const PeriodicOrbit again = cr3bp::correct_lyapunov(b.x0(0), b.x0(4), b.period, kMu);
    EXPECT_NEAR(again.x0(4), b.x0(4), 1e-10);
    auto vertical_index = [](const PeriodicOrbit& o) {
      const auto mon = cr3bp::monodromy(o, kMu);
      return 0.5 * (mon.monodromy(2, 2) + mon.monodromy(5, 5));
    };
    EXPECT_NEAR(vertical_index(b), 1.0, 1e-6);
    // Neighbouring Lyapunov orbits, x0 -> x0 +- 2e-3 by natural-parameter continuation.
    auto lyapunov_at = [&](double dx) {
      PeriodicOrbit o = b, prev = b;
      for (int k = 1; k <= 8; ++k) {
        const double vy = k == 1 ? o.x0(4) : 2.0 * o.x0(4) - prev.x0(4);
        prev = o;
        o = cr3bp::correct_lyapunov(b.x0(0) + dx * k / 8.0, vy, o.period, kMu);
      }
      return o;
    };
    const double before = vertical_index(lyapunov_at(-2e-3)) - 1.0;
    const double after = vertical_index(lyapunov_at(2e-3)) - 1.0;
    EXPECT_LT(before * after, 0.0) << "L" << which;
    EXPECT_GT(std::abs(before), 1e-4);
  }
}

TEST_F(HaloFamilies, StabilityIndicesAgreeWithMonodromyAndBreakwellBrown) {
  for (int which : {1, 2}) {
    const auto& f = fam(which, HaloFamily::kNorthern);
    // Half-period formula vs the full-period monodromy of monodromy().
    for (std::size_t i : {std::size_t{1}, f.size() / 2, f.size() - 1}) {
      const auto mon = cr3bp::monodromy(f[i].orbit, kMu);
      double lmax = 0.0;
      for (int k = 0; k < 6; ++k)
        if (std::abs(mon.eigenvalues(k) - 1.0) > 1e-3)
          lmax = std::max(lmax, std::abs(mon.eigenvalues(k)));
      const double nu = lmax > 1.0 + 1e-6 ? 0.5 * (lmax + 1.0 / lmax) : 1.0;
      EXPECT_NEAR(f[i].stability_index, nu, 1e-5 * nu) << "L" << which << " " << i;
      // The two Broucke indices: trace of M = 2 + 2 (nu_1 + nu_2).
      EXPECT_NEAR(mon.monodromy.trace(), 2.0 + 2.0 * (f[i].broucke[0] + f[i].broucke[1]),
                  1e-5 * nu);
    }
    // [BB79]: strongly unstable next to the bifurcation, a band of stable orbits roughly
    // halfway to the Moon; for L2 stable again just before the lunar surface.
    EXPECT_GT(f[1].stability_index, which == 1 ? 1000.0 : 500.0);
    std::size_t first_stable = f.size();
    for (std::size_t i = 0; i < f.size(); ++i) {
      if (f[i].stability_index <= 1.0 + 1e-6) {
        first_stable = i;
        break;
      }
    }
    ASSERT_LT(first_stable, f.size()) << "L" << which << ": no stable member";
    const double rp_km = kJpl.length_to_km(f[first_stable].perilune);
    EXPECT_GT(rp_km, 10000.0);  // "roughly halfway": perilune ~15,000-20,000 km
    EXPECT_LT(rp_km, 25000.0);
    if (which == 2) {
      EXPECT_LE(f.back().stability_index, 1.0 + 1e-6);
    } else {
      EXPECT_GT(f.back().stability_index, 2.0);  // L1's second stable band is below the surface
    }
  }
}

// ---------------------------------------------------------------------------------------------
// Targeted members: halo_with_jacobi over the whole range, halos_with, amplitude/perilune.

TEST_F(HaloFamilies, HaloWithJacobiWorksOverTheWholeRange) {
  // Values where the earlier implementation threw ("final Newton solve failed", "Jacobi
  // constant turned away from the target") now succeed and equal the first bracket of the
  // family; the L2 value 3.04 has two members (C has a minimum), the first is returned.
  struct Case {
    int which;
    double c;
  };
  for (const Case cs : {Case{1, 3.0275}, Case{1, 3.025}, Case{1, 2.99}, Case{1, 2.98},
                        Case{2, 3.04}, Case{2, 3.0160}}) {
    const PeriodicOrbit o = cr3bp::halo_with_jacobi(cs.which, HaloFamily::kSouthern, cs.c, kMu);
    EXPECT_NEAR(o.jacobi, cs.c, 1e-12);
    EXPECT_NEAR(cr3bp::jacobi(o.x0, kMu), cs.c, 1e-12);
    EXPECT_LT(o.residual, 1e-12);
    EXPECT_LT(o.x0(2), 0.0);
    EXPECT_LT(closure_error(o), 1e-8);
    const auto all =
        cr3bp::halos_with(cs.which, HaloFamily::kSouthern, HaloParameter::kJacobi, cs.c, kMu);
    ASSERT_FALSE(all.empty());
    EXPECT_LT((all.front().orbit.x0 - o.x0).norm(), 1e-9) << cs.which << " " << cs.c;
    if (cs.which == 2) {
      EXPECT_EQ(all.size(), 2u);
      if (all.size() == 2) {
        EXPECT_LT(all[1].perilune, all[0].perilune);
      }
    }
  }
  // Below the L2 family's minimum (~3.0156) there is no L2 halo before the lunar surface.
  EXPECT_THROW(cr3bp::halo_with_jacobi(2, HaloFamily::kNorthern, 3.0, kMu), cr3bp::CorrectionError);
}

TEST(HaloFamilyConvention, RichardsonGuessStartsOnTheFamilyStartCrossing) {
  // The Richardson guess of a northern halo, corrected with z0 fixed, is the northern family
  // member with that z0, at the same (start) crossing: Earth side of L1, far side of L2.
  const double az = kJpl.length_to_nd(8000.0);
  for (int which : {1, 2}) {
    const PeriodicOrbit g = cr3bp::halo_richardson_guess(which, az, HaloFamily::kNorthern, kMu);
    const PeriodicOrbit h = cr3bp::correct_halo(g.x0, g.period, kMu);
    EXPECT_GT(h.x0(2), 0.0);
    const double xl = cr3bp::lagrange_point(which, kMu)(0);
    EXPECT_GT((which == 1 ? -1.0 : 1.0) * (h.x0(0) - xl), 0.0) << "L" << which;
    const HaloMember m = only(which, HaloFamily::kNorthern, HaloParameter::kZ0, h.x0(2));
    EXPECT_LT((m.orbit.x0 - h.x0).norm(), 1e-9) << "L" << which;
    EXPECT_NEAR(m.az, h.x0(2), 1e-9);  // the largest excursion, at z > 0
  }
}

TEST_F(HaloFamilies, TargetedMembersMatchTheFamily) {
  const auto& f = fam(2, HaloFamily::kSouthern);
  for (std::size_t i : {std::size_t{5}, f.size() / 2, f.size() - 3}) {
    const HaloMember& ref = f[i];
    // By perilune (monotonic along the family): the same orbit as the continued member.
    const HaloMember p = cr3bp::halo_with_perilune(2, HaloFamily::kSouthern, ref.perilune, kMu);
    EXPECT_NEAR(p.perilune, ref.perilune, 1e-11);
    EXPECT_LT((p.orbit.x0 - ref.orbit.x0).norm(), 1e-8) << i;
    EXPECT_NEAR(p.orbit.period, ref.orbit.period, 1e-8);
    // By period: T falls monotonically along the L2 family, so exactly one member.
    const auto t =
        cr3bp::halos_with(2, HaloFamily::kSouthern, HaloParameter::kPeriod, ref.orbit.period, kMu);
    ASSERT_EQ(t.size(), 1u);
    EXPECT_LT((t[0].orbit.x0 - ref.orbit.x0).norm(), 1e-8) << i;
  }
  // By amplitude: Az = 30,000 km exists on the near-bifurcation part of the L1 family.
  const double az = kJpl.length_to_nd(30000.0);
  const HaloMember a = cr3bp::halo_with_amplitude(1, HaloFamily::kNorthern, az, kMu);
  EXPECT_NEAR(a.az, az, 1e-11);
  EXPECT_NEAR(a.orbit.x0(2), az, 1e-9);  // the start crossing has the largest |z|
  EXPECT_GT(a.orbit.jacobi, 3.1);
  // describe_halo of the returned orbit reproduces its quantities.
  const HaloMember d = cr3bp::describe_halo(a.orbit, kMu);
  EXPECT_NEAR(d.az, a.az, 1e-10);
  EXPECT_NEAR(d.perilune, a.perilune, 1e-10);
  EXPECT_NEAR(d.stability_index, a.stability_index, 1e-6 * a.stability_index);
  // No halo is that far below the Moon's surface.
  EXPECT_THROW(cr3bp::halo_with_perilune(2, HaloFamily::kSouthern, kJpl.length_to_nd(1000.0), kMu),
               cr3bp::CorrectionError);
}

}  // namespace

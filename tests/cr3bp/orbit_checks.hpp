// Checks shared by the periodic-orbit tests: closure after one period and the Jacobi constant's
// drift along the orbit (Earth-Moon mass ratio).
#pragma once

#include <algorithm>
#include <cmath>

#include "cr3bp/cr3bp.hpp"

namespace cr3bp_test {

/// |x(T) - x(0)| after one period, with the corrector's integration options.
inline double closure_error(const cr3bp::PeriodicOrbit& o) {
  const auto r =
      cr3bp::propagate(o.x0, 0.0, o.period, cr3bp::kEarthMoonMu, cr3bp::CorrectionOptions{}.integ);
  return (r.x - o.x0).norm();
}

/// The largest |C(x(t)) - C| over a dense propagation of one period.
inline double jacobi_drift(const cr3bp::PeriodicOrbit& o) {
  auto opt = cr3bp::CorrectionOptions{}.integ;
  opt.dense = true;
  const auto r = cr3bp::propagate(o.x0, 0.0, o.period, cr3bp::kEarthMoonMu, opt);
  double worst = 0.0;
  for (const auto& s : r.states)
    worst = std::max(worst, std::abs(cr3bp::jacobi(s, cr3bp::kEarthMoonMu) - o.jacobi));
  return worst;
}

}  // namespace cr3bp_test

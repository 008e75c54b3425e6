#include "diffusolve/verify.hpp"

#include <algorithm>
#include <cmath>

namespace ds {

Verification verify(const Task& task, const Vec& y, const Vec& x, const VerifyOptions& opts) {
  Verification v;
  if (x.size() != task.num_variables()) return v;
  v.finite = x.allFinite();
  const Vec& lo = task.lower_bounds();
  const Vec& hi = task.upper_bounds();
  v.in_bounds = true;
  for (int i = 0; i < x.size(); ++i) {
    const double slack = opts.bound_tol * std::max(1.0, hi[i] - lo[i]);
    const double over = std::max(lo[i] - x[i], x[i] - hi[i]);
    v.max_bound_violation = std::max(v.max_bound_violation, std::max(0.0, over));
    if (over > slack) v.in_bounds = false;
  }
  if (!v.finite) {
    v.max_violation = v.violation = INFINITY;
    return v;
  }
  Vec g, h;
  task.constraints(x, y, g, h);
  v.objective = task.objective(x, y);
  bool values_finite = std::isfinite(v.objective);
  for (int i = 0; i < g.size(); ++i) {
    values_finite = values_finite && std::isfinite(g[i]);
    const double gp = std::max(g[i], 0.0);
    v.violation += gp;
    v.max_violation = std::max(v.max_violation, gp);
  }
  for (int j = 0; j < h.size(); ++j) {
    values_finite = values_finite && std::isfinite(h[j]);
    v.violation += std::abs(h[j]);
    v.max_violation = std::max(v.max_violation, std::abs(h[j]));
  }
  if (!values_finite) {
    v.finite = false;
    v.max_violation = v.violation = INFINITY;
  }
  v.feasible = v.finite && v.in_bounds && v.max_violation <= opts.constraint_tol;
  return v;
}

}  // namespace ds

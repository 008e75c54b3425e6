// diffusolve/verify.hpp — core's own check of a point, independent of any solver.
//
// A solve counts as "locally optimal and feasible" only when the solver reports convergence
// (SolveStatus::kConverged) AND verify() finds the point feasible:
//   - every x_i within [lower_i - bound_tol * range_i, upper_i + bound_tol * range_i],
//   - max(max_i g_i, max_j |h_j|) <= constraint_tol  (absolute, in the task's units),
//   - every value finite.
// Defaults: constraint_tol = 1e-5, bound_tol = 1e-8 (relative to each variable's range).
//
// Example:
//   ds::Verification v = ds::verify(task, y, result.x);
//   bool success = result.status == ds::SolveStatus::kConverged && v.feasible;
#pragma once

#include "diffusolve/task.hpp"

namespace ds {

/// The feasibility tolerance of verification (VerifyOptions::constraint_tol) wherever none is
/// given: dsrun's --feas-tol, RunSettings, CollectSettings and sweeps default to it.
inline constexpr double kDefaultFeasTol = 1e-5;

struct VerifyOptions {
  double constraint_tol = kDefaultFeasTol;
  double bound_tol = 1e-8;
};

struct Verification {
  bool finite = false;
  bool in_bounds = false;
  bool feasible = false;       ///< finite && in_bounds && max_violation <= constraint_tol
  double max_violation = 0.0;  ///< max(max g+, max |h|)
  double violation = 0.0;      ///< V = sum max(g, 0) + sum |h| (the paper's raw violation)
  double max_bound_violation = 0.0;
  double objective = 0.0;
};

Verification verify(const Task& task, const Vec& y, const Vec& x, const VerifyOptions& opts = {});

/// True when the solve counts as a verified local optimum.
inline bool is_success(SolveStatus s, const Verification& v) {
  return s == SolveStatus::kConverged && v.feasible;
}

}  // namespace ds

// diffusolve/projection.hpp — sampling-time projection of a guess towards feasibility:
// a few Gauss-Newton steps on the violated constraints, each the minimum-norm correction
//   dx = -A^T (A A^T + mu I)^-1 r,   r = [h(x); g_i(x) for the violated g_i > 0], A their Jacobian
// rows (the task's exact constraint_jacobian), the step halved until the raw violation V = sum
// max(g, 0) + sum |h| decreases (at most 8 halvings; none decreasing ends the projection), the
// point clipped to the task's box after each step. The objective plays no part: a guess is moved
// only as far as its violation asks. The generators' option `project` (dm, cdm, nearest).
//
// Example (option project=3 of dm, cdm and nearest does this to every guess):
//   ds::Vec x = guess;
//   ds::ProjectionResult p = ds::project_towards_feasibility(task, y, x, 3);
//   // p.violation_before >= p.violation_after; x is the projected guess
#pragma once

#include "diffusolve/options.hpp"
#include "diffusolve/task.hpp"

namespace ds {

struct ProjectionResult {
  int steps = 0;                  ///< steps accepted
  double violation_before = 0.0;  ///< raw V at the guess
  double violation_after = 0.0;   ///< ... at the projected point (<= before)
};

/// Moves x (size n, inside or outside the box) by at most `steps` Gauss-Newton steps towards
/// h = 0 and g <= 0 at condition y, stopping early when V <= `tol`. A non-finite V or Jacobian
/// leaves x where it is (clipped to the box).
ProjectionResult project_towards_feasibility(const Task& task, const Vec& y, Vec& x, int steps,
                                             double tol = 1e-9);

/// Every row of `rows` (guesses for condition y, count x n) projected by `steps` steps.
void project_rows(const Task& task, const Vec& y, Mat& rows, int steps);

/// The generators' option "project" (int, default 0: none): the steps of project_rows.
OptionSpec projection_option();

}  // namespace ds

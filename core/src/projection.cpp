// Gauss-Newton projection of a guess towards feasibility (see projection.hpp).
#include "diffusolve/projection.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <vector>

namespace ds {
namespace {

/// Raw V = sum max(g, 0) + sum |h| (core's verify() sums the same), +inf when not finite.
double raw_violation(const Vec& g, const Vec& h) {
  double v = 0.0;
  for (Eigen::Index i = 0; i < g.size(); ++i) v += std::max(0.0, g[i]);
  for (Eigen::Index i = 0; i < h.size(); ++i) v += std::abs(h[i]);
  return std::isfinite(v) ? v : INFINITY;
}

}  // namespace

ProjectionResult project_towards_feasibility(const Task& task, const Vec& y, Vec& x, int steps,
                                             double tol) {
  const Vec lo = task.lower_bounds(), hi = task.upper_bounds();
  x = x.cwiseMax(lo).cwiseMin(hi);
  ProjectionResult res;
  Vec g, h;
  RowMat jac;
  task.constraint_jacobian(x, y, g, h, jac);
  double v = raw_violation(g, h);
  res.violation_before = res.violation_after = v;
  for (int s = 0; s < steps && std::isfinite(v) && v > tol && jac.allFinite(); ++s) {
    // The rows to move: every equality, and the violated inequalities.
    std::vector<Eigen::Index> rows;
    std::vector<double> r;
    for (Eigen::Index i = 0; i < g.size(); ++i)
      if (g[i] > 0) {
        rows.push_back(i);
        r.push_back(g[i]);
      }
    for (Eigen::Index j = 0; j < h.size(); ++j) {
      rows.push_back(g.size() + j);
      r.push_back(h[j]);
    }
    RowMat a(static_cast<Eigen::Index>(rows.size()), x.size());
    Vec rv(static_cast<Eigen::Index>(rows.size()));
    for (std::size_t i = 0; i < rows.size(); ++i) {
      a.row(static_cast<Eigen::Index>(i)) = jac.row(rows[i]);
      rv[static_cast<Eigen::Index>(i)] = r[i];
    }
    // Variables at a bound that the step pushes outward are held there (their columns
    // dropped) and the step solved again: a few passes; others are clipped after the step.
    Vec dx = Vec::Zero(x.size());
    std::vector<bool> held(static_cast<std::size_t>(x.size()), false);
    for (int pass = 0; pass < 4; ++pass) {
      RowMat ah = a;
      for (Eigen::Index c = 0; c < x.size(); ++c)
        if (held[static_cast<std::size_t>(c)]) ah.col(c).setZero();
      Mat aat = ah * ah.transpose();
      // A small Levenberg-Marquardt term keeps dependent or vanishing rows solvable.
      const double mu = 1e-10 * std::max(1.0, aat.diagonal().maxCoeff());
      aat.diagonal().array() += mu;
      dx = -ah.transpose() * aat.ldlt().solve(rv);
      bool more = false;
      for (Eigen::Index c = 0; c < x.size(); ++c) {
        const bool out = (x[c] + dx[c] > hi[c] && x[c] >= hi[c] - 1e-12 * (hi[c] - lo[c])) ||
                         (x[c] + dx[c] < lo[c] && x[c] <= lo[c] + 1e-12 * (hi[c] - lo[c]));
        if (out && !held[static_cast<std::size_t>(c)]) {
          held[static_cast<std::size_t>(c)] = true;
          more = true;
        }
      }
      if (!more) break;
    }
    if (!dx.allFinite()) break;
    bool accepted = false;
    for (double t = 1.0; t > 1.0 / 512; t *= 0.5) {
      Vec xn = (x + t * dx).cwiseMax(lo).cwiseMin(hi);
      Vec gn, hn;
      task.constraints(xn, y, gn, hn);
      const double vn = raw_violation(gn, hn);
      if (vn < v) {
        x = std::move(xn);
        v = vn;
        accepted = true;
        break;
      }
    }
    if (!accepted) break;
    ++res.steps;
    res.violation_after = v;
    if (s + 1 < steps && v > tol) task.constraint_jacobian(x, y, g, h, jac);
  }
  return res;
}

void project_rows(const Task& task, const Vec& y, Mat& rows, int steps) {
  if (steps <= 0) return;
  for (Eigen::Index r = 0; r < rows.rows(); ++r) {
    Vec x = rows.row(r).transpose();
    project_towards_feasibility(task, y, x, steps);
    rows.row(r) = x.transpose();
  }
}

OptionSpec projection_option() {
  return {"project",
          OptionType::kInt,
          "0",
          "Gauss-Newton steps that move each guess towards h = 0 and the violated g <= 0 (the "
          "minimum-norm correction with the task's exact Jacobian, halved until the raw "
          "violation decreases, clipped to the box: diffusolve/projection.hpp), counted in the "
          "sampling time; 0: none",
          {},
          0,
          100};
}

}  // namespace ds

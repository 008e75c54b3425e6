// Shared helpers of the test binaries (paths come from test_env.cpp's environment defaults).
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <string>
#include <utility>
#include <vector>

#include "diffusolve/task.hpp"

namespace ds::test {

/// $DS_PLUGIN_DIR/file: a plugin of this build (build/plugins).
inline std::string plugin_path(const std::string& file) {
  const char* dir = std::getenv("DS_PLUGIN_DIR");
  return std::string(dir != nullptr ? dir : "plugins") + "/" + file;
}

/// $DS_TEST_PLUGIN_DIR/file: a test-only plugin (build/tests/plugins).
inline std::string test_plugin_path(const std::string& file) {
  const char* dir = std::getenv("DS_TEST_PLUGIN_DIR");
  return std::string(dir != nullptr ? dir : "tests/plugins") + "/" + file;
}

/// A point drawn uniformly in the task's box.
inline Vec random_point(const Task& task, Rng& rng) {
  Vec x(task.num_variables());
  for (int i = 0; i < x.size(); ++i)
    x[i] = rng.uniform(task.lower_bounds()[i], task.upper_bounds()[i]);
  return x;
}

/// The sparse Jacobian at (x, y) against the dense one: the same g and h, and every value equal
/// to its dense entry, bit for bit (at most 5 failures reported). Returns the sparse values.
inline Vec expect_sparse_jacobian_equals_dense(const Task& t, const Vec& x, const Vec& y) {
  const std::vector<std::pair<int, int>> nz = t.jacobian_sparsity();
  Vec g, h, g2, h2, v;
  RowMat jac;
  t.constraint_jacobian_values(x, y, g, h, v);
  t.constraint_jacobian(x, y, g2, h2, jac);
  EXPECT_EQ(v.size(), static_cast<Eigen::Index>(nz.size()));
  EXPECT_EQ(g, g2);
  EXPECT_EQ(h, h2);
  int bad = 0;
  for (std::size_t k = 0; k < nz.size() && static_cast<Eigen::Index>(k) < v.size(); ++k)
    if (v[k] != jac(nz[k].first, nz[k].second) && ++bad <= 5)
      ADD_FAILURE() << "sparse Jacobian entry (" << nz[k].first << ", " << nz[k].second
                    << ") = " << v[k] << ", dense " << jac(nz[k].first, nz[k].second);
  EXPECT_EQ(bad, 0);
  return v;
}

/// The exact Jacobian jac of c = [g; h] at (x, y) against central finite differences, entry by
/// entry, with step 1e-6 max(1, |x_i|). c holds the constraint values at x: its rows are the ones
/// checked. Entry (r, i) fails when |jac - fd| > tol = 1e-5 (1 + |jac|) + 1e-13 (1 + |c_r|) / step
/// (truncation, then round-off of the quotient); on_fail(r, i, fd) is called for each failure.
/// Returns the worst |jac - fd| / tol (<= 1: all pass).
/// Example: EXPECT_LE(ds::test::jacobian_fd_ratio(t, x, y, jac, g, [](int, int, double) {}), 1.0);
template <class OnFail>
double jacobian_fd_ratio(const Task& t, const Vec& x, const Vec& y, const RowMat& jac, const Vec& c,
                         OnFail&& on_fail) {
  const int mi = t.num_inequalities();
  double worst = 0.0;
  for (int i = 0; i < x.size(); ++i) {
    const double step = 1e-6 * std::max(1.0, std::abs(x[i]));
    Vec xp = x, xm = x, gp, hp, gm, hm;
    xp[i] += step;
    xm[i] -= step;
    t.constraints(xp, y, gp, hp);
    t.constraints(xm, y, gm, hm);
    for (int r = 0; r < c.size(); ++r) {
      const double cp = r < mi ? gp[r] : hp[r - mi], cm = r < mi ? gm[r] : hm[r - mi];
      const double fd = (cp - cm) / (2 * step);
      const double tol = 1e-5 * (1 + std::abs(jac(r, i))) + 1e-13 * (1 + std::abs(c[r])) / step;
      const double err = std::abs(jac(r, i) - fd);
      worst = std::max(worst, err / tol);
      if (err > tol) on_fail(r, i, fd);
    }
  }
  return worst;
}

}  // namespace ds::test

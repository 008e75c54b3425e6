// Shared helpers of the test binaries (paths come from test_env.cpp's environment defaults).
#pragma once

#include <gtest/gtest.h>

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

}  // namespace ds::test

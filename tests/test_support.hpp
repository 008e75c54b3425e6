// Shared helpers of the test binaries (paths come from test_env.cpp's environment defaults).
#pragma once

#include <cstdlib>
#include <string>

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

}  // namespace ds::test

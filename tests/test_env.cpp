// Linked into every test binary: points the tests at this build's plugin directories (unless the
// environment already says otherwise), so test binaries also run outside ctest.
#include <cstdlib>

namespace {
struct TestEnvironment {
  TestEnvironment() {
    ::setenv("DS_PLUGIN_DIR", DS_TEST_DEFAULT_PLUGIN_DIR, 0);
    ::setenv("DS_TEST_PLUGIN_DIR", DS_TEST_DEFAULT_TEST_PLUGIN_DIR, 0);
    ::setenv("DS_BUILD_DIR", DS_TEST_DEFAULT_BUILD_DIR, 0);
    ::setenv("DS_SOURCE_DIR", DS_TEST_DEFAULT_SOURCE_DIR, 0);
  }
} const test_environment;
}  // namespace

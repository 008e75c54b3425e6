// Linked into every test binary: points the tests at this build's plugin directories (unless the
// environment already says otherwise), so test binaries also run outside ctest. Like dsrun, it
// keeps OpenBLAS (loaded later, with a solver or LibTorch plugin) to one thread: ctest runs two
// tests at once, and OpenBLAS's spinning threads beside other busy processes made a LibTorch
// test 12x slower here (80 s against 6.6 s).
#include <cstdlib>

namespace {
struct TestEnvironment {
  TestEnvironment() {
    ::setenv("DS_PLUGIN_DIR", DS_TEST_DEFAULT_PLUGIN_DIR, 0);
    ::setenv("DS_TEST_PLUGIN_DIR", DS_TEST_DEFAULT_TEST_PLUGIN_DIR, 0);
    ::setenv("DS_BUILD_DIR", DS_TEST_DEFAULT_BUILD_DIR, 0);
    ::setenv("DS_SOURCE_DIR", DS_TEST_DEFAULT_SOURCE_DIR, 0);
    ::setenv("OPENBLAS_NUM_THREADS", "1", 0);
  }
} const test_environment;
}  // namespace

// Test-only: a shared library without the diffusolve entry symbol.
extern "C" __attribute__((visibility("default"))) int some_other_function() {
  return 42;
}

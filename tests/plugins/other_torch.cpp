// A LibTorch companion from another build: the plugin ABI version agrees, its guard names
// another LibTorch. The loader must refuse it by that guard before it creates anything.
// Needs no LibTorch itself: it only has the companion's entry points.
#include <cstddef>
#include <cstdint>
#include <cstdio>

#include "diffusolve/plugin.hpp"

extern "C" __attribute__((visibility("default"))) std::uint32_t diffusolve_torch_abi() {
  return DS_PLUGIN_ABI_VERSION;
}
extern "C" __attribute__((visibility("default"))) const char* diffusolve_torch_abi_guard() {
  return DS_PLUGIN_ABI_GUARD ";torch=0.1.0";
}
extern "C" __attribute__((visibility("default"))) void* diffusolve_torch_task(char* error,
                                                                              std::size_t size) {
  std::snprintf(error, size, "created although its ABI guard differs");
  return nullptr;
}

// Test-only: a plugin that claims another ABI version.
#include "diffusolve/plugin.hpp"

extern "C" __attribute__((visibility("default"))) int diffusolve_plugin(ds_plugin_info* info) {
  info->abi_version = DS_PLUGIN_ABI_VERSION + 41;
  info->kind = DS_PLUGIN_TASK;
  info->name = "bad_abi";
  info->description = "built against another ABI";
  info->create = nullptr;
  info->destroy = nullptr;
  return 0;
}

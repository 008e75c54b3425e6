#include "diffusolve/learn/torch_loader.hpp"

#include <dlfcn.h>
#include <unistd.h>

#include "diffusolve/loader.hpp"

namespace ds {

std::string torch_companion_path(const std::string& task_plugin_path) {
  const std::string suffix = ".so";
  if (task_plugin_path.size() > suffix.size() &&
      task_plugin_path.compare(task_plugin_path.size() - suffix.size(), suffix.size(), suffix) == 0)
    return task_plugin_path.substr(0, task_plugin_path.size() - suffix.size()) + ".torch.so";
  return task_plugin_path + ".torch.so";
}

std::shared_ptr<TorchTask> load_torch_task(const std::string& task_plugin_path) {
  const std::string path = torch_companion_path(task_plugin_path);
  if (::access(path.c_str(), R_OK) != 0)
    throw PluginError(PluginErrorCode::kNotFound,
                      "no LibTorch companion " + path + " for task plugin " + task_plugin_path +
                          " (build the task with diffusolve_add_plugin(... KIND task TORCH) and "
                          "LibTorch installed; its constraints must be generic templates)");
  check_plugin_file_safety(path);
  ::dlerror();
  void* h = ::dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL | RTLD_NODELETE);
  if (h == nullptr) {
    const char* err = ::dlerror();
    throw PluginError(PluginErrorCode::kNotLoadable,
                      "cannot load LibTorch companion " + path + ": " + (err ? err : "dlopen"));
  }
  using AbiFn = std::uint32_t (*)();
  using CreateFn = TorchTask* (*)(char*, std::size_t);
  auto abi = reinterpret_cast<AbiFn>(::dlsym(h, "diffusolve_torch_abi"));
  auto create = reinterpret_cast<CreateFn>(::dlsym(h, "diffusolve_torch_task"));
  if (abi == nullptr || create == nullptr)
    throw PluginError(PluginErrorCode::kNoEntry,
                      path + " has no diffusolve_torch_task entry point (not a task companion)");
  if (abi() != DS_PLUGIN_ABI_VERSION)
    throw PluginError(PluginErrorCode::kAbiMismatch,
                      path + " was built for ABI version " + std::to_string(abi()) +
                          ", this diffusolve has " + std::to_string(DS_PLUGIN_ABI_VERSION) +
                          "; rebuild it");
  using GuardFn = const char* (*)();
  auto guard = reinterpret_cast<GuardFn>(::dlsym(h, "diffusolve_torch_abi_guard"));
  const std::string theirs = guard != nullptr && guard() != nullptr ? guard() : "";
  const std::string ours = DS_TORCH_ABI_GUARD;
  if (theirs != ours)
    throw PluginError(PluginErrorCode::kAbiMismatch,
                      "LibTorch companion " + path +
                          " was built against other diffusolve headers, another toolchain or "
                          "another LibTorch: " +
                          abi_guard_differences(theirs, ours) + "; rebuild it");
  char err[512] = {0};
  TorchTask* t = create(err, sizeof err);
  if (t == nullptr)
    throw PluginError(PluginErrorCode::kCreateFailed,
                      "LibTorch companion " + path + " failed to create its task: " + err);
  return std::shared_ptr<TorchTask>(t);
}

}  // namespace ds

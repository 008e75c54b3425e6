// diffusolve/learn/torch_loader.hpp — loads a task plugin's LibTorch companion.
//
// The companion of plugins/libtwo_car.so is plugins/libtwo_car.torch.so (built by
// diffusolve_add_plugin(... TORCH)); it evaluates the task's own constraint templates on batched
// tensors (diffusolve/torch_task.hpp). The same checks as for plugins apply (ABI version, file
// ownership and permissions).
//
// Example:
//   std::shared_ptr<ds::TorchTask> tt = ds::load_torch_task(task_plugin_path);
//   tt->task().set_option("substeps", "2");
//   torch::Tensor v = tt->violation(x, y);
#pragma once

#include <memory>
#include <string>

#include "diffusolve/torch_task.hpp"

namespace ds {

/// Companion file of a task plugin file: ".../libNAME.so" -> ".../libNAME.torch.so".
std::string torch_companion_path(const std::string& task_plugin_path);

/// Loads the companion of the task plugin at `task_plugin_path` (an existing .so path). Throws
/// PluginError naming the file when it is missing (with the CMake line that builds it), cannot
/// be loaded, or has another ABI version.
std::shared_ptr<TorchTask> load_torch_task(const std::string& task_plugin_path);

}  // namespace ds

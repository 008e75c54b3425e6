// diffusolve/loader.hpp — finds, checks and loads plugins.
//
// A plugin is named either by path (anything containing '/', e.g. `plugins/libtwo_car.so` or
// `./libmine.so`, resolved against the current directory like any path), by file name
// (`libtwo_car.so`) or by name (`two_car`); names and file names are looked up on the search
// path, in this order:
//   1. each directory of $DIFFUSOLVE_PLUGIN_PATH (colon-separated),
//   2. `plugins/` beside the running executable, then `../plugins/` (build tree and install
//      prefix layouts),
//   3. the install directory compiled into libds_core (DS_INSTALL_PLUGIN_DIR).
// The current directory is never searched implicitly (a bare `libx.so` is not ./libx.so, as with
// dlopen). In each directory the file names tried are the file name, or for a name
// `lib<prefix><name>.so` and then `lib<name>.so`, where prefix is "" for tasks, "solver_" for
// solvers and "generator_" for generators. Before loading, a file that is world-writable or owned
// by a user other than you or root is refused (check_plugin_file_safety) unless
// DIFFUSOLVE_ALLOW_UNSAFE_PLUGINS=1.
//
// Every failure throws ds::PluginError with a distinct code and a message naming the plugin:
// file missing (every path tried), not a loadable shared library (dlerror), no entry symbol,
// ABI version mismatch (both versions), wrong kind (what was found, what was wanted), creation
// failed (the plugin's own message).
//
// Example:
//   std::shared_ptr<ds::Task> task = ds::load_task("two_car");
//   std::shared_ptr<ds::Solver> ipopt = ds::load_solver("build/plugins/libsolver_ipopt.so");
#pragma once

#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "diffusolve/generator.hpp"
#include "diffusolve/plugin.hpp"
#include "diffusolve/solver.hpp"
#include "diffusolve/task.hpp"

namespace ds {

enum class PluginErrorCode {
  kNotFound,
  kNotLoadable,
  kNoEntry,
  kAbiMismatch,
  kWrongKind,
  kCreateFailed,
  kUnsafeFile,
};

class PluginError : public std::runtime_error {
 public:
  PluginError(PluginErrorCode code, const std::string& message)
      : std::runtime_error(message), code_(code) {}
  PluginErrorCode code() const { return code_; }

 private:
  PluginErrorCode code_;
};

std::string_view to_string(ds_plugin_kind kind);

/// The keys of two ABI guards (DS_PLUGIN_ABI_GUARD: "key=value;...") that differ, as
/// "key VALUE (this diffusolve: VALUE)", comma-separated, for the loaders' refusals; a key one
/// guard lacks reads "(none)". Example: abi_guard_differences(plugin_guard, DS_PLUGIN_ABI_GUARD).
std::string abi_guard_differences(const std::string& plugin, const std::string& host);

/// Metadata of a plugin file (no object created).
struct PluginDescription {
  std::string path;  ///< absolute path of the file that was loaded
  ds_plugin_kind kind = DS_PLUGIN_TASK;
  std::string name;
  std::string description;
};

/// Throws PluginError(kUnsafeFile) when `path` is world-writable or owned by another user than
/// us or root (unless DIFFUSOLVE_ALLOW_UNSAFE_PLUGINS=1). Applied to every file loaded as code.
void check_plugin_file_safety(const std::string& path);

/// The directories searched for plugins by name, in order (existing ones only).
std::vector<std::string> plugin_search_path();

/// The directories searched for shipped data (solution banks, default models), in order
/// (existing ones only): $DIFFUSOLVE_DATA_PATH (colon-separated), data/ and ../data/ beside the
/// executable, the install's share/diffusolve/data, and the source tree's data/ (build trees).
std::vector<std::string> data_search_path();
/// Finds `relative` (e.g. "two_car/train.h5") on the data search path; empty when absent.
std::string find_data_file(const std::string& relative);

/// Resolves a name or path to an existing file; throws PluginError(kNotFound) listing every path
/// tried.
std::string resolve_plugin(const std::string& name_or_path, ds_plugin_kind kind);

/// Reads a plugin's info, checking ABI version and kind (pass kind = 0 to accept any kind).
PluginDescription describe_plugin(const std::string& name_or_path, std::uint32_t kind = 0);

/// Every plugin file found on the search path (unloadable files are reported in `errors`).
std::vector<PluginDescription> discover_plugins(std::vector<std::string>* errors = nullptr);

/// Load and create. The returned object keeps its library loaded until it is destroyed.
std::shared_ptr<Task> load_task(const std::string& name_or_path,
                                PluginDescription* description = nullptr);
std::shared_ptr<Solver> load_solver(const std::string& name_or_path,
                                    PluginDescription* description = nullptr);
std::shared_ptr<Generator> load_generator(const std::string& name_or_path,
                                          PluginDescription* description = nullptr);

}  // namespace ds

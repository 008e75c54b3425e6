// diffusolve/plugin.hpp — the checked plugin ABI.
//
// Every plugin (task, solver, generator) is a shared library exporting one C function,
// `diffusolve_plugin`, that fills a plain ds_plugin_info struct. The loader (loader.hpp) checks
// the ABI version and the kind before it creates anything. The entry point and the create
// function never let an exception escape: errors are written into the caller's buffer.
//
// A plugin author writes one line after the class:
//
//   DS_TASK_PLUGIN(MyTask, "my_task", "Minimum-time reach of a point mass")
//   DS_SOLVER_PLUGIN(MySolver, "my_solver", "...")
//   DS_GENERATOR_PLUGIN(MyGenerator, "my_generator", "...")
//
// and builds the library with diffusolve_add_plugin() (CMake, from find_package(diffusolve)).
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <exception>

/// Bumped whenever the C++ interfaces (Task, Solver, Generator, value types) change layout.
#define DS_PLUGIN_ABI_VERSION 7u

extern "C" {

enum ds_plugin_kind : std::uint32_t {
  DS_PLUGIN_TASK = 1,
  DS_PLUGIN_SOLVER = 2,
  DS_PLUGIN_GENERATOR = 3,
};

struct ds_plugin_info {
  std::uint32_t abi_version;  ///< DS_PLUGIN_ABI_VERSION the plugin was built with
  std::uint32_t kind;         ///< ds_plugin_kind
  const char* name;           ///< e.g. "two_car"
  const char* description;    ///< one line
  /// Creates the object (a ds::Task*, ds::Solver* or ds::Generator* as void*); on failure
  /// returns nullptr and writes a message into error (size error_size).
  void* (*create)(char* error, std::size_t error_size);
  /// Destroys an object made by create.
  void (*destroy)(void* object);
};

/// Signature of the entry point; returns 0 on success.
typedef int (*ds_plugin_entry_fn)(ds_plugin_info* info);
}

#define DS_PLUGIN_ENTRY_SYMBOL "diffusolve_plugin"

#define DS_DETAIL_PLUGIN(CLASS, BASE, KIND, NAME, DESCRIPTION)                       \
  namespace {                                                                        \
  void* ds_plugin_create(char* error, std::size_t error_size) {                      \
    try {                                                                            \
      return static_cast<void*>(static_cast<BASE*>(new CLASS()));                    \
    } catch (const std::exception& e) {                                              \
      std::snprintf(error, error_size, "%s", e.what());                              \
    } catch (...) {                                                                  \
      std::snprintf(error, error_size, "unknown exception while creating %s", NAME); \
    }                                                                                \
    return nullptr;                                                                  \
  }                                                                                  \
  void ds_plugin_destroy(void* object) noexcept {                                    \
    delete static_cast<BASE*>(object);                                               \
  }                                                                                  \
  }                                                                                  \
  extern "C" __attribute__((visibility("default"))) int diffusolve_plugin(           \
      ds_plugin_info* info) noexcept {                                               \
    if (info == nullptr) return 1;                                                   \
    info->abi_version = DS_PLUGIN_ABI_VERSION;                                       \
    info->kind = KIND;                                                               \
    info->name = NAME;                                                               \
    info->description = DESCRIPTION;                                                 \
    info->create = &ds_plugin_create;                                                \
    info->destroy = &ds_plugin_destroy;                                              \
    return 0;                                                                        \
  }

#ifdef DS_TORCH_COMPANION
// Second compilation of a task's source for its LibTorch companion (diffusolve/torch_task.hpp).
#include "diffusolve/torch_task.hpp"
#define DS_TASK_PLUGIN(CLASS, NAME, DESCRIPTION) DS_DETAIL_TORCH_COMPANION(CLASS)
#else
#define DS_TASK_PLUGIN(CLASS, NAME, DESCRIPTION) \
  DS_DETAIL_PLUGIN(CLASS, ::ds::Task, DS_PLUGIN_TASK, NAME, DESCRIPTION)
#endif
#define DS_SOLVER_PLUGIN(CLASS, NAME, DESCRIPTION) \
  DS_DETAIL_PLUGIN(CLASS, ::ds::Solver, DS_PLUGIN_SOLVER, NAME, DESCRIPTION)
#define DS_GENERATOR_PLUGIN(CLASS, NAME, DESCRIPTION) \
  DS_DETAIL_PLUGIN(CLASS, ::ds::Generator, DS_PLUGIN_GENERATOR, NAME, DESCRIPTION)

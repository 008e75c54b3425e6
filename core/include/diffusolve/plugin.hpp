// diffusolve/plugin.hpp — the checked plugin ABI.
//
// Every plugin (task, solver, generator) is a shared library exporting one C function,
// `diffusolve_plugin`, that fills a plain ds_plugin_info struct. The loader (loader.hpp) checks
// the ABI version, the ABI guard and the kind before it creates anything. The entry point and the
// create function never let an exception escape: errors are written into the caller's buffer.
//
// A plugin author writes one line after the class:
//
//   DS_TASK_PLUGIN(MyTask, "my_task", "Minimum-time reach of a point mass")
//   DS_SOLVER_PLUGIN(MySolver, "my_solver", "...")
//   DS_GENERATOR_PLUGIN(MyGenerator, "my_generator", "...")
//
// and builds the library with diffusolve_add_plugin() (CMake, from find_package(diffusolve)).
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <exception>

#include "diffusolve/abi_hash.hpp"  // generated at configure time (cmake/AbiHash.cmake)

/// The layout of ds_plugin_info below. The C++ interfaces a plugin implements (Task, Solver,
/// Generator, the value types) are guarded by DS_PLUGIN_ABI_GUARD instead, derived at build time.
#define DS_PLUGIN_ABI_VERSION 8u

// clang-format off
#define DS_DETAIL_STR2(x) #x
#define DS_DETAIL_STR(x) DS_DETAIL_STR2(x)
#if defined(__clang__)
#define DS_DETAIL_COMPILER "clang " DS_DETAIL_STR(__clang_major__)
#elif defined(__GNUC__)
#define DS_DETAIL_COMPILER "gcc " DS_DETAIL_STR(__GNUC__)
#else
#define DS_DETAIL_COMPILER "unknown"
#endif
#if defined(__GLIBCXX__)
#define DS_DETAIL_STDLIB \
  "libstdc++ " DS_DETAIL_STR(__GLIBCXX__) " cxx11-abi " DS_DETAIL_STR(_GLIBCXX_USE_CXX11_ABI)
#elif defined(_LIBCPP_VERSION)
#define DS_DETAIL_STDLIB "libc++ " DS_DETAIL_STR(_LIBCPP_VERSION)
#else
#define DS_DETAIL_STDLIB "unknown"
#endif
#define DS_DETAIL_EIGEN                                                                    \
  DS_DETAIL_STR(EIGEN_WORLD_VERSION) "." DS_DETAIL_STR(EIGEN_MAJOR_VERSION) "."            \
  DS_DETAIL_STR(EIGEN_MINOR_VERSION) " align " DS_DETAIL_STR(EIGEN_MAX_ALIGN_BYTES) "/"    \
  DS_DETAIL_STR(EIGEN_MAX_STATIC_ALIGN_BYTES) " malloc-aligned "                           \
  DS_DETAIL_STR(EIGEN_MALLOC_ALREADY_ALIGNED)

/// What a plugin's compiled code shares with the program that loads it, as "key=value;..."
/// (compared key by key by the loader, which names every key that differs):
///  - headers: SHA-256 of diffusolve's public headers, code only (diffusolve/abi_hash.hpp);
///  - compiler: family and major version (the C++ ABI's vtable and name-mangling rules);
///  - stdlib: the C++ standard library's release and its std::string / std::list ABI;
///  - eigen: Eigen's version, its alignment (EIGEN_MAX_ALIGN_BYTES, static) and whether it
///    assumes malloc aligns (EIGEN_MALLOC_ALREADY_ALIGNED: sanitizer builds set 0);
///  - cxx: the language standard (__cplusplus).
/// Example: "headers=3f2a...;compiler=gcc 12;stdlib=libstdc++ 20220819 cxx11-abi 1;
/// eigen=3.4.0 align 16/16 malloc-aligned 1;cxx=202002".
#define DS_PLUGIN_ABI_GUARD                                                                \
  "headers=" DS_PUBLIC_HEADERS_SHA256 ";compiler=" DS_DETAIL_COMPILER                      \
  ";stdlib=" DS_DETAIL_STDLIB ";eigen=" DS_DETAIL_EIGEN ";cxx=" DS_DETAIL_STR(__cplusplus)
// clang-format on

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
  /// DS_PLUGIN_ABI_GUARD as the plugin was compiled (ABI version 8 on).
  const char* abi_guard;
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
    info->abi_guard = DS_PLUGIN_ABI_GUARD;                                           \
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

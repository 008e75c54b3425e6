cmake_minimum_required(VERSION 3.25)
project(diffusolve VERSION 0.1.0 LANGUAGES C CXX
        DESCRIPTION "Diverse locally optimal solutions of non-convex trajectory problems, fast")

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(DS_WERROR "Treat warnings as errors" OFF)
option(DS_BUILD_TESTS "Build the test suite" ON)
# The benchmark programs (bench/); no test uses them, so the sanitizer build leaves them out.
option(DS_BUILD_BENCH "Build the benchmark programs in bench/" ON)
# Sanitizers for the whole tree, plugins included (scripts/sanitize.sh): e.g. "address,undefined".
set(DS_SANITIZE "" CACHE STRING "Comma-separated -fsanitize= list for every target (empty = none)")
# UBSan's alignment and null checks are left out: they make GCC take 10+ minutes per Jet-heavy
# task source (quadrotor.cpp: 20 s without them, > 9 min with); AddressSanitizer still reports
# every null dereference, and x86 has no misaligned-access faults.
set(DS_SANITIZE_EXCLUDE "alignment,null" CACHE STRING "-fno-sanitize= list for DS_SANITIZE builds")
if(DS_SANITIZE)
  add_compile_options(-fsanitize=${DS_SANITIZE} -fno-sanitize-recover=all -fno-omit-frame-pointer)
  if(DS_SANITIZE MATCHES "undefined" AND DS_SANITIZE_EXCLUDE)
    add_compile_options(-fno-sanitize=${DS_SANITIZE_EXCLUDE})
  endif()
  add_link_options(-fsanitize=${DS_SANITIZE})
endif()
# ds_uninstrumented_here(): sanitizer builds leave the calling directory's sources (the Jet-heavy
# task numerics) uninstrumented: with the sanitizers GCC takes 8 to 15 minutes per such file. The
# runtime still checks the framework code that calls them (scripts/sanitize.sh). They are built at
# -O3, as in the normal build: at the sanitizer build's -O1 Eigen and Jet code runs 2-20x slower,
# and the suite's solves (the quick sweep's above all) with it.
macro(ds_uninstrumented_here)
  if(DS_SANITIZE)
    add_compile_options(-fno-sanitize=all -O3)
  endif()
endmacro()
set(DS_INSTALL_PLUGINDIR "plugins" CACHE STRING
    "Plugin directory, relative to the install prefix (dsrun --task plugins/libtwo_car.so works from the prefix)")

include(GNUInstallDirs)
list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)

# Layout of the build tree: dsrun at the top, plugins in plugins/, libraries in lib/.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(DS_PLUGIN_OUTPUT_DIR ${CMAKE_BINARY_DIR}/plugins)

add_library(ds_warnings INTERFACE)
target_compile_options(ds_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow
                       -Wno-unused-parameter -Wno-missing-field-initializers $<$<BOOL:${DS_WERROR}>:-Werror>)
# GCC 12 reports false -Wrestrict positives inside std::string's operator+ / operator= at -O3
# (GCC bug 105651), and which translation unit trips them depends on inlining decisions far
# away (the Jet templates' sizes): off for GCC < 13.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  target_compile_options(ds_warnings INTERFACE -Wno-restrict)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_path(DS_CERES_INCLUDE_DIR ceres/jet.h REQUIRED)
find_package(PkgConfig REQUIRED)
# LibTorch (Debian's libtorch-dev, CPU): learned generators and the tasks' tensor companions.
option(DS_WITH_TORCH "Build the LibTorch parts (learned generators, task companions)" ON)
if(DS_WITH_TORCH)
  find_package(Torch QUIET)
  if(TARGET torch)
    message(STATUS "LibTorch ${Torch_VERSION}: learned generators on")
  else()
    message(STATUS "LibTorch not found: learned generators off")
  endif()
endif()

# Git revision for provenance, refreshed at every build (cmake/GitRevision.cmake).
add_custom_target(ds_git_revision BYPRODUCTS ${CMAKE_BINARY_DIR}/generated/ds_git_revision.h
  COMMAND ${CMAKE_COMMAND} -DSRC=${CMAKE_CURRENT_SOURCE_DIR}
          -DOUT=${CMAKE_BINARY_DIR}/generated/ds_git_revision.h -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/GitRevision.cmake)

# The public headers' hash for the plugin ABI guard (cmake/AbiHash.cmake, diffusolve/plugin.hpp),
# written at configure time, over every library's public headers (plugins may include any of
# them: records, datasets, the learned generators'). Every public header is a configure
# dependency, so an edit re-runs CMake (and the hash) before anything compiles: no plugin can be
# built with a stale hash.
set(DS_ABI_HASH_HEADER ${CMAKE_BINARY_DIR}/generated/include/diffusolve/abi_hash.hpp)
set(DS_PUBLIC_INCLUDE_DIRS "")
set(DS_PUBLIC_HEADERS "")
foreach(lib core dataset experiment learn cr3bp)
  set(dir ${CMAKE_CURRENT_SOURCE_DIR}/${lib}/include)
  list(APPEND DS_PUBLIC_INCLUDE_DIRS ${dir})
  file(GLOB_RECURSE headers CONFIGURE_DEPENDS ${dir}/*.hpp)
  list(APPEND DS_PUBLIC_HEADERS ${headers})
endforeach()
list(JOIN DS_PUBLIC_INCLUDE_DIRS "|" ds_abi_hash_dirs)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${DS_PUBLIC_HEADERS}
             ${CMAKE_CURRENT_SOURCE_DIR}/cmake/AbiHash.cmake)
execute_process(COMMAND ${CMAKE_COMMAND} "-DHEADERS=${ds_abi_hash_dirs}"
                -DOUT=${DS_ABI_HASH_HEADER} -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/AbiHash.cmake
                RESULT_VARIABLE ds_abi_hash_rc)
if(NOT ds_abi_hash_rc EQUAL 0)
  message(FATAL_ERROR "cmake/AbiHash.cmake failed (${ds_abi_hash_rc})")
endif()

include(DiffusolvePlugin)

add_subdirectory(core)
add_subdirectory(experiment)
add_subdirectory(dataset)
if(TARGET torch)
  add_subdirectory(learn)
endif()
add_subdirectory(cr3bp)
add_subdirectory(plugins)
add_subdirectory(apps/dsrun)
if(DS_BUILD_BENCH)
  add_subdirectory(bench)
endif()
add_subdirectory(examples/cartpole_collocation)

if(DS_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
add_subdirectory(python)  # the Python module diffusolve (option DS_PYTHON)

# Installed CMake package: find_package(diffusolve) + diffusolve::core + diffusolve_add_plugin().
include(CMakePackageConfigHelpers)
install(EXPORT diffusolveTargets NAMESPACE diffusolve::
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/diffusolve)
configure_package_config_file(cmake/diffusolveConfig.cmake.in
  ${CMAKE_BINARY_DIR}/diffusolveConfig.cmake INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/diffusolve)
write_basic_package_version_file(${CMAKE_BINARY_DIR}/diffusolveConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_BINARY_DIR}/diffusolveConfig.cmake ${CMAKE_BINARY_DIR}/diffusolveConfigVersion.cmake
        cmake/DiffusolvePlugin.cmake DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/diffusolve)

# Shipped datasets (data/README.md): found at run time on the data search path. The collection
# shards (data/<task>/collection/) are the source of train.h5, not something dsrun reads.
install(DIRECTORY data/ DESTINATION ${CMAKE_INSTALL_DATADIR}/diffusolve/data
        FILES_MATCHING PATTERN "*.h5" PATTERN "*.md" PATTERN "collection" EXCLUDE)

# cartpole_collocation: a task plugin with thousands of variables (README.md beside this file).
#
# Out of tree, against an installed diffusolve (as examples/out_of_tree_task):
#   cmake -S . -B build -DCMAKE_PREFIX_PATH=<prefix> && cmake --build build
# In the diffusolve tree (tests/tasks conformance suite, bench/sparse_scaling.sh) the top
# CMakeLists adds this directory; the plugin then goes to <build>/examples, not onto the plugin
# search path and not into the install.
cmake_minimum_required(VERSION 3.25)
project(cartpole_collocation LANGUAGES CXX)

if(NOT TARGET ds_core)
  set(CMAKE_CXX_STANDARD 20)
  set(CMAKE_CXX_STANDARD_REQUIRED ON)
  if(NOT CMAKE_BUILD_TYPE)
    set(CMAKE_BUILD_TYPE Release)
  endif()
  find_package(diffusolve REQUIRED)
  # libcartpole_collocation.so in the build directory.
  diffusolve_add_plugin(cartpole_collocation KIND task SOURCES cartpole_collocation.cpp)
  target_compile_options(cartpole_collocation PRIVATE -Wall -Wextra)
else()
  ds_uninstrumented_here()  # Jet-heavy numerics: see the top CMakeLists.txt
  add_library(cartpole_collocation MODULE cartpole_collocation.cpp)
  target_link_libraries(cartpole_collocation PRIVATE ds_core ds_warnings)
  set_target_properties(cartpole_collocation PROPERTIES PREFIX "lib" SUFFIX ".so"
    CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON
    LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/examples)
  # The LibTorch companion (issue 18: the cdm violation loss at n = 5,000), as
  # diffusolve_add_plugin(... TORCH) builds it.
  if(TARGET torch)
    add_library(cartpole_collocation_torch MODULE cartpole_collocation.cpp)
    set_target_properties(cartpole_collocation_torch PROPERTIES
      OUTPUT_NAME cartpole_collocation.torch PREFIX "lib" SUFFIX ".so"
      CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON
      LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/examples)
    target_compile_definitions(cartpole_collocation_torch PRIVATE DS_TORCH_COMPANION=1)
    target_compile_options(cartpole_collocation_torch PRIVATE -include diffusolve/torch_task.hpp)
    target_link_libraries(cartpole_collocation_torch PRIVATE torch ds_core ds_warnings)
  endif()
endif()

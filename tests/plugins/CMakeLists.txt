# Test-only plugins, built into <build>/tests/plugins (never installed).
set(TP_DIR ${CMAKE_BINARY_DIR}/tests/plugins)
function(ds_test_plugin target out)
  add_library(${target} MODULE ${ARGN})
  target_link_libraries(${target} PRIVATE ds_core ds_warnings)
  set_target_properties(${target} PROPERTIES PREFIX "lib" OUTPUT_NAME ${out} SUFFIX ".so"
    LIBRARY_OUTPUT_DIRECTORY ${TP_DIR} CXX_VISIBILITY_PRESET hidden)
endfunction()
# toy_task.cpp is compiled once (an object library) and linked into "toy" and every faulty
# plugin with its own toy_variant.cpp (the name and fault): 5 compiles fewer in every build.
add_library(test_toy_task_obj OBJECT toy_task.cpp)
target_link_libraries(test_toy_task_obj PRIVATE ds_core ds_warnings)
set_target_properties(test_toy_task_obj PROPERTIES POSITION_INDEPENDENT_CODE ON
  CXX_VISIBILITY_PRESET hidden)
ds_test_plugin(test_toy_task toy toy_variant.cpp $<TARGET_OBJECTS:test_toy_task_obj>)
ds_test_plugin(test_toy_solver solver_toy toy_solver.cpp)
ds_test_plugin(test_toy_generator generator_toy_near toy_generator.cpp)
ds_test_plugin(test_bad_abi bad_abi bad_abi.cpp)
ds_test_plugin(test_no_entry no_entry no_entry.cpp)
ds_test_plugin(test_throwing_ctor throwing_ctor throwing_ctor.cpp)
# The faulty plugins of the reliability tests (tests/cli/fault_test.sh): toy with a fault on the
# conditions y0 >= 1, and a solver that returns garbage there.
set(DS_FAULTY_TASKS "")
foreach(fault throw nan inf segv hang)
  ds_test_plugin(test_faulty_${fault} faulty_${fault} toy_variant.cpp
                 $<TARGET_OBJECTS:test_toy_task_obj>)
  target_compile_definitions(test_faulty_${fault} PRIVATE TOY_NAME="faulty_${fault}"
                             TOY_FAULT="${fault}" TOY_FAULT_ON="condition")
  list(APPEND DS_FAULTY_TASKS test_faulty_${fault})
endforeach()
ds_test_plugin(test_solver_garbage solver_garbage toy_solver.cpp)
# Plugins the ABI guard refuses (diffusolve/plugin.hpp): one built against other public headers
# (another DS_PUBLIC_HEADERS_SHA256, as an out-of-tree plugin built against another diffusolve
# would be), one with another Eigen configuration (its maximum alignment).
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/other_headers/diffusolve/abi_hash.hpp
     "#pragma once\n#define DS_PUBLIC_HEADERS_SHA256 \"0000000000000000000000000000000000000000000000000000000000000000\"\n")
ds_test_plugin(test_other_headers other_headers toy_task.cpp toy_variant.cpp)
target_include_directories(test_other_headers BEFORE PRIVATE
                           ${CMAKE_CURRENT_BINARY_DIR}/other_headers)
ds_test_plugin(test_other_eigen other_eigen toy_task.cpp toy_variant.cpp)
target_compile_definitions(test_other_eigen PRIVATE EIGEN_MAX_ALIGN_BYTES=64)
# A LibTorch companion whose guard names another LibTorch (libother_torch.torch.so).
ds_test_plugin(test_other_torch other_torch.torch other_torch.cpp)
target_compile_definitions(test_solver_garbage PRIVATE TOY_SOLVER_GARBAGE)
file(WRITE ${TP_DIR}/libnot_a_library.so "this is a text file, not an ELF shared object\n")
add_custom_target(ds_test_plugins DEPENDS test_toy_task test_toy_solver test_toy_generator test_bad_abi test_no_entry
                  test_throwing_ctor ${DS_FAULTY_TASKS} test_solver_garbage test_other_headers
                  test_other_eigen test_other_torch)

# Benchmarks: commands that print figures (never timed tests).
add_executable(ds_task_eval task_eval.cpp)
target_link_libraries(ds_task_eval PRIVATE ds_core ds_warnings)
set_target_properties(ds_task_eval PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)
# The cr3bp tolerance study (plugins/cr3bp/README.md, "Integration and derivatives").
add_executable(ds_cr3bp_integrators cr3bp_integrators.cpp)
target_link_libraries(ds_cr3bp_integrators PRIVATE ds_core ds_dataset ds_warnings)
set_target_properties(ds_cr3bp_integrators PROPERTIES RUNTIME_OUTPUT_DIRECTORY
                                                      ${CMAKE_BINARY_DIR}/bench)
# Issue 18: the sparse derivative path at n ~ 500, 5,000 and 50,000 (bench/sparse_scaling.sh).
add_executable(ds_sparse_scaling sparse_scaling.cpp)
target_link_libraries(ds_sparse_scaling PRIVATE ds_core ds_warnings)
set_target_properties(ds_sparse_scaling PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)
# Issue 18: the LibTorch companion's cost on the collocation example (bench/sparse_scaling.sh).
if(TARGET torch)
  add_executable(ds_torch_collocation torch_collocation.cpp)
  target_compile_definitions(ds_torch_collocation PRIVATE DS_TORCH_COMPANION=1)
  target_compile_options(ds_torch_collocation PRIVATE -include diffusolve/torch_task.hpp)
  target_link_libraries(ds_torch_collocation PRIVATE torch ds_core ds_warnings)
  if(DS_SANITIZE)
    # The example's Jet-heavy numerics: as ds_uninstrumented_here() (top CMakeLists.txt).
    target_compile_options(ds_torch_collocation PRIVATE -fno-sanitize=all)
  endif()
  set_target_properties(ds_torch_collocation PROPERTIES RUNTIME_OUTPUT_DIRECTORY
                                                        ${CMAKE_BINARY_DIR}/bench)
endif()
# Issue 40: the precision benchmark of the diffusion models (bench/precision.sh).
if(TARGET ds_learn)
  add_executable(ds_denoiser_precision denoiser_precision.cpp)
  target_link_libraries(ds_denoiser_precision PRIVATE ds_learn ds_core ds_warnings)
  set_target_properties(ds_denoiser_precision PROPERTIES RUNTIME_OUTPUT_DIRECTORY
                                                         ${CMAKE_BINARY_DIR}/bench)
endif()

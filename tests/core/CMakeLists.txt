ds_add_test(core_tests SOURCES loader_test.cpp pipeline_test.cpp metrics_test.cpp
            options_test.cpp verify_test.cpp isolate_test.cpp task_test.cpp)
add_dependencies(core_tests ds_test_plugins)

# Issue 18: colouring, structural probe, sparse values, the collocation example through ipopt and
# slsqp.
ds_add_test(sparse_derivatives_test SOURCES sparse_derivatives_test.cpp)
add_dependencies(sparse_derivatives_test cartpole_collocation solver_ipopt solver_slsqp)
if(DS_SANITIZE)
  # Its test tasks instantiate the Jet / Jet2 / tape numerics (minutes per file under the
  # sanitizers, like ds_uninstrumented_here()); ds_core's colouring it calls stays instrumented.
  target_compile_options(sparse_derivatives_test PRIVATE -fno-sanitize=all)
endif()

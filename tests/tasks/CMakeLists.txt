# Task plugin tests. The conformance suite runs over every task plugin listed in
# task_conformance.cpp (kTaskPlugins); add the new plugin's target to its add_dependencies().
ds_uninstrumented_here()  # sanitizer builds: see the top CMakeLists.txt
ds_add_test(task_conformance SOURCES task_conformance.cpp)
add_dependencies(task_conformance two_car quadrotor cr3bp_task cartpole_collocation
                 generator_uniform)

ds_add_test(two_car_test SOURCES two_car_test.cpp)
add_dependencies(two_car_test two_car generator_uniform)

ds_add_test(quadrotor_test SOURCES quadrotor_test.cpp)
add_dependencies(quadrotor_test quadrotor)

ds_add_test(cr3bp_task_test SOURCES cr3bp_task_test.cpp LIBS ds_cr3bp)
target_include_directories(cr3bp_task_test PRIVATE ${PROJECT_SOURCE_DIR}/plugins/cr3bp)
add_dependencies(cr3bp_task_test cr3bp_task)

if(TARGET ds_learn)
  ds_add_test(torch_task_test SOURCES torch_task_test.cpp LIBS ds_learn)
  add_dependencies(torch_task_test two_car two_car_torch quadrotor quadrotor_torch cr3bp_task
                   cr3bp_task_torch cartpole_collocation cartpole_collocation_torch ds_test_plugins)
  ds_add_test(unet1d_test SOURCES unet1d_test.cpp LIBS ds_learn)
endif()

if(TARGET generator_dm)
  ds_add_test(generate_rows_test SOURCES generate_rows_test.cpp LIBS ds_experiment)
  add_dependencies(generate_rows_test two_car generator_uniform generator_dm generator_cdm
    generator_nearest)
endif()

# Benchmarks: commands that print figures (never timed tests).
add_executable(ds_task_eval task_eval.cpp)
target_link_libraries(ds_task_eval PRIVATE ds_core ds_warnings)
set_target_properties(ds_task_eval PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)

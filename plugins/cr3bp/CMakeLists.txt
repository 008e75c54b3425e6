# cr3bp task plugin -> build/plugins/libcr3bp.so (the math is header-only in cr3bp_transfer.hpp,
# shared with tests/tasks/cr3bp_task_test.cpp).
ds_uninstrumented_here()  # sanitizer builds: see the top CMakeLists.txt
diffusolve_add_plugin(cr3bp_task KIND task NAME cr3bp SOURCES cr3bp_task.cpp TORCH)
target_link_libraries(cr3bp_task PRIVATE ds_cr3bp)
target_include_directories(cr3bp_task PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
if(TARGET cr3bp_task_torch)
  target_link_libraries(cr3bp_task_torch PRIVATE ds_cr3bp)
  target_include_directories(cr3bp_task_torch PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
endif()

# cr3bp task plugin -> build/plugins/libcr3bp.so (the math is header-only in cr3bp_transfer.hpp,
# shared with tests/tasks/cr3bp_task_test.cpp).
# Sanitizer builds (DS_SANITIZE) leave these Jet-heavy numerical sources uninstrumented: with
# the sanitizers GCC takes 8 to 15 minutes per file here (the runtime still checks the framework
# code that calls them; scripts/sanitize.sh).
if(DS_SANITIZE)
  add_compile_options(-fno-sanitize=all)
endif()
diffusolve_add_plugin(cr3bp_task KIND task NAME cr3bp SOURCES cr3bp_task.cpp TORCH)
target_link_libraries(cr3bp_task PRIVATE ds_cr3bp)
target_include_directories(cr3bp_task PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
if(TARGET cr3bp_task_torch)
  target_link_libraries(cr3bp_task_torch PRIVATE ds_cr3bp)
  target_include_directories(cr3bp_task_torch PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
endif()

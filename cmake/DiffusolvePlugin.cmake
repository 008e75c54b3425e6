# diffusolve_add_plugin(<target> KIND task|solver|generator NAME <name> SOURCES <src>...)
#
# Builds a diffusolve plugin as a MODULE library with the file name the loader looks for:
#   task       lib<name>.so
#   solver     libsolver_<name>.so
#   generator  libgenerator_<name>.so
# In the diffusolve build tree it lands in <build>/plugins/ and is installed into the plugin
# directory; out of tree it lands in the current binary directory. Only the entry symbol is
# exported (hidden visibility). Links diffusolve::core (or ds_core in tree).
function(diffusolve_add_plugin target)
  cmake_parse_arguments(P "TORCH" "KIND;NAME" "SOURCES" ${ARGN})
  if(NOT P_KIND MATCHES "^(task|solver|generator)$")
    message(FATAL_ERROR "diffusolve_add_plugin(${target}): KIND must be task, solver or generator, got '${P_KIND}'")
  endif()
  if(NOT P_NAME)
    set(P_NAME ${target})
  endif()
  add_library(${target} MODULE ${P_SOURCES})
  if(P_KIND STREQUAL "task")
    set(out ${P_NAME})
  else()
    set(out ${P_KIND}_${P_NAME})
  endif()
  set_target_properties(${target} PROPERTIES OUTPUT_NAME ${out} PREFIX "lib" SUFFIX ".so"
    CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
  if(TARGET ds_core)
    target_link_libraries(${target} PRIVATE ds_core ds_warnings)
    set_target_properties(${target} PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${DS_PLUGIN_OUTPUT_DIR}
      INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")
    install(TARGETS ${target} LIBRARY DESTINATION ${DS_INSTALL_PLUGINDIR})
  else()
    target_link_libraries(${target} PRIVATE diffusolve::core)
  endif()
  # TORCH (tasks): also build the LibTorch companion lib<name>.torch.so from the same sources,
  # which evaluates the task's constraint templates on batched tensors (diffusolve/torch_task.hpp).
  if(P_TORCH AND P_KIND STREQUAL "task" AND TARGET torch)
    add_library(${target}_torch MODULE ${P_SOURCES})
    set_target_properties(${target}_torch PROPERTIES OUTPUT_NAME ${out}.torch PREFIX "lib"
      SUFFIX ".so" CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
    target_compile_definitions(${target}_torch PRIVATE DS_TORCH_COMPANION=1)
    # First, so that the tensor overloads (ds::value_of, ds::ScalarOps) precede the task's
    # templates for unqualified lookup.
    target_compile_options(${target}_torch PRIVATE -include diffusolve/torch_task.hpp)
    target_link_libraries(${target}_torch PRIVATE torch)
    if(TARGET ds_core)
      target_link_libraries(${target}_torch PRIVATE ds_core ds_warnings)
      set_target_properties(${target}_torch PROPERTIES LIBRARY_OUTPUT_DIRECTORY
        ${DS_PLUGIN_OUTPUT_DIR} INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")
      install(TARGETS ${target}_torch LIBRARY DESTINATION ${DS_INSTALL_PLUGINDIR})
    else()
      target_link_libraries(${target}_torch PRIVATE diffusolve::core)
    endif()
  endif()
endfunction()

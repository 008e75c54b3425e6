add_library(ds_core SHARED
  src/types.cpp src/rng.cpp src/options.cpp src/task.cpp src/verify.cpp src/metrics.cpp
  src/loader.cpp src/pipeline.cpp src/experiment.cpp src/provenance.cpp src/files.cpp
  src/isolate.cpp src/sparsity.cpp src/projection.cpp src/newton.cpp)
add_library(diffusolve::core ALIAS ds_core)
set_target_properties(ds_core PROPERTIES EXPORT_NAME core VERSION ${PROJECT_VERSION}
  SOVERSION ${PROJECT_VERSION_MAJOR})
target_include_directories(ds_core PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<BUILD_INTERFACE:${CMAKE_BINARY_DIR}/generated/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  ${DS_CERES_INCLUDE_DIR})
target_link_libraries(ds_core PUBLIC Eigen3::Eigen PRIVATE ds_warnings ${CMAKE_DL_LIBS})
# A usage requirement, exported with the package: whatever links diffusolve::core (a plugin built
# out of tree that sets no standard included) compiles as C++20, the __cplusplus the loader's ABI
# guard compares (diffusolve/plugin.hpp).
target_compile_features(ds_core PUBLIC cxx_std_20)
target_compile_definitions(ds_core PRIVATE
  DS_VERSION="${PROJECT_VERSION}"
  DS_INSTALL_PLUGIN_DIR="${CMAKE_INSTALL_PREFIX}/${DS_INSTALL_PLUGINDIR}"
  DS_INSTALL_DATA_DIR="${CMAKE_INSTALL_FULL_DATADIR}/diffusolve/data"
  DS_SOURCE_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
install(TARGETS ds_core EXPORT diffusolveTargets
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/diffusolve DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(FILES ${DS_ABI_HASH_HEADER} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/diffusolve)
add_dependencies(ds_core ds_git_revision)
target_include_directories(ds_core PRIVATE ${CMAKE_BINARY_DIR}/generated)
# Sanitizer builds: Eigen assumes malloc is 16-byte aligned except under AddressSanitizer, so code
# built with and without it (the uninstrumented task plugins, an out-of-tree plugin) would
# allocate and free Eigen arrays differently. One choice for everything that uses diffusolve.
if(DS_SANITIZE)
  target_compile_definitions(ds_core PUBLIC EIGEN_MALLOC_ALREADY_ALIGNED=0)
endif()

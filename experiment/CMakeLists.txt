# The experiment library (diffusolve::experiment): one experiment end to end, the record schema,
# sweeps and their cells, collection, mixtures of generators and the report's statistics, over
# diffusolve::core and diffusolve::dataset. dsrun is a command line over it;
# any program can link it (examples/experiment_library).
find_package(nlohmann_json 3 REQUIRED)
find_package(tomlplusplus 3 REQUIRED)  # sweep files in TOML (used header-only)
add_library(ds_experiment SHARED src/records.cpp src/run.cpp src/bench.cpp src/collect.cpp
  src/sweep.cpp src/mixture.cpp src/statistics.cpp src/report.cpp src/report_render.cpp src/run_sweep.cpp
  src/svg_chart.cpp src/svg_plot.cpp
  src/datasets.cpp)
add_library(diffusolve::experiment ALIAS ds_experiment)
# INSTALL_RPATH: its own dependencies (libds_dataset, libds_core) sit beside it in lib/; a
# program's RUNPATH does not reach the libraries its libraries need.
set_target_properties(ds_experiment PROPERTIES EXPORT_NAME experiment VERSION ${PROJECT_VERSION}
  SOVERSION ${PROJECT_VERSION_MAJOR} INSTALL_RPATH "$ORIGIN")
target_include_directories(ds_experiment PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(ds_experiment PUBLIC ds_core ds_dataset nlohmann_json::nlohmann_json
  PRIVATE ds_warnings)
target_compile_features(ds_experiment PUBLIC cxx_std_20)  # as diffusolve::core (core/CMakeLists.txt)
install(TARGETS ds_experiment EXPORT diffusolveTargets LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/diffusolve DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})

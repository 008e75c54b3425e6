# ds_dataset: HDF5 solution datasets and the collection journal (dataset/README.md).
find_package(HDF5 REQUIRED COMPONENTS C)
add_library(ds_dataset SHARED src/dataset.cpp src/guess_file.cpp src/journal.cpp src/model_file.cpp
  src/seal.cpp src/solution_bank.cpp)
add_library(diffusolve::dataset ALIAS ds_dataset)
set_target_properties(ds_dataset PROPERTIES EXPORT_NAME dataset VERSION ${PROJECT_VERSION}
  SOVERSION ${PROJECT_VERSION_MAJOR} INSTALL_RPATH "$ORIGIN")
target_include_directories(ds_dataset PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_include_directories(ds_dataset SYSTEM PRIVATE ${HDF5_INCLUDE_DIRS})
target_compile_definitions(ds_dataset PRIVATE ${HDF5_DEFINITIONS})
target_link_libraries(ds_dataset PUBLIC ds_core PRIVATE ds_warnings ${HDF5_C_LIBRARIES})
install(TARGETS ds_dataset EXPORT diffusolveTargets LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/diffusolve DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})

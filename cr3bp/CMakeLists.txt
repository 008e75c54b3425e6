# ds_cr3bp: circular restricted three-body problem library (Eigen + standard library only).
include(GNUInstallDirs)
if(NOT TARGET Eigen3::Eigen)
  find_package(Eigen3 3.3 REQUIRED NO_MODULE)
endif()

add_library(ds_cr3bp STATIC
  src/lagrange.cpp src/dynamics.cpp src/periodic.cpp src/manifolds.cpp src/kepler.cpp)
add_library(diffusolve::cr3bp ALIAS ds_cr3bp)
set_target_properties(ds_cr3bp PROPERTIES POSITION_INDEPENDENT_CODE ON EXPORT_NAME cr3bp)
target_compile_features(ds_cr3bp PUBLIC cxx_std_20)
target_include_directories(ds_cr3bp PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(ds_cr3bp PUBLIC Eigen3::Eigen)
# Same warning set as the project's ds_warnings (not linked: a STATIC library would export it).
target_compile_options(ds_cr3bp PRIVATE -Wall -Wextra -Wpedantic -Wshadow
                       $<$<BOOL:${DS_WERROR}>:-Werror>)

if(PROJECT_NAME STREQUAL "diffusolve")
  install(TARGETS ds_cr3bp EXPORT diffusolveTargets
          ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
  install(DIRECTORY include/cr3bp DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
endif()

# An out-of-tree diffusolve task plugin: configure with -DCMAKE_PREFIX_PATH=<diffusolve prefix>.
cmake_minimum_required(VERSION 3.25)
project(point_mass_task LANGUAGES CXX)

find_package(diffusolve REQUIRED)

# A plugin is a MODULE library named lib<task>.so that links diffusolve::core (which brings the
# C++ standard and the rest a plugin must share with dsrun; README.md shows these four lines).
# (diffusolve_add_plugin(point_mass KIND task SOURCES point_mass.cpp) does the same in one line.)
add_library(point_mass MODULE point_mass.cpp)
target_link_libraries(point_mass PRIVATE diffusolve::core)
set_target_properties(point_mass PROPERTIES PREFIX "lib" CXX_VISIBILITY_PRESET hidden)
target_compile_options(point_mass PRIVATE -Wall -Wextra)

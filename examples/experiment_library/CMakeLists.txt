# A program that runs an experiment through diffusolve's experiment library (no dsrun):
# configure with -DCMAKE_PREFIX_PATH=<diffusolve prefix>.
cmake_minimum_required(VERSION 3.25)
project(experiment_library LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(diffusolve REQUIRED)

add_executable(experiment_library main.cpp)
target_link_libraries(experiment_library PRIVATE diffusolve::experiment)
target_compile_options(experiment_library PRIVATE -Wall -Wextra)

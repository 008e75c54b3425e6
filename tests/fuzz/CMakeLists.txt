# libFuzzer targets for the loaders of untrusted files: datasets, model files, sweep files.
# A separate project built with Debian's clang (tests/fuzz/run.sh); the code under test
# (dataset/src, experiment/src/sweep.cpp, toml++ and nlohmann::json) is compiled here with coverage,
# AddressSanitizer and UndefinedBehaviorSanitizer, and linked to the main build's libds_core.
cmake_minimum_required(VERSION 3.25)
project(diffusolve_fuzz LANGUAGES C CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(DS_BUILD_DIR "" CACHE PATH "The main build directory (its lib/libds_core.so is linked)")
if(NOT EXISTS "${DS_BUILD_DIR}/lib/libds_core.so")
  message(FATAL_ERROR "DS_BUILD_DIR=${DS_BUILD_DIR}: no lib/libds_core.so there (build the main tree first)")
endif()
get_filename_component(SRC ${CMAKE_CURRENT_SOURCE_DIR}/../.. ABSOLUTE)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json REQUIRED)
find_package(tomlplusplus 3 REQUIRED)

set(SAN -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer -g -O1)
add_library(fuzz_under_test STATIC ${SRC}/dataset/src/dataset.cpp ${SRC}/dataset/src/journal.cpp
  ${SRC}/dataset/src/model_file.cpp ${SRC}/dataset/src/seal.cpp ${SRC}/experiment/src/sweep.cpp)
target_compile_options(fuzz_under_test PUBLIC ${SAN} -fsanitize=fuzzer-no-link)
# generated/include: diffusolve/abi_hash.hpp, written by the main build's configure step.
target_include_directories(fuzz_under_test PUBLIC ${SRC}/core/include ${SRC}/dataset/include
  ${SRC}/experiment/include ${DS_BUILD_DIR}/generated/include)
target_include_directories(fuzz_under_test SYSTEM PUBLIC ${HDF5_INCLUDE_DIRS})
target_link_libraries(fuzz_under_test PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json
  tomlplusplus::tomlplusplus ${DS_BUILD_DIR}/lib/libds_core.so ${HDF5_C_LIBRARIES})
target_link_options(fuzz_under_test PUBLIC -fsanitize=address,undefined
  -Wl,-rpath,${DS_BUILD_DIR}/lib)

foreach(t dataset model sweep journal payload)
  add_executable(fuzz_${t} fuzz_${t}.cpp)
  target_link_libraries(fuzz_${t} PRIVATE fuzz_under_test)
  target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
endforeach()
# Writes the seed corpus (small valid files) with the real writers: tests/fuzz/run.sh --seeds.
add_executable(make_seeds make_seeds.cpp)
target_link_libraries(make_seeds PRIVATE fuzz_under_test)
target_link_options(make_seeds PRIVATE -fsanitize=fuzzer-no-link)

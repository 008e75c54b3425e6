find_package(GTest REQUIRED)
include(GoogleTest)

# ds_add_test(<name> SOURCES ... [LIBS ...]): one gtest binary, each test registered with ctest.
# Plugin paths reach the tests as environment variables DS_PLUGIN_DIR, DS_TEST_PLUGIN_DIR,
# DS_BUILD_DIR, DS_SOURCE_DIR (defaults compiled in by test_env.cpp).
function(ds_add_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${T_SOURCES} ${PROJECT_SOURCE_DIR}/tests/test_env.cpp)
  target_compile_definitions(${name} PRIVATE
    DS_TEST_DEFAULT_PLUGIN_DIR="${DS_PLUGIN_OUTPUT_DIR}"
    DS_TEST_DEFAULT_TEST_PLUGIN_DIR="${CMAKE_BINARY_DIR}/tests/plugins"
    DS_TEST_DEFAULT_BUILD_DIR="${CMAKE_BINARY_DIR}"
    DS_TEST_DEFAULT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  target_link_libraries(${name} PRIVATE ds_core ds_warnings GTest::gtest GTest::gtest_main ${T_LIBS})
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endfunction()

add_subdirectory(plugins)
foreach(dir core experiment dataset solvers tasks cr3bp cli)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()

# libFuzzer on the loaders of untrusted files (tests/fuzz/run.sh): a bounded run on the committed
# corpus; needs Debian's clang (scripts/install-deps.sh installs it).
find_program(DS_CLANGXX clang++)
if(DS_CLANGXX AND NOT DS_SANITIZE)
  add_test(NAME Fuzz.Loaders COMMAND bash ${PROJECT_SOURCE_DIR}/tests/fuzz/run.sh ${CMAKE_BINARY_DIR} 15)
  set_tests_properties(Fuzz.Loaders PROPERTIES TIMEOUT 600 COST 105)
endif()

# End-to-end tests of the dsrun command line and of the installed package.
find_package(Python3 COMPONENTS Interpreter REQUIRED)
add_test(NAME Cli.RunListInfoAndErrors
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.sh ${CMAKE_BINARY_DIR} ${Python3_EXECUTABLE})
set_tests_properties(Cli.RunListInfoAndErrors PROPERTIES TIMEOUT 300)
add_test(NAME Cli.InstalledPackageOutOfTreePlugin
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/out_of_tree_test.sh ${CMAKE_BINARY_DIR}
          ${PROJECT_SOURCE_DIR} ${Python3_EXECUTABLE})
set_tests_properties(Cli.InstalledPackageOutOfTreePlugin PROPERTIES TIMEOUT 600 RUN_SERIAL TRUE)
add_test(NAME Style.ClangFormat COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/format_test.sh ${PROJECT_SOURCE_DIR})

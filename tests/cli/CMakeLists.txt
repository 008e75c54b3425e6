# End-to-end tests of the dsrun command line and of the installed package.
# Sanitizer builds run 3-5x slower: every time limit is 4x there, and the kill -9 loops wait 4x
# longer between kills (DS_TEST_SLOWDOWN, set on every test of this directory at the end).
set(DS_TIMEOUT_FACTOR 1)
if(DS_SANITIZE)
  set(DS_TIMEOUT_FACTOR 4)
endif()
foreach(t 300 600 900)
  math(EXPR DS_T${t} "${t} * ${DS_TIMEOUT_FACTOR}")
endforeach()
find_package(Python3 COMPONENTS Interpreter REQUIRED)
add_test(NAME Cli.RunListInfoAndErrors
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.sh ${CMAKE_BINARY_DIR} ${Python3_EXECUTABLE})
set_tests_properties(Cli.RunListInfoAndErrors PROPERTIES TIMEOUT ${DS_T300})
add_test(NAME Cli.InstalledPackageOutOfTreePlugin
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/out_of_tree_test.sh ${CMAKE_BINARY_DIR}
          ${PROJECT_SOURCE_DIR} ${Python3_EXECUTABLE})
# Not RUN_SERIAL: its example builds run one compile at a time (out_of_tree_test.sh), so it takes
# one of ctest's slots like any other test instead of idling the other for ~4 minutes.
set_tests_properties(Cli.InstalledPackageOutOfTreePlugin PROPERTIES TIMEOUT ${DS_T600})
add_test(NAME Style.ClangFormat COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/format_test.sh ${PROJECT_SOURCE_DIR})
add_test(NAME Loader.AbiHashCoversEveryPublicHeader
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/abi_hash_test.sh ${CMAKE_BINARY_DIR} ${PROJECT_SOURCE_DIR})
# Dataset tests read HDF5 with Debian's python3-h5py (the interpreter apt installs it for).
find_program(DS_DEBIAN_PYTHON python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(NOT DS_DEBIAN_PYTHON)
  set(DS_DEBIAN_PYTHON ${Python3_EXECUTABLE})
endif()
add_test(NAME Cli.CollectResumeShardsDataAndErrors
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/collect_test.sh ${CMAKE_BINARY_DIR} ${DS_DEBIAN_PYTHON})
set_tests_properties(Cli.CollectResumeShardsDataAndErrors PROPERTIES TIMEOUT ${DS_T600})
add_test(NAME Cli.CollectMpiTwoRanksEqualsOneProcess
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/collect_mpi_test.sh ${CMAKE_BINARY_DIR} ${DS_DEBIAN_PYTHON})
set_tests_properties(Cli.CollectMpiTwoRanksEqualsOneProcess PROPERTIES TIMEOUT ${DS_T300} SKIP_RETURN_CODE 77)
add_test(NAME Cli.TrainResumeModelsAndErrors
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/train_test.sh ${CMAKE_BINARY_DIR} ${DS_DEBIAN_PYTHON})
set_tests_properties(Cli.TrainResumeModelsAndErrors PROPERTIES TIMEOUT ${DS_T600} SKIP_RETURN_CODE 77)
# bench_test.sh in two parts that run side by side (the second SKIPPED in the sanitizer suite:
# the script's header says why).
add_test(NAME Cli.BenchReportResumeAndErrors
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/bench_test.sh ${CMAKE_BINARY_DIR} ${DS_DEBIAN_PYTHON} report)
set_tests_properties(Cli.BenchReportResumeAndErrors PROPERTIES TIMEOUT ${DS_T600})
add_test(NAME Cli.BenchBaselinesKillResume
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/bench_test.sh ${CMAKE_BINARY_DIR} ${DS_DEBIAN_PYTHON} robust)
set_tests_properties(Cli.BenchBaselinesKillResume PROPERTIES TIMEOUT ${DS_T600} SKIP_RETURN_CODE 77)
add_test(NAME Cli.FileGeneratorReadsGuessesFromH5py
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/file_generator_test.sh ${CMAKE_BINARY_DIR} ${DS_DEBIAN_PYTHON})
set_tests_properties(Cli.FileGeneratorReadsGuessesFromH5py PROPERTIES TIMEOUT ${DS_T300})
add_test(NAME Cli.BenchMpiTwoRanksEqualsOneProcess
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/bench_mpi_test.sh ${CMAKE_BINARY_DIR} ${DS_DEBIAN_PYTHON})
set_tests_properties(Cli.BenchMpiTwoRanksEqualsOneProcess PROPERTIES TIMEOUT ${DS_T300} SKIP_RETURN_CODE 77)
# The quick sweep (data/sweeps/quick.toml): every task, generator and the oracle, end to end.
add_test(NAME Cli.BenchQuickSweep
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/bench_quick_test.sh ${CMAKE_BINARY_DIR} ${DS_DEBIAN_PYTHON})
set_tests_properties(Cli.BenchQuickSweep PROPERTIES TIMEOUT ${DS_T900})
# Issue 7: faulty plugins through run, collect and bench; refusals at load.
add_test(NAME Cli.FaultyPluginsRecordedOrRefused
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/fault_test.sh ${CMAKE_BINARY_DIR} ${DS_DEBIAN_PYTHON})
set_tests_properties(Cli.FaultyPluginsRecordedOrRefused PROPERTIES TIMEOUT ${DS_T600})
# Issue 7: damaged dataset, model and sweep files and malformed flags, through every command.
add_test(NAME Cli.BadInputRefusedClearly
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/bad_input_test.sh ${CMAKE_BINARY_DIR} ${DS_DEBIAN_PYTHON})
set_tests_properties(Cli.BadInputRefusedClearly PROPERTIES TIMEOUT ${DS_T600})
get_property(ds_cli_tests DIRECTORY PROPERTY TESTS)
set(DS_TEST_SANITIZED 0)
if(DS_SANITIZE)
  set(DS_TEST_SANITIZED 1)
endif()
set_tests_properties(${ds_cli_tests} PROPERTIES ENVIRONMENT
                     "DS_TEST_SLOWDOWN=${DS_TIMEOUT_FACTOR};DS_TEST_SANITIZED=${DS_TEST_SANITIZED}")
# ctest -j2 starts the longest tests first (CI has no timing file from an earlier run): without
# this they came last, in the order above, and left one slot idle at the end. The costs are the
# seconds each took in the sanitizer suite here (Cli.BenchBaselinesKillResume, SKIPPED there: the
# normal suite's, where it is the longest); only their order matters.
set(ds_cli_costs Cli.BenchBaselinesKillResume 400 Cli.TrainResumeModelsAndErrors 234
    Cli.BenchReportResumeAndErrors 168 Cli.CollectMpiTwoRanksEqualsOneProcess 164
    Cli.BenchQuickSweep 150 Cli.BenchMpiTwoRanksEqualsOneProcess 146
    Cli.InstalledPackageOutOfTreePlugin 109 Cli.CollectResumeShardsDataAndErrors 97
    Cli.FaultyPluginsRecordedOrRefused 81 Cli.BadInputRefusedClearly 81 Cli.RunListInfoAndErrors 24)
while(ds_cli_costs)
  list(POP_FRONT ds_cli_costs ds_name ds_cost)
  set_tests_properties(${ds_name} PROPERTIES COST ${ds_cost})
endwhile()

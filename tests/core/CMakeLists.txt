ds_add_test(core_tests SOURCES loader_test.cpp pipeline_test.cpp metrics_test.cpp
            options_test.cpp verify_test.cpp isolate_test.cpp)
add_dependencies(core_tests ds_test_plugins)

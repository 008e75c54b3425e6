# The experiment library (diffusolve::experiment): record schema, sweeps, statistics, mixtures.
ds_add_test(experiment_tests SOURCES records_test.cpp sweep_test.cpp statistics_test.cpp
            mixture_test.cpp bench_test.cpp collect_test.cpp report_test.cpp plot_test.cpp
            LIBS ds_experiment)
add_dependencies(experiment_tests generator_uniform generator_perturbed ds_test_plugins)

diffusolve_add_plugin(generator_perturbed KIND generator NAME perturbed SOURCES perturbed.cpp)
# The reference is a records file: read with the experiment library's one record reader.
target_link_libraries(generator_perturbed PRIVATE ds_experiment)

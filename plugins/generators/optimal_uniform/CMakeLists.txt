diffusolve_add_plugin(generator_optimal_uniform KIND generator NAME optimal-uniform
                      SOURCES optimal_uniform.cpp)
target_link_libraries(generator_optimal_uniform PRIVATE ds_dataset)

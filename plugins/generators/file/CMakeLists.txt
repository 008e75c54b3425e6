diffusolve_add_plugin(generator_file KIND generator NAME file SOURCES file.cpp)
target_link_libraries(generator_file PRIVATE ds_dataset)

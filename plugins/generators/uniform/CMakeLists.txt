diffusolve_add_plugin(generator_uniform KIND generator NAME uniform SOURCES uniform.cpp)

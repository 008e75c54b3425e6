find_package(nlohmann_json 3 REQUIRED)
diffusolve_add_plugin(generator_perturbed KIND generator NAME perturbed SOURCES perturbed.cpp)
target_link_libraries(generator_perturbed PRIVATE nlohmann_json::nlohmann_json)

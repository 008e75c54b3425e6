diffusolve_add_plugin(two_car KIND task NAME two_car SOURCES two_car.cpp TORCH)

ds_uninstrumented_here()  # sanitizer builds: see the top CMakeLists.txt
diffusolve_add_plugin(two_car KIND task NAME two_car SOURCES two_car.cpp TORCH)

ds_uninstrumented_here()  # sanitizer builds: see the top CMakeLists.txt
diffusolve_add_plugin(quadrotor KIND task NAME quadrotor SOURCES quadrotor.cpp TORCH)

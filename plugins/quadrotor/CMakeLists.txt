diffusolve_add_plugin(quadrotor KIND task NAME quadrotor SOURCES quadrotor.cpp TORCH)

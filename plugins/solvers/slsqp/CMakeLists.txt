# SLSQP solver plugin (NLopt 2.7 LD_SLSQP): build/plugins/libsolver_slsqp.so.
find_package(NLopt REQUIRED)
diffusolve_add_plugin(solver_slsqp KIND solver NAME slsqp SOURCES slsqp_solver.cpp)
target_link_libraries(solver_slsqp PRIVATE NLopt::nlopt)

# Solver conformance suite, run against every solver plugin in the build's plugins/ directory.
ds_add_test(solver_conformance SOURCES solver_conformance.cpp)
add_dependencies(solver_conformance solver_ipopt solver_slsqp)

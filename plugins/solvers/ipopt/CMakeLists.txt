# Ipopt solver plugin: build/plugins/libsolver_ipopt.so (Debian coinor-libipopt-dev 3.11).
pkg_check_modules(IPOPT REQUIRED IMPORTED_TARGET ipopt)
diffusolve_add_plugin(solver_ipopt KIND solver NAME ipopt SOURCES ipopt_solver.cpp)
target_link_libraries(solver_ipopt PRIVATE PkgConfig::IPOPT)
# Ipopt's headers are not warning-clean under -Wpedantic -Wshadow: include them as system headers.
get_target_property(_ds_ipopt_inc PkgConfig::IPOPT INTERFACE_INCLUDE_DIRECTORIES)
if(_ds_ipopt_inc)
  target_include_directories(solver_ipopt SYSTEM PRIVATE ${_ds_ipopt_inc})
endif()

find_package(CLI11 CONFIG QUIET)
find_package(nlohmann_json 3 REQUIRED)
find_package(MPI COMPONENTS C QUIET)
add_executable(dsrun main.cpp common.cpp bench.cpp collect.cpp data.cpp train.cpp mpi_env.cpp)
target_link_libraries(dsrun PRIVATE ds_core ds_experiment ds_dataset ds_warnings
                      nlohmann_json::nlohmann_json)
if(TARGET CLI11::CLI11)
  target_link_libraries(dsrun PRIVATE CLI11::CLI11)
endif()
# MPI (optional): `mpirun -np R dsrun collect ...` splits the jobs over ranks. Ipopt's MUMPS
# stays inside its plugin with its own sequential MPI stubs (only the C MPI library is linked
# here, the stubs are Fortran symbols).
if(MPI_C_FOUND)
  target_link_libraries(dsrun PRIVATE MPI::MPI_C)
  target_compile_definitions(dsrun PRIVATE DS_HAVE_MPI=1)
  message(STATUS "dsrun: MPI support on (${MPI_C_LIBRARIES})")
else()
  message(STATUS "dsrun: MPI not found; mpirun is refused, --shard i/N still works")
endif()
set_target_properties(dsrun PROPERTIES INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")
install(TARGETS dsrun RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

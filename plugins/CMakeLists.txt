foreach(dir two_car quadrotor cr3bp solvers/ipopt solvers/slsqp generators/uniform generators/perturbed
    generators/optimal_uniform generators/nearest generators/file generators/dm generators/cdm generators/cvae_lstm)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()

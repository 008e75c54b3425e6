if(TARGET ds_learn)
  diffusolve_add_plugin(generator_cdm KIND generator NAME cdm SOURCES cdm.cpp)
  target_link_libraries(generator_cdm PRIVATE ds_learn)
endif()

if(TARGET ds_learn)
  diffusolve_add_plugin(generator_dm KIND generator NAME dm SOURCES dm.cpp)
  target_link_libraries(generator_dm PRIVATE ds_learn)
endif()

if(TARGET ds_learn)
  diffusolve_add_plugin(generator_cvae_lstm KIND generator NAME cvae-lstm SOURCES cvae_lstm.cpp)
  target_link_libraries(generator_cvae_lstm PRIVATE ds_learn)
endif()

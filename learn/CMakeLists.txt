# ds_learn: LibTorch side of diffusolve (task companions' loader, learned generators' models).
# Built only when LibTorch is found. Keep torch out of headers that many files include.
find_package(nlohmann_json 3 REQUIRED)
add_library(ds_learn SHARED src/torch_loader.cpp src/torch_util.cpp src/diffusion.cpp src/unet1d.cpp
  src/task_violation.cpp src/cvae_lstm.cpp)
target_include_directories(ds_learn PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(ds_learn PUBLIC ds_core ds_dataset torch
                      PRIVATE ds_warnings nlohmann_json::nlohmann_json ${CMAKE_DL_LIBS})
install(TARGETS ds_learn LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})

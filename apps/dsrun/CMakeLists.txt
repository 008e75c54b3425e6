add_executable(dsrun main.cpp)
target_link_libraries(dsrun PRIVATE ds_core ds_warnings)

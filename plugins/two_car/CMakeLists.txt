# Sanitizer builds (DS_SANITIZE) leave these Jet-heavy numerical sources uninstrumented: with
# the sanitizers GCC takes 8 to 15 minutes per file here (the runtime still checks the framework
# code that calls them; scripts/sanitize.sh).
if(DS_SANITIZE)
  add_compile_options(-fno-sanitize=all)
endif()
diffusolve_add_plugin(two_car KIND task NAME two_car SOURCES two_car.cpp TORCH)

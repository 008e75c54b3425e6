# ds_write_if_changed(FILE CONTENT): writes CONTENT to FILE unless FILE already holds it, so that
# a generated header's timestamp (and what depends on it) only moves when its content does.
# Used by the -P scripts cmake/GitRevision.cmake and cmake/AbiHash.cmake.
function(ds_write_if_changed out content)
  set(old "")
  if(EXISTS ${out})
    file(READ ${out} old)
  endif()
  if(NOT "${old}" STREQUAL "${content}")
    file(WRITE ${out} "${content}")
  endif()
endfunction()

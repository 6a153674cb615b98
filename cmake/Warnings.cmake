# hdt_warnings(target): the project's warning set; errors when HDT_WERROR is ON.
function(hdt_warnings target)
  target_compile_options(${target} PRIVATE
    -Wall -Wextra -Wpedantic -Wconversion -Wsign-conversion -Wshadow -Wnon-virtual-dtor
    -Wold-style-cast -Wcast-align -Woverloaded-virtual -Wnull-dereference -Wdouble-promotion
    -Wformat=2 -Wimplicit-fallthrough)
  if(HDT_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()

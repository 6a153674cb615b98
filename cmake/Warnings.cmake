# hdt_warnings(target): the project's warning set; errors when HDT_WERROR is ON.
function(hdt_warnings target)
  target_compile_options(${target} PRIVATE
    -Wall -Wextra -Wpedantic -Wconversion -Wsign-conversion -Wshadow -Wnon-virtual-dtor
    -Wold-style-cast -Wcast-align -Woverloaded-virtual -Wnull-dereference -Wdouble-promotion
    -Wformat=2 -Wimplicit-fallthrough)
  if(HDT_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
    if(CMAKE_CXX_COMPILER_ID MATCHES "Clang")
      # clang-only diagnostics, which gcc (the reference compiler of this warning set) does not
      # have: printed, but they do not fail the build. unused-private-field: a member kept for
      # symmetry or a later use; string-concatenation: adjacent literals split on purpose (e.g. to
      # end a \x escape) in a list of strings.
      target_compile_options(${target} PRIVATE -Wno-error=unused-private-field
                                               -Wno-error=string-concatenation)
    endif()
  endif()
endfunction()

# hdt_warnings(target): the project's warning set; errors when HDT_WERROR is ON.
function(hdt_warnings target)
  target_compile_options(${target} PRIVATE
    -Wall -Wextra -Wpedantic -Wconversion -Wsign-conversion -Wshadow -Wnon-virtual-dtor
    -Wold-style-cast -Wcast-align -Woverloaded-virtual -Wnull-dereference -Wdouble-promotion
    -Wformat=2 -Wimplicit-fallthrough)
  # GCC 12 (Debian 12's compiler) reports overlapping copies of "2^63 or more bytes" inside
  # libstdc++'s std::string (operator+, replace) at -O3, i.e. in Release builds: a known false
  # positive of that release (GCC bug 105329), in 4 of our files. -Wrestrict is off for GCC 12 only;
  # real overlapping memcpy calls are still caught at run time by the AddressSanitizer build.
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_GREATER_EQUAL 12
     AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
    target_compile_options(${target} PRIVATE -Wno-restrict)
  endif()
  if(HDT_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()

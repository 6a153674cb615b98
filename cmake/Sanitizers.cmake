# Applies HDT_SANITIZERS (e.g. "address,undefined") to everything built below.
# "realtime" (RealtimeSanitizer, clang >= 20, alone): every call of a function marked HDT_NONBLOCKING
# (common/rt_annotations.h) is checked at run time for allocations, locks and blocking calls.
if(HDT_SANITIZERS)
  message(STATUS "hdtorque: sanitizers ${HDT_SANITIZERS}")
  if(HDT_SANITIZERS MATCHES "realtime")
    if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang" OR CMAKE_CXX_COMPILER_VERSION VERSION_LESS 20)
      message(FATAL_ERROR "HDT_SANITIZERS=realtime needs clang >= 20 (e.g. -DCMAKE_CXX_COMPILER=clang++-22 "
                          "-DCMAKE_C_COMPILER=clang-22), not ${CMAKE_CXX_COMPILER_ID} ${CMAKE_CXX_COMPILER_VERSION}")
    endif()
    if(NOT HDT_SANITIZERS STREQUAL "realtime")
      message(FATAL_ERROR "HDT_SANITIZERS=realtime cannot be combined with other sanitizers (${HDT_SANITIZERS})")
    endif()
  endif()
  add_compile_options(-fsanitize=${HDT_SANITIZERS} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${HDT_SANITIZERS})
  add_compile_definitions(HDT_SANITIZED=1)
endif()

# Applies HDT_SANITIZERS (e.g. "address,undefined") to everything built below.
if(HDT_SANITIZERS)
  message(STATUS "hdtorque: sanitizers ${HDT_SANITIZERS}")
  add_compile_options(-fsanitize=${HDT_SANITIZERS} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${HDT_SANITIZERS})
  add_compile_definitions(HDT_SANITIZED=1)
endif()

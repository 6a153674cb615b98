# hdt_common: small shared building blocks with no I/O on the real-time path
# (strict YAML access with FILE:LINE errors; the version of the build, common/version.h).
add_library(hdt_common STATIC config_node.cpp)
target_include_directories(hdt_common PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(hdt_common PUBLIC yaml-cpp)
hdt_warnings(hdt_common)

# hdtorque_version.h: regenerated on every build (cheap; rewritten only when the revision changes).
set(HDT_VERSION_DIR ${CMAKE_BINARY_DIR}/generated)
add_custom_target(hdt_version_header
  COMMAND ${CMAKE_COMMAND} -DSRC=${PROJECT_SOURCE_DIR} -DOUT=${HDT_VERSION_DIR}/hdtorque_version.h
          -DVERSION=${PROJECT_VERSION} -P ${PROJECT_SOURCE_DIR}/cmake/GitRevision.cmake
  BYPRODUCTS ${HDT_VERSION_DIR}/hdtorque_version.h
  COMMENT "" VERBATIM)
target_include_directories(hdt_common PUBLIC ${HDT_VERSION_DIR})
add_dependencies(hdt_common hdt_version_header)

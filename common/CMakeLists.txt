# hdt_common: small shared building blocks with no I/O on the real-time path
# (strict YAML access with FILE:LINE errors).
add_library(hdt_common STATIC config_node.cpp)
target_include_directories(hdt_common PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(hdt_common PUBLIC yaml-cpp)
hdt_warnings(hdt_common)

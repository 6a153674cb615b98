# hdt_ctl: the control socket (server embedded by hdtorqued, client, protocol, rendering).
# hdtorquectl: the command-line client.
add_library(hdt_ctl STATIC control_protocol.cpp control_render.cpp control_server.cpp control_client.cpp)
target_include_directories(hdt_ctl PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(hdt_ctl PUBLIC hdt_common Threads::Threads)
hdt_warnings(hdt_ctl)

add_executable(hdtorquectl hdtorquectl.cpp)
target_link_libraries(hdtorquectl PRIVATE hdt_ctl hdt_common hdt_ident)
target_compile_definitions(hdtorquectl PRIVATE HDT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
hdt_warnings(hdtorquectl)

if(HDT_BUILD_BENCHMARKS)
  add_executable(hdtorque-ctl-bench ctl_bench.cpp)
  target_link_libraries(hdtorque-ctl-bench PRIVATE hdt_ctl benchmark::benchmark Threads::Threads)
  hdt_warnings(hdtorque-ctl-bench)
endif()

# hdt_ctl: the control socket (server embedded by hdtorqued, client, protocol, rendering).
# hdtorquectl: the command-line client.
add_library(hdt_ctl STATIC control_protocol.cpp control_render.cpp control_server.cpp control_client.cpp runtime_dir.cpp
            axis_arg.cpp)
target_include_directories(hdt_ctl PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(hdt_ctl PUBLIC hdt_common Threads::Threads)
hdt_warnings(hdt_ctl)

# hdt_ctl_design: `hdtorquectl design` (controller design from a model; no daemon involved).
add_library(hdt_ctl_design STATIC design_command.cpp)
target_include_directories(hdt_ctl_design PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(hdt_ctl_design PUBLIC hdt_control_yaml hdt_common hdt_ctl)
hdt_warnings(hdt_ctl_design)

add_executable(hdtorquectl hdtorquectl.cpp)
target_link_libraries(hdtorquectl PRIVATE hdt_ctl hdt_ctl_design hdt_common hdt_ident)
hdt_warnings(hdtorquectl)

if(HDT_BUILD_BENCHMARKS)
  add_executable(hdtorque-ctl-bench ctl_bench.cpp)
  target_link_libraries(hdtorque-ctl-bench PRIVATE hdt_ctl benchmark::benchmark Threads::Threads)
  hdt_warnings(hdtorque-ctl-bench)
endif()

# hdt_ctl: the control socket (server embedded by hdtorqued, client, protocol, rendering).
# hdtorquectl/: the command-line client (hdt_ctl_cli and the program).
add_library(hdt_ctl STATIC control_protocol.cpp control_render.cpp control_handler.cpp control_server_config.cpp
            control_server.cpp control_client.cpp runtime_dir.cpp
            axis_arg.cpp json_reader.cpp)
target_include_directories(hdt_ctl PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(hdt_ctl PUBLIC hdt_common Threads::Threads PRIVATE hdtorque::exchange)
hdt_warnings(hdt_ctl)

add_subdirectory(hdtorquectl)

if(HDT_BUILD_BENCHMARKS)
  add_executable(hdtorque-ctl-bench ctl_bench.cpp)
  target_link_libraries(hdtorque-ctl-bench PRIVATE hdt_ctl benchmark::benchmark Threads::Threads)
  hdt_warnings(hdtorque-ctl-bench)
endif()

# hdtorqued: the real-time torque-control service.
#   hdt_daemon_core: configuration, the RT cycle (injectable I/O), telemetry — no sockets.
#   hdtorqued: the program (sockets, start-up/shutdown/fault sequences, control socket, systemd).
add_library(hdt_daemon_core STATIC daemon_config.cpp controller_binding.cpp cycle.cpp)
target_include_directories(hdt_daemon_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(hdt_daemon_core PUBLIC hdt_common hdt_rt hdt_control hdt_control_yaml)
hdt_warnings(hdt_daemon_core)

# hdtorqued: the real-time torque-control service.
#   hdt_daemon_config: the validated configuration (+ binding to the control library's loaders).
#   hdt_daemon_core:   the RT bus cycle with injectable clock and frame I/O, the CST PDO layout,
#                      the start-up configuration of an axis, the shutdown sequence, and the per-axis
#                      supervisor phase machine with injected actions and clock — no sockets.
#   hdtorqued:         the program (sockets, sequences, telemetry, control socket, systemd).
add_library(hdt_daemon_config STATIC daemon_config.cpp controller_binding.cpp harmonic_publisher.cpp ident_run.cpp external_reference.cpp)
target_include_directories(hdt_daemon_config PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(hdt_daemon_config PUBLIC hdt_common hdt_control hdt_control_yaml hdt_ctl hdt_exchange hdt_rt)
hdt_warnings(hdt_daemon_config)
# The sensor tare kept in the state directory (hdtorquectl tare).
target_sources(hdt_daemon_config PRIVATE tare_store.cpp state_file.cpp)
# The AFC warm-start map kept in the state directory (hdtorquectl afc save, clean stop).
target_sources(hdt_daemon_config PRIVATE afc_map_store.cpp)

add_library(hdt_daemon_core STATIC cycle.cpp cst_pdo_layout.cpp boot_config.cpp eds_check.cpp shutdown.cpp
            axis_supervisor.cpp axis_waiting.cpp)
target_include_directories(hdt_daemon_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(hdt_daemon_core PUBLIC hdt_daemon_config hdt_rt hdt_cia402 hdt_canopen)
hdt_warnings(hdt_daemon_core)

add_executable(hdtorqued main.cpp service.cpp socket_io.cpp control_handler.cpp telemetry_writer.cpp
               afc_map_service.cpp)
target_link_libraries(hdtorqued PRIVATE hdt_daemon_core hdt_ident hdt_ctl hdt_can hdt_canopen hdt_cia402
                      spdlog::spdlog PkgConfig::SYSTEMD Threads::Threads)
hdt_warnings(hdtorqued)
install(TARGETS hdtorqued RUNTIME DESTINATION ${CMAKE_INSTALL_SBINDIR})

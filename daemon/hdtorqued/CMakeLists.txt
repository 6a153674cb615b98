# hdtorqued: the real-time torque-control service (its configuration: daemon/config).
#   hdt_daemon_core:   the bus cycle's configuration (cycle_binding), the start-up configuration of
#                      an axis, the shutdown sequence, and the per-axis supervisor phase machine with
#                      injected actions and clock — no sockets; on hdt_bus_cycle (daemon/cycle).
#   hdtorqued:         the program (sockets, sequences, telemetry, control socket, systemd).
add_library(hdt_daemon_core STATIC cycle_binding.cpp boot_config.cpp eds_check.cpp shutdown.cpp
            axis_supervisor.cpp axis_waiting.cpp)
target_include_directories(hdt_daemon_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(hdt_daemon_core PUBLIC hdt_daemon_config hdt_axis_law hdt_bus_cycle hdt_rt hdt_cia402 hdt_canopen)
hdt_warnings(hdt_daemon_core)

add_executable(hdtorqued main.cpp service.cpp socket_io.cpp control_facade.cpp telemetry_writer.cpp
               afc_map_service.cpp service_bus.cpp axis_runtimes.cpp ident_jobs.cpp)
target_link_libraries(hdtorqued PRIVATE hdt_daemon_core hdt_ident hdt_ctl hdt_can hdt_canopen hdt_canopen_socket hdt_cia402
                      spdlog::spdlog PkgConfig::SYSTEMD Threads::Threads)
hdt_warnings(hdtorqued)
install(TARGETS hdtorqued RUNTIME DESTINATION ${CMAKE_INSTALL_SBINDIR})

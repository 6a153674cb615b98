# hdt_axis_law: the torque law of one axis (TorqueLaw behind the AxisLaw interface the bus cycle
# calls), the external reference, the harmonic publisher, the identification run's RT half and the
# guard's log lines. It builds on the configuration (hdt_daemon_config), never the other way round.
add_library(hdt_axis_law STATIC torque_law.cpp guard_log.cpp external_reference.cpp harmonic_publisher.cpp ident_run.cpp)
target_include_directories(hdt_axis_law PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(hdt_axis_law PUBLIC hdt_daemon_config hdt_common hdt_control hdt_control_design hdt_ctl hdt_exchange hdt_rt)
hdt_warnings(hdt_axis_law)

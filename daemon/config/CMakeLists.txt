# hdt_daemon_config: hdtorqued's validated configuration (DaemonConfig, FILE:LINE: key.path: reason),
# the binding of the law's and the exchange's sections (law_binding, external_reference_config: the
# controller config, the AFC gain check), and the files kept in the state directory (the sensor tare,
# the AFC warm-start map, one atomic writer). It never includes the law (daemon/law) or the cycle
# (daemon/cycle): both are built from it by the service (daemon/hdtorqued).
add_library(hdt_daemon_config STATIC daemon_config.cpp law_binding.cpp external_reference_config.cpp
            tare_store.cpp state_file.cpp afc_map_store.cpp)
target_include_directories(hdt_daemon_config PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(hdt_daemon_config PUBLIC hdt_common hdt_control hdt_control_yaml hdt_ctl hdt_exchange hdt_rt)
hdt_warnings(hdt_daemon_config)

# Tests of daemon/rt and daemon/hdtorqued.
hdt_add_test(NAME test_daemon_rt SOURCES rt_test.cpp LIBS hdt_rt LABEL unit)
hdt_add_test(NAME test_daemon_cycle SOURCES cycle_test.cpp LIBS hdt_daemon_core LABEL unit)
# The whole RT cycle with the product's law: no allocation, no page fault after a warm-up. Its own
# replacements of malloc & co. and of operator new/delete (not hdt_test_alloc_counter).
hdt_add_test(NAME test_daemon_whole_cycle SOURCES whole_cycle_test.cpp LIBS hdt_daemon_core LABEL unit)
hdt_add_test(NAME test_daemon_ident_run SOURCES ident_run_test.cpp LIBS hdt_daemon_core hdt_test_alloc_counter LABEL unit)
hdt_add_test(NAME test_daemon_axis_supervisor SOURCES axis_supervisor_test.cpp LIBS hdt_daemon_core LABEL unit)
# What status says an axis waits for and its last error.
hdt_add_test(NAME test_daemon_axis_status SOURCES axis_status_test.cpp LIBS hdt_daemon_core LABEL unit)
hdt_add_test(NAME test_daemon_config SOURCES config_test.cpp LIBS hdt_daemon_config LABEL unit)
hdt_add_test(NAME test_daemon_vcan SOURCES vcan_daemon_test.cpp LIBS hdt_test_support LABEL vcan TIMEOUT 900)
add_dependencies(test_daemon_config hdtorqued)
target_compile_definitions(test_daemon_config PRIVATE HDT_ETC_CONFIG_SRC="${HDT_ETC_CONFIG_SRC}")
add_dependencies(test_daemon_vcan hdtorqued hd-vdrive hdtorquectl hdtorque-sim)
# The telemetry CSV as hdtorqued's recorder writes it (TelemetryWriter is part of the program: its one
# source is compiled in), read back by column name with the vcan tests' reader.
hdt_add_test(NAME test_daemon_telemetry SOURCES telemetry_test.cpp ${PROJECT_SOURCE_DIR}/daemon/hdtorqued/telemetry_writer.cpp
             LIBS hdt_daemon_core hdt_test_support LABEL unit)
hdt_add_test(NAME test_daemon_gain_check SOURCES gain_check_test.cpp LIBS hdt_axis_law LABEL unit)
# The torque path in closed loop in process: BusCycle + TorqueLaw + the simulated actuator (stop ramp,
# missed samples, run-time reference changes).
hdt_add_test(NAME test_daemon_torque_path SOURCES torque_path_test.cpp LIBS hdt_daemon_core hdt_plant LABEL unit TIMEOUT 300)
# hdtorquectl identify against hd-vdrive plants the daemon is not told about (config/scenarios/ident_*.yaml).
hdt_add_test(NAME test_daemon_vcan_identify SOURCES vcan_identify_test.cpp LIBS hdt_test_support LABEL vcan TIMEOUT 3600)
add_dependencies(test_daemon_vcan_identify hdtorqued hd-vdrive hdtorquectl)
# Commissioning end to end: identify a drive whose first resonance is 30 % low, design from the model,
# check the configuration, and run the redesigned controller with and without DOB-AFC on that plant.
hdt_add_test(NAME test_daemon_vcan_commissioning SOURCES vcan_commissioning_test.cpp LIBS hdt_test_support hdt_control_design
             LABEL vcan TIMEOUT 3600)
add_dependencies(test_daemon_vcan_commissioning hdtorqued hd-vdrive hdtorquectl)
# reference.type external in closed loop in process: BusCycle + TorqueLaw + an exchange segment in
# ordinary memory + a client writing between cycles + the simulated actuator.
hdt_add_test(NAME test_daemon_external_reference SOURCES external_reference_test.cpp LIBS hdt_daemon_core hdt_plant LABEL unit)
# reference.type external with real processes on vcan_ext: hd-vdrive, hdtorqued and client processes
# built on include/hdtorque/client.h (latency in cycles from the bus, client killed, new client).
add_executable(hdtorque-exchange-test-client exchange_test_client.cpp)
target_include_directories(hdtorque-exchange-test-client PRIVATE ${PROJECT_SOURCE_DIR})
set_target_properties(hdtorque-exchange-test-client PROPERTIES CXX_STANDARD 17 CXX_STANDARD_REQUIRED ON)
target_link_libraries(hdtorque-exchange-test-client PRIVATE hdtorque::client rt)
hdt_warnings(hdtorque-exchange-test-client)
hdt_add_test(NAME test_daemon_vcan_external SOURCES vcan_external_test.cpp LIBS hdt_test_support LABEL vcan TIMEOUT 1800)
add_dependencies(test_daemon_vcan_external hdtorqued hd-vdrive hdtorquectl hdtorque-exchange-test-client)
# The CST PDO layout (one description for the start-up mapping and the cycle's codecs), the start-up
# configuration of an axis as data, and the shutdown sequence on a virtual clock with scripted I/O.
hdt_add_test(NAME test_daemon_cst_pdo_layout SOURCES cst_pdo_layout_test.cpp LIBS hdt_daemon_core hdt_test_alloc_counter LABEL unit)
hdt_add_test(NAME test_daemon_boot_config SOURCES boot_config_test.cpp LIBS hdt_daemon_core LABEL unit)
hdt_add_test(NAME test_daemon_eds_check SOURCES eds_check_test.cpp LIBS hdt_daemon_core LABEL unit)
hdt_add_test(NAME test_daemon_shutdown SOURCES shutdown_test.cpp LIBS hdt_daemon_core LABEL unit)
# Torque units and configurable process data: gear and rated-torque source in the 0x6071 scaling,
# position and sensor sources (TPDO2 when TPDO1 is full), the tare in the RT cycle.
hdt_add_test(NAME test_daemon_units SOURCES units_test.cpp LIBS hdt_daemon_core LABEL unit)
# The torque sensor on its own CiA 404 node: configuration, layout, cycle pairing, supervisor, boot.
hdt_add_test(NAME test_daemon_sensor_node SOURCES sensor_node_test.cpp ${PROJECT_SOURCE_DIR}/daemon/hdtorqued/telemetry_writer.cpp
             LIBS hdt_daemon_core hdt_vdrive LABEL unit)
# The two vendor drives hd-vdrive emulates from their EDS files, with the shipped config/drives/*.yaml:
# boot, torque scaling, the demo experiment with DOB-AFC (h2 at least 30 dB down).
hdt_add_test(NAME test_daemon_vcan_drives SOURCES vcan_drives_test.cpp LIBS hdt_test_support hdt_control_design
             LABEL vcan TIMEOUT 900)
add_dependencies(test_daemon_vcan_drives hdtorqued hd-vdrive hdtorquectl)
# The AFC warm-start map file (afc_map_store.h): round trip, version, cut-short and corrupt files, mismatch rules.
hdt_add_test(NAME test_daemon_afc_map_store SOURCES afc_map_store_test.cpp LIBS hdt_daemon_config hdt_test_support LABEL unit)
# The AFC warm start over vcan2: save, restart on the same drive, a map of another drive and phase.
hdt_add_test(NAME test_daemon_vcan_warm_start SOURCES vcan_warm_start_test.cpp LIBS hdt_control_design hdt_test_support LABEL vcan TIMEOUT 900)
add_dependencies(test_daemon_vcan_warm_start hdtorqued hd-vdrive hdtorquectl)

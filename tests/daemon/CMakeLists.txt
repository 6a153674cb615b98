# Tests of daemon/rt and daemon/hdtorqued.
hdt_add_test(NAME test_daemon_rt SOURCES rt_test.cpp LIBS hdt_rt LABEL unit)
hdt_add_test(NAME test_daemon_cycle SOURCES cycle_test.cpp LIBS hdt_daemon_core LABEL unit)
hdt_add_test(NAME test_daemon_config SOURCES config_test.cpp LIBS hdt_daemon_config LABEL unit)
hdt_add_test(NAME test_daemon_vcan SOURCES vcan_daemon_test.cpp LIBS hdt_test_support LABEL vcan TIMEOUT 900)
add_dependencies(test_daemon_config hdtorqued)
add_dependencies(test_daemon_vcan hdtorqued hd-vdrive hdtorquectl hdtorque-sim)

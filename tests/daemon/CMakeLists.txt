# Tests of daemon/rt and daemon/hdtorqued.
hdt_add_test(NAME test_daemon_rt SOURCES rt_test.cpp LIBS hdt_rt LABEL unit)

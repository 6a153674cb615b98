# Tests of the shared-memory torque exchange (daemon/exchange, clients/).
hdt_add_test(NAME test_exchange_layout SOURCES exchange_layout_test.cpp LIBS hdt_exchange LABEL unit)
hdt_add_test(NAME test_exchange_rt SOURCES exchange_rt_test.cpp LIBS hdt_exchange LABEL unit)
hdt_add_test(NAME test_exchange_freshness SOURCES freshness_test.cpp LIBS hdt_exchange LABEL unit)
hdt_add_test(NAME test_exchange_segment SOURCES exchange_segment_test.cpp LIBS hdt_exchange hdt_daemon_config LABEL unit TIMEOUT 180)
# Writer/reader threads hammering both seqlock blocks; also run under ThreadSanitizer (tools/tsan.sh).
hdt_add_test(NAME exchange_stress_test SOURCES exchange_stress_test.cpp LIBS hdt_exchange LABEL unit TIMEOUT 300)
add_dependencies(test_exchange_segment hdtorque-impedance-example)
# hdtorque-arm-client against a stand-in RT side on two instances' segments (latency as recorded).
hdt_add_test(NAME test_exchange_arm_client SOURCES arm_client_test.cpp LIBS hdt_exchange hdt_daemon_config LABEL unit TIMEOUT 120)
add_dependencies(test_exchange_arm_client hdtorque-arm-client)

# Tests of the shared-memory torque exchange (daemon/exchange, clients/).
hdt_add_test(NAME test_exchange_layout SOURCES exchange_layout_test.cpp LIBS hdt_exchange LABEL unit)
hdt_add_test(NAME test_exchange_rt SOURCES exchange_rt_test.cpp LIBS hdt_exchange LABEL unit)
hdt_add_test(NAME test_exchange_freshness SOURCES freshness_test.cpp LIBS hdt_exchange LABEL unit)
hdt_add_test(NAME test_exchange_segment SOURCES exchange_segment_test.cpp LIBS hdt_exchange hdtorque::client hdt_axis_law LABEL unit TIMEOUT 180)
# Writer/reader threads hammering both seqlock blocks; also run under ThreadSanitizer (tools/tsan.sh).
hdt_add_test(NAME exchange_stress_test SOURCES exchange_stress_test.cpp LIBS hdt_exchange LABEL unit TIMEOUT 300)
add_dependencies(test_exchange_segment hdtorque-impedance-example)
# hdtorque-arm-client against a stand-in RT side on two instances' segments (latency as recorded).
hdt_add_test(NAME test_exchange_arm_client SOURCES arm_client_test.cpp LIBS hdt_exchange hdt_axis_law LABEL unit TIMEOUT 120)
add_dependencies(test_exchange_arm_client hdtorque-arm-client)
# The installed client ABI (component client) built against from outside: the example clients as a
# project of their own, with find_package(hdtorque) and with pkg-config, from a temporary prefix.
# Main build only (not with HDT_SANITIZERS): it builds with the plain compiler whatever this build's
# flags are, so the sanitizer builds would only repeat it.
if(NOT HDT_SANITIZERS)
  add_test(NAME Exchange.installed_client_package_builds_the_examples_out_of_tree
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/check_client_package.sh ${PROJECT_SOURCE_DIR} ${CMAKE_BINARY_DIR}
                   "${CMAKE_COMMAND}" "${CMAKE_CXX_COMPILER}" "${CMAKE_GENERATOR}" "${CMAKE_MAKE_PROGRAM}"
                   "${PKG_CONFIG_EXECUTABLE}")
  # Runs the build's install scripts, like the install tests in tests/ops: not at the same time.
  set_tests_properties(Exchange.installed_client_package_builds_the_examples_out_of_tree
                       PROPERTIES LABELS unit TIMEOUT 120 RESOURCE_LOCK hdt_install)
endif()

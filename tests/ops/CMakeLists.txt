# Operations tests (label unit, no CAN): control socket server + hdtorquectl end to end over a real
# UNIX socket with a fake handler, the systemd unit, install into a temporary prefix.
hdt_add_test(NAME ops_control_protocol_test SOURCES control_protocol_test.cpp LIBS hdt_ctl LABEL unit)
hdt_add_test(NAME ops_control_server_test SOURCES control_server_test.cpp LIBS hdt_ctl hdt_common LABEL unit)
add_dependencies(ops_control_protocol_test hdtorquectl)
add_dependencies(ops_control_server_test hdtorquectl)

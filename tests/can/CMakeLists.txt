# drivers/can tests. Unit: no bus (runs on any kernel, including one without CAN).
# vcan: real SocketCAN on vcan interfaces set up by tools/vcan-run.sh (vcan0..3, vcan_txq, vcan_flap).
hdt_add_test(NAME test_can_unit
  SOURCES test_can_format.cpp test_can_filter.cpp test_can_error_frame.cpp test_can_socket_unit.cpp
  LIBS hdt_can
  LABEL unit)
hdt_add_test(NAME test_can_vcan
  SOURCES test_can_vcan.cpp
  LIBS hdt_can
  LABEL vcan
  TIMEOUT 120)

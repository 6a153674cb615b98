# Fault matrix over vcan0: hdtorqued and hd-vdrive as real processes, faults injected by signals, the
# drive's control socket, a raw CAN socket, cangen and ip link; reactions measured in SYNC cycles from
# a capture taken by the test's own raw socket. Table: docs/fault-matrix.md.
hdt_add_test(NAME fault_matrix_vcan SOURCES fault_matrix_vcan_test.cpp LABEL vcan TIMEOUT 300)
add_dependencies(fault_matrix_vcan hdtorqued hd-vdrive hdtorquectl)

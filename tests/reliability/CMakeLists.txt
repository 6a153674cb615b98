# Fault matrix over vcan0: hdtorqued and hd-vdrive as real processes, faults injected by signals, the
# drive's control socket, a raw CAN socket, cangen and ip link; reactions measured in SYNC cycles from
# a capture taken by the test's own raw socket. Table: docs/fault-matrix.md.
hdt_add_test(NAME fault_matrix_vcan SOURCES fault_matrix_vcan_test.cpp LIBS hdt_test_support LABEL vcan TIMEOUT 300)
add_dependencies(fault_matrix_vcan hdtorqued hd-vdrive hdtorquectl)

# The master dies (SIGKILL) and is started again with the same command line, as systemd's Restart=
# does: back to control without manual steps, zero torque until it has configured and enabled the
# drive itself; exit codes against the unit's Restart= policy; the shipped unit under a real systemd
# (systemd_restart_vcan.sh, run by the test). docs/fault-matrix.md, docs/operations.md.
hdt_add_test(NAME master_restart_vcan SOURCES master_restart_vcan_test.cpp LIBS hdt_test_support LABEL vcan
              TIMEOUT 600)
add_dependencies(master_restart_vcan hdtorqued hd-vdrive hdtorquectl)

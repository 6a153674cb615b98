# Virtual drive. Unit: the transport-free VirtualDrive frame by frame, the EDS against the code, config.
hdt_add_test(NAME vdrive_test SOURCES vdrive_test.cpp LIBS hdt_vdrive LABEL unit)

# vcan: hd-vdrive as a process against an independent master (python3-can, Debian's /usr/bin/python3) on
# vcan1. Run through tools/vcan-run.sh (user-mode Linux where the kernel has no CAN).
add_test(NAME vdrive_master_vcan
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/vdrive_master_test.py $<TARGET_FILE:hd-vdrive>)
set_tests_properties(vdrive_master_vcan PROPERTIES LABELS vcan TIMEOUT 300 ENVIRONMENT "HDT_VDRIVE_IFACE=vcan1")
hdt_add_test(NAME vdrive_alloc_test SOURCES vdrive_alloc_test.cpp LIBS hdt_vdrive hdt_test_alloc_counter LABEL unit)

# vcan: hd-vdrive emulating the fixture vendor drives (--eds tests/data/eds/*_cst.eds --profile
# config/drives/*-vdrive.yaml), one boot per drive, against the same python3-can master.
add_test(NAME vdrive_eds_vcan
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/vdrive_eds_test.py $<TARGET_FILE:hd-vdrive>)
set_tests_properties(vdrive_eds_vcan PROPERTIES LABELS vcan TIMEOUT 300 ENVIRONMENT "HDT_VDRIVE_IFACE=vcan1")
# Drive profile (hd-vdrive --profile): parser, checks against the EDS, exit status of the program.
hdt_add_test(NAME vdrive_profile_test SOURCES drive_profile_test.cpp LIBS hdt_vdrive LABEL unit)
add_dependencies(vdrive_profile_test hd-vdrive)

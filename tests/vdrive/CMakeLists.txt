# Virtual drive. Unit: the transport-free VirtualDrive frame by frame, the EDS against the code, config.
hdt_add_test(NAME vdrive_test SOURCES vdrive_test.cpp LIBS hdt_vdrive LABEL unit)

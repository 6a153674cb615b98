# Unit tests of hdt_canopen (no bus) and vcan tests against independent python3-can peers.
hdt_add_test(NAME canopen_codec_test SOURCES codec_test.cpp LIBS hdt_canopen LABEL unit)
hdt_add_test(NAME canopen_sdo_test SOURCES sdo_client_test.cpp sdo_server_test.cpp LIBS hdt_canopen LABEL unit)
hdt_add_test(NAME canopen_pdo_test SOURCES pdo_test.cpp LIBS hdt_canopen LABEL unit)
hdt_add_test(NAME canopen_boot_test SOURCES boot_test.cpp LIBS hdt_canopen LABEL unit)
hdt_add_test(NAME canopen_error_control_test SOURCES error_control_test.cpp LIBS hdt_canopen LABEL unit)
hdt_add_test(NAME canopen_frame_log_test SOURCES frame_log_test.cpp LIBS hdt_canopen LABEL unit)
hdt_add_test(NAME canopen_eds_test SOURCES eds_test.cpp LIBS hdt_canopen LABEL unit)
hdt_add_test(NAME canopen_boot_config_yaml_test SOURCES boot_config_yaml_test.cpp LIBS hdt_canopen LABEL unit)
hdt_add_test(NAME canopen_vcan_master_test SOURCES vcan_master_test.cpp
  LIBS hdt_canopen_socket hdt_cia402 LABEL vcan TIMEOUT 300)
hdt_add_test(NAME canopen_vcan_device_test SOURCES vcan_device_test.cpp
  LIBS hdt_canopen_socket hdt_cia402 LABEL vcan TIMEOUT 300)
if(TARGET hd-vdrive)
  hdt_add_test(NAME canopen_vcan_vdrive_test SOURCES vcan_vdrive_test.cpp
    LIBS hdt_canopen_socket hdt_cia402 LABEL vcan TIMEOUT 300)
  add_dependencies(canopen_vcan_vdrive_test hd-vdrive)
endif()
hdt_add_test(NAME canopen_garbage_test SOURCES garbage_test.cpp LIBS hdt_canopen hdt_cia402 LABEL unit)

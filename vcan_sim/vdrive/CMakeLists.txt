# hdt_vdrive: the virtual CiA 402 drive, transport-free (object dictionary, NMT, SDO, PDO, CiA 402, safety,
# fault injection, plant). hd-vdrive: the program that puts it on a SocketCAN interface.
add_library(hdt_vdrive STATIC drive_profile.cpp sensor_node.cpp vdrive_config.cpp virtual_drive.cpp)
target_include_directories(hdt_vdrive PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(hdt_vdrive PUBLIC hdt_plant hdt_canopen hdt_cia402 hdt_common)
hdt_warnings(hdt_vdrive)

add_executable(hd-vdrive main.cpp)
target_link_libraries(hd-vdrive PRIVATE hdt_vdrive hdt_can)
hdt_warnings(hd-vdrive)

# hdt_cia402: CiA 402 drive state machine, master side (RT loop) and device side (virtual drive).
add_library(hdt_cia402 STATIC cia402.cpp device.cpp master.cpp)
target_include_directories(hdt_cia402 PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(hdt_cia402 PUBLIC hdt_canopen)
hdt_warnings(hdt_cia402)

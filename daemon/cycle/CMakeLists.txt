# hdt_bus_cycle: the RT loop of one CAN bus (BusCycle: read -> update -> write) with injectable
# clock and frame I/O, on its own narrow BusCycleConfig, the CST PDO layout and the master heartbeat.
# It defines the two interfaces it calls once per axis and cycle: the law (axis_law.h: AxisLaw) and
# the reference source (reference_source.h: ReferenceSource), which daemon/law implements.
add_library(hdt_bus_cycle STATIC cycle.cpp cst_pdo_layout.cpp)
target_include_directories(hdt_bus_cycle PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(hdt_bus_cycle PUBLIC hdt_rt hdt_cia402 hdt_canopen)
hdt_warnings(hdt_bus_cycle)

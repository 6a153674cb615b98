# hdt_sim: closed loop of controller + simulated plant in the CAN cycle order (no bus);
# hdtorque-sim: its command line.
add_library(hdt_sim STATIC sim.cpp)
target_include_directories(hdt_sim PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(hdt_sim PUBLIC hdt_control hdt_control_design hdt_control_yaml hdt_plant hdt_common)
hdt_warnings(hdt_sim)

add_executable(hdtorque-sim hdtorque_sim.cpp)
target_link_libraries(hdtorque-sim PRIVATE hdt_sim)
hdt_warnings(hdtorque-sim)
install(TARGETS hdtorque-sim RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

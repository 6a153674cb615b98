# hdt_rt: real-time building blocks with no bus (setup steps, monotonic wait, lock-free SPSC ring,
# mailbox, latency histograms) and the hdtorque-latency tool.
add_library(hdt_rt STATIC rt_setup.cpp clock.cpp histogram.cpp)
target_include_directories(hdt_rt PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(hdt_rt PUBLIC Threads::Threads)
hdt_warnings(hdt_rt)

add_executable(hdtorque-latency hdtorque_latency.cpp)
target_link_libraries(hdtorque-latency PRIVATE hdt_rt hdt_common)
hdt_warnings(hdtorque-latency)
install(TARGETS hdtorque-latency RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

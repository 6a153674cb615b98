# Helpers shared by the test programs (never linked into the product).
#   hdt_test_support       child processes, a raw-socket bus capture, text files, the telemetry CSV,
#                          hd-vdrive's control socket
#   law_loop.h             (header only) one axis's TorqueLaw in the real BusCycle on a simulated drive
#   stepped_test_law.h     (header only) a base for the cycle tests' simple laws (step, reset, hold events)
#   cia402_statusword.h    (header only) the CiA 402 state machine of the simulated drives
#   hdt_test_alloc_counter the replacement global operator new that counts allocations. An OBJECT
#                          library on purpose: the replacement must be linked into the program exactly
#                          once, and an object (unlike a static archive member) always is.
add_library(hdt_test_support STATIC bus_capture.cpp child_process.cpp telemetry_csv.cpp text_util.cpp
            vdrive_control.cpp)
target_include_directories(hdt_test_support PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(hdt_test_support PUBLIC GTest::gtest Threads::Threads)
hdt_warnings(hdt_test_support)

add_library(hdt_test_alloc_counter OBJECT alloc_counter.cpp)
target_include_directories(hdt_test_alloc_counter PUBLIC ${PROJECT_SOURCE_DIR})
hdt_warnings(hdt_test_alloc_counter)

hdt_add_test(NAME test_support SOURCES support_test.cpp LIBS hdt_test_support LABEL unit)

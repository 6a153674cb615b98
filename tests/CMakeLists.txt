# Tests. Label `unit`: no bus, microseconds to seconds. Label `vcan`: real PF_CAN sockets on a vcan
# interface (HDT_VCAN_IFACE, default vcan0), run by tools/vcan-run.sh natively or under user-mode Linux.
include(GoogleTest)

set(HDT_TEST_DATA_DIR ${CMAKE_CURRENT_SOURCE_DIR}/data)

# hdt_add_test(NAME name SOURCES a.cpp ... LIBS lib ... LABEL unit|vcan [TIMEOUT s])
function(hdt_add_test)
  cmake_parse_arguments(T "" "NAME;LABEL;TIMEOUT" "SOURCES;LIBS" ${ARGN})
  if(NOT T_LABEL)
    set(T_LABEL unit)
  endif()
  if(NOT T_TIMEOUT)
    set(T_TIMEOUT 120)
  endif()
  add_executable(${T_NAME} ${T_SOURCES})
  target_link_libraries(${T_NAME} PRIVATE ${T_LIBS} GTest::gtest GTest::gmock GTest::gtest_main Threads::Threads)
  target_compile_definitions(${T_NAME} PRIVATE
    HDT_TEST_DATA_DIR="${HDT_TEST_DATA_DIR}"
    HDT_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    HDT_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
  set_target_properties(${T_NAME} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  hdt_warnings(${T_NAME})
  gtest_discover_tests(${T_NAME} PROPERTIES LABELS ${T_LABEL} TIMEOUT ${T_TIMEOUT} DISCOVERY_TIMEOUT 60)
endfunction()

add_subdirectory(support)
add_subdirectory(common)
add_subdirectory(control)
add_subdirectory(plant)
add_subdirectory(can)
add_subdirectory(canopen)
add_subdirectory(cia402)
add_subdirectory(vdrive)
add_subdirectory(daemon)
add_subdirectory(ops)
add_subdirectory(reliability)

# Clients of hdtorqued's shared-memory torque exchange (docs/client-interface.md). The C++ client is
# one header (cpp/hdtorque_client.h, C++17); its example is built as C++17 to keep it so.
add_executable(hdtorque-impedance-example cpp/examples/impedance_client.cpp)
set_target_properties(hdtorque-impedance-example PROPERTIES CXX_STANDARD 17 CXX_STANDARD_REQUIRED ON)
hdt_warnings(hdtorque-impedance-example)
# One process commanding every joint of a multi-bus arm (tools/arm-demo.sh).
add_executable(hdtorque-arm-client cpp/examples/arm_client.cpp)
set_target_properties(hdtorque-arm-client PROPERTIES CXX_STANDARD 17 CXX_STANDARD_REQUIRED ON)
hdt_warnings(hdtorque-arm-client)
# --version of the examples: the generated version header, when they are built here.
foreach(ex hdtorque-impedance-example hdtorque-arm-client)
  target_include_directories(${ex} PRIVATE ${CMAKE_BINARY_DIR}/generated)
  add_dependencies(${ex} hdt_version_header)
endforeach()

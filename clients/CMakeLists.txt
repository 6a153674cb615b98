# Clients of hdtorqued's shared-memory torque exchange (docs/client-interface.md). The C++ client is
# one public header (include/hdtorque/client.h, target hdtorque::client, C++17); its examples are a
# project of their own (cpp/examples/CMakeLists.txt, also built out of tree against an installed
# hdtorque by the test Exchange.installed_client_package_builds_the_examples_out_of_tree), built
# here as C++17 to keep it so.
add_subdirectory(cpp/examples)
foreach(ex hdtorque-impedance-example hdtorque-arm-client)
  hdt_warnings(${ex})
  # --version of the examples: the generated version header, when they are built here.
  target_include_directories(${ex} PRIVATE ${CMAKE_BINARY_DIR}/generated)
  add_dependencies(${ex} hdt_version_header)
endforeach()

# The C++ example clients, a project of their own: how a robot's controller builds against an
# installed hdtorque (docs/client-interface.md, "Building against an installed hdtorque"):
#   cmake -S clients/cpp/examples -B build-examples -DCMAKE_PREFIX_PATH=/usr   (or the install prefix)
#   cmake --build build-examples
# Also built inside hdtorque's own tree (clients/CMakeLists.txt), where hdtorque::client is the
# in-tree target. Both are C++17.
if(NOT TARGET hdtorque::client)
  cmake_minimum_required(VERSION 3.16)
  project(hdtorque-examples LANGUAGES CXX)
  find_package(hdtorque CONFIG REQUIRED)
endif()

# A 1 kHz joint impedance loop on one axis.
add_executable(hdtorque-impedance-example impedance_client.cpp)
# One process commanding every joint of a multi-bus arm (tools/arm-demo.sh).
add_executable(hdtorque-arm-client arm_client.cpp)
foreach(ex hdtorque-impedance-example hdtorque-arm-client)
  set_target_properties(${ex} PROPERTIES CXX_STANDARD 17 CXX_STANDARD_REQUIRED ON CXX_EXTENSIONS OFF)
  target_link_libraries(${ex} PRIVATE hdtorque::client)
endforeach()

# The public headers: the client ABI of hdtorqued's shared-memory torque exchange, used from here by
# this tree and installed below ${CMAKE_INSTALL_INCLUDEDIR}/hdtorque with a CMake package and a
# pkg-config file (cmake/Install.cmake, docs/client-interface.md). Header-only, C++17, no project
# headers, no libraries to link.
#   hdtorque::exchange  hdtorque/exchange.h: the segment layout and its seqlock halves (standard
#                       library only); the daemon's side of the exchange (daemon/exchange) builds on it
#   hdtorque::client    hdtorque/client.h: the C++ client (standard library + POSIX/Linux), on
#                       hdtorque::exchange
add_library(hdtorque_exchange INTERFACE)
target_sources(hdtorque_exchange INTERFACE
  FILE_SET HEADERS BASE_DIRS ${CMAKE_CURRENT_SOURCE_DIR} FILES hdtorque/exchange.h)
target_compile_features(hdtorque_exchange INTERFACE cxx_std_17)
set_target_properties(hdtorque_exchange PROPERTIES EXPORT_NAME exchange)
add_library(hdtorque::exchange ALIAS hdtorque_exchange)

add_library(hdtorque_client INTERFACE)
target_sources(hdtorque_client INTERFACE
  FILE_SET HEADERS BASE_DIRS ${CMAKE_CURRENT_SOURCE_DIR} FILES hdtorque/client.h)
target_link_libraries(hdtorque_client INTERFACE hdtorque_exchange)
set_target_properties(hdtorque_client PROPERTIES EXPORT_NAME client)
add_library(hdtorque::client ALIAS hdtorque_client)

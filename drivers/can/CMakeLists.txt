# hdt_can: SocketCAN raw sockets (the only code that touches CAN sockets), kernel filters,
# error-frame decoding and candump-style formatting. No dependency on the rest of the project.
add_library(hdt_can STATIC
  can_socket.cpp
  can_filter.cpp
  can_error_frame.cpp
  can_format.cpp)
target_include_directories(hdt_can PUBLIC ${PROJECT_SOURCE_DIR})
hdt_warnings(hdt_can)

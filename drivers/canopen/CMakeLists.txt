# hdt_canopen: CiA 301 protocol, transport-free (codecs, NMT, SYNC, EMCY, SDO client/server, PDO,
# object dictionary, EDS checker, boot sequence, error control) plus blocking adapters over FrameIo.
add_library(hdt_canopen STATIC
  cob_id.cpp
  nmt.cpp
  sync.cpp
  emcy.cpp
  sdo_abort.cpp
  sdo.cpp
  sdo_server.cpp
  object_dictionary.cpp
  pdo.cpp
  device_pdo.cpp
  error_control.cpp
  frame_io.cpp
  frame_log.cpp
  boot.cpp
  boot_config_yaml.cpp
  boot_plan.cpp
  eds.cpp
  eds_dictionary.cpp)
target_include_directories(hdt_canopen PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(hdt_canopen PUBLIC hdt_common)
hdt_warnings(hdt_canopen)

# FrameIo on a SocketCAN socket (separate so that hdt_canopen itself stays transport-free).
add_library(hdt_canopen_socket STATIC socket_frame_io.cpp)
target_link_libraries(hdt_canopen_socket PUBLIC hdt_canopen hdt_can)
hdt_warnings(hdt_canopen_socket)

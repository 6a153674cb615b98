# hdt_ctl_cli: hdtorquectl's argument parser and its subcommands, one file each (main.cpp dispatches).
add_library(hdt_ctl_cli STATIC cli_args.cpp cli_context.cpp request.cpp status.cpp afc.cpp reference.cpp gain.cpp
            record.cpp fault.cpp tare.cpp design.cpp identify.cpp)
target_include_directories(hdt_ctl_cli PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(hdt_ctl_cli PUBLIC hdt_ctl hdt_control_yaml hdt_common hdt_ident)
hdt_warnings(hdt_ctl_cli)

add_executable(hdtorquectl main.cpp)
target_link_libraries(hdtorquectl PRIVATE hdt_ctl_cli)
hdt_warnings(hdtorquectl)

# Install rules and CPack (owned by the operations engineer).
#
# Layout for an install with prefix /usr (a Debian package, or `cmake --install build --prefix /usr`):
#   /usr/sbin/hdtorqued                      the service (started by systemd, not by users)
#   /usr/bin/hdtorquectl, hd-vdrive, hdtorque-sim, hdtorque-latency   tools users run
#   /lib/systemd/system/hdtorqued.service    the unit
#   /lib/systemd/system/hdtorqued@.service   the template, one instance per CAN bus
#   /usr/lib/sysusers.d/hdtorque.conf        user and group hdtorque
#   /etc/hdtorque/hdtorqued.yaml             the configuration: config/hdtorqued-can0.yaml (interface
#                                            can0, zero torque and AFC off until a reference is chosen)
#   /lib/systemd/network/80-can0.link        can0's transmit queue (128 frames; docs/troubleshooting.md)
#   /usr/share/hdtorque/                     EDS files; plot_bode.py; examples/ (configs, scenarios,
#                                            systemd-networkd)
#   /usr/share/doc/hdtorque/                 operations and troubleshooting guides, README
#   /usr/include/hdtorque/                   the client ABI: exchange.h, client.h (component client)
#   /usr/share/cmake/hdtorque/               its CMake package: find_package(hdtorque), hdtorque::client
#   /usr/share/pkgconfig/hdtorque-client.pc  its pkg-config file
# With any other prefix P everything stays below P: P/etc/hdtorque, P/lib/systemd/system, and the
# unit's ExecStart= and config paths are rewritten to P. The decision is taken at install time, so
# `cmake --install build --prefix /tmp/x` never writes outside /tmp/x.
#
# Debian package: cmake -S . -B build-deb -DCMAKE_BUILD_TYPE=Release -DHDT_BUILD_TESTS=OFF
#                 cmake --build build-deb && (cd build-deb && cpack -G DEB)

set(HDT_SRC ${PROJECT_SOURCE_DIR})

# ---- programs: install whatever targets this tree defines ----------------------------------------
if(TARGET hdtorqued)
  install(TARGETS hdtorqued RUNTIME DESTINATION ${CMAKE_INSTALL_SBINDIR} COMPONENT hdtorque)
endif()
foreach(prog hdtorquectl hd-vdrive hdtorque-sim)
  if(TARGET ${prog})
    install(TARGETS ${prog} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT hdtorque)
  endif()
endforeach()
# (hdtorque-latency is installed by daemon/rt/CMakeLists.txt.)

# ---- data that does not depend on the prefix style ---------------------------------------------
install(FILES ${HDT_SRC}/systemd/hdtorque.sysusers DESTINATION lib/sysusers.d RENAME hdtorque.conf
        COMPONENT hdtorque)
install(FILES ${HDT_SRC}/systemd/networkd/80-can0.network ${HDT_SRC}/systemd/networkd/80-can0.link
              ${HDT_SRC}/systemd/networkd/80-vcan0.netdev ${HDT_SRC}/systemd/networkd/80-vcan0.network
        DESTINATION ${CMAKE_INSTALL_DATAROOTDIR}/hdtorque/examples/systemd-networkd COMPONENT hdtorque)

file(GLOB HDT_EXAMPLE_CONFIGS ${HDT_SRC}/config/*.yaml)
file(GLOB HDT_EDS_FILES ${HDT_SRC}/config/*.eds ${HDT_SRC}/config/*.EDS)
file(GLOB HDT_SCENARIOS ${HDT_SRC}/config/scenarios/*.yaml)
if(HDT_EXAMPLE_CONFIGS)
  install(FILES ${HDT_EXAMPLE_CONFIGS} DESTINATION ${CMAKE_INSTALL_DATAROOTDIR}/hdtorque/examples
          COMPONENT hdtorque)
endif()
if(HDT_SCENARIOS)
  install(FILES ${HDT_SCENARIOS} DESTINATION ${CMAKE_INSTALL_DATAROOTDIR}/hdtorque/examples/scenarios
          COMPONENT hdtorque)
endif()
if(HDT_EDS_FILES)
  install(FILES ${HDT_EDS_FILES} DESTINATION ${CMAKE_INSTALL_DATAROOTDIR}/hdtorque COMPONENT hdtorque)
endif()

file(GLOB HDT_DOCS ${HDT_SRC}/docs/*.md)
foreach(doc ${HDT_SRC}/README.md ${HDT_SRC}/LICENSE)
  if(EXISTS ${doc})
    list(APPEND HDT_DOCS ${doc})
  endif()
endforeach()
if(HDT_DOCS)
  install(FILES ${HDT_DOCS} DESTINATION ${CMAKE_INSTALL_DATAROOTDIR}/doc/hdtorque COMPONENT hdtorque)
endif()

# ---- the unit and /etc: FHS places for prefix /usr, below the prefix otherwise ------------------
# file(INSTALL) honours DESTDIR, which is how CPack stages the package (CPACK_SET_DESTDIR).
# HDT_ETC_CONFIG_SRC (the top-level CMakeLists.txt): config/hdtorqued-can0.yaml.
install(CODE "
  set(_prefix \"\${CMAKE_INSTALL_PREFIX}\")
  if(_prefix STREQUAL \"/usr\")
    set(_etc \"/etc/hdtorque\")
    set(_unitdir \"/lib/systemd/system\")
    set(_netdir \"/lib/systemd/network\")
  else()
    set(_etc \"\${_prefix}/etc/hdtorque\")
    set(_unitdir \"\${_prefix}/lib/systemd/system\")
    set(_netdir \"\${_prefix}/lib/systemd/network\")
  endif()
  # can0's longer transmit queue, applied by systemd-udevd when can0 appears (matches can0 only).
  file(INSTALL DESTINATION \"\${_netdir}\" TYPE FILE
       PERMISSIONS OWNER_READ OWNER_WRITE GROUP_READ WORLD_READ FILES \"${HDT_SRC}/systemd/networkd/80-can0.link\")
  set(_stage \"${CMAKE_BINARY_DIR}/hdt-install-stage\")
  file(MAKE_DIRECTORY \"\${_stage}\")
  # hdtorqued.service (one bus) and the template hdtorqued@.service (one instance per bus).
  foreach(_name hdtorqued.service hdtorqued@.service)
    file(READ \"${HDT_SRC}/systemd/\${_name}\" _unit)
    string(REPLACE \"/usr/sbin/hdtorqued\" \"\${_prefix}/${CMAKE_INSTALL_SBINDIR}/hdtorqued\" _unit \"\${_unit}\")
    string(REPLACE \"/etc/hdtorque/\" \"\${_etc}/\" _unit \"\${_unit}\")
    string(REPLACE \"file:/usr/share/doc/hdtorque/\" \"file:\${_prefix}/${CMAKE_INSTALL_DATAROOTDIR}/doc/hdtorque/\" _unit \"\${_unit}\")
    string(REPLACE \"/usr/share/hdtorque/\" \"\${_prefix}/${CMAKE_INSTALL_DATAROOTDIR}/hdtorque/\" _unit \"\${_unit}\")
    file(WRITE \"\${_stage}/\${_name}\" \"\${_unit}\")
    file(INSTALL DESTINATION \"\${_unitdir}\" TYPE FILE
         PERMISSIONS OWNER_READ OWNER_WRITE GROUP_READ WORLD_READ FILES \"\${_stage}/\${_name}\")
  endforeach()
  if(EXISTS \"${HDT_ETC_CONFIG_SRC}\")
    # The service's configuration: config/hdtorqued-can0.yaml (can0, zero torque, AFC off).
    file(READ \"${HDT_ETC_CONFIG_SRC}\" _cfg)
    set(_cfg \"# Installed from share/hdtorque/examples/hdtorqued-can0.yaml (systemd-networkd example for\\n# can0: 80-can0.network). On vcan0 against hd-vdrive: share/hdtorque/examples/hdtorqued.yaml\\n\${_cfg}\")
    file(WRITE \"\${_stage}/hdtorqued.yaml\" \"\${_cfg}\")
    file(INSTALL DESTINATION \"\${_etc}\" TYPE FILE
         PERMISSIONS OWNER_READ OWNER_WRITE GROUP_READ WORLD_READ FILES \"\${_stage}/hdtorqued.yaml\")
  endif()
" COMPONENT hdtorque)

# ---- the client ABI: public headers, CMake package, pkg-config (component client) ---------------
# What a robot's controller builds against (docs/client-interface.md): include/hdtorque/*.h, the
# package config with the imported INTERFACE targets hdtorque::client and hdtorque::exchange
# (include/CMakeLists.txt) and hdtorque-client.pc. Header-only, hence below share/ (not lib/: no
# architecture). A component of its own: `cmake --install build --component client` installs it
# without anything built (the test Exchange.installed_client_package_builds_the_examples_out_of_tree).
include(CMakePackageConfigHelpers)
set(HDT_CMAKE_PACKAGE_DIR ${CMAKE_INSTALL_DATADIR}/cmake/hdtorque)
set(HDT_PACKAGE_STAGE ${CMAKE_BINARY_DIR}/hdt-package)
install(TARGETS hdtorque_exchange hdtorque_client EXPORT hdtorqueTargets
        FILE_SET HEADERS DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} COMPONENT client)
install(EXPORT hdtorqueTargets NAMESPACE hdtorque:: DESTINATION ${HDT_CMAKE_PACKAGE_DIR} COMPONENT client)
configure_package_config_file(${HDT_SRC}/cmake/hdtorqueConfig.cmake.in ${HDT_PACKAGE_STAGE}/hdtorqueConfig.cmake
                              INSTALL_DESTINATION ${HDT_CMAKE_PACKAGE_DIR})
# 0.x: a minor version may change the client's interface (the layout itself says its version).
write_basic_package_version_file(${HDT_PACKAGE_STAGE}/hdtorqueConfigVersion.cmake VERSION ${PROJECT_VERSION}
                                 COMPATIBILITY SameMinorVersion ARCH_INDEPENDENT)
install(FILES ${HDT_PACKAGE_STAGE}/hdtorqueConfig.cmake ${HDT_PACKAGE_STAGE}/hdtorqueConfigVersion.cmake
        DESTINATION ${HDT_CMAKE_PACKAGE_DIR} COMPONENT client)
# hdtorque-client.pc names the prefix installed to, known at install time (as for the unit above):
# configured now with the placeholder @HDT_PC_PREFIX@ kept, filled in by the install script.
set(HDT_PC_PREFIX "@HDT_PC_PREFIX@")
configure_file(${HDT_SRC}/cmake/hdtorque-client.pc.in ${HDT_PACKAGE_STAGE}/hdtorque-client.pc.in @ONLY)
install(CODE "
  file(READ \"${HDT_PACKAGE_STAGE}/hdtorque-client.pc.in\" _pc)
  string(REPLACE \"@HDT_PC_PREFIX@\" \"\${CMAKE_INSTALL_PREFIX}\" _pc \"\${_pc}\")
  file(WRITE \"${HDT_PACKAGE_STAGE}/hdtorque-client.pc\" \"\${_pc}\")
  file(INSTALL DESTINATION \"\${CMAKE_INSTALL_PREFIX}/${CMAKE_INSTALL_DATADIR}/pkgconfig\" TYPE FILE
       PERMISSIONS OWNER_READ OWNER_WRITE GROUP_READ WORLD_READ FILES \"${HDT_PACKAGE_STAGE}/hdtorque-client.pc\")
" COMPONENT client)

# ---- CPack: a Debian package -----------------------------------------------------------------------
set(CPACK_PACKAGE_NAME hdtorque)
set(CPACK_PACKAGE_VENDOR "hdtorque")
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY
    "Torque control of a harmonic-drive actuator over CANopen with torque-ripple cancellation")
set(CPACK_PACKAGE_DESCRIPTION
    "hdtorqued drives a CiA 402 servo drive in cyclic synchronous torque mode over SocketCAN and\n\
cancels the gear's torque ripple with a disturbance-observer-based adaptive feedforward.\n\
Includes hdtorquectl, the virtual drive hd-vdrive and the closed-loop simulator hdtorque-sim.")
set(CPACK_PACKAGE_CONTACT "hdtorque maintainers <hdtorque@localhost>")
set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_INSTALL_PREFIX /usr)  # the prefix the install scripts see while CPack stages (DESTDIR)
set(CPACK_SET_DESTDIR ON)
set(CPACK_STRIP_FILES ON)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION misc)
set(CPACK_DEBIAN_PACKAGE_PRIORITY optional)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_PACKAGE_DEPENDS "systemd")
set(CPACK_DEBIAN_PACKAGE_RECOMMENDS "can-utils")
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION TRUE)
set(HDT_DEB_CONFFILES ${CMAKE_BINARY_DIR}/deb/conffiles)
file(WRITE ${HDT_DEB_CONFFILES} "/etc/hdtorque/hdtorqued.yaml\n")
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA
    "${HDT_DEB_CONFFILES};${HDT_SRC}/systemd/deb/postinst;${HDT_SRC}/systemd/deb/prerm;${HDT_SRC}/systemd/deb/postrm")
include(CPack)

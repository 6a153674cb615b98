# Operations tests (label unit, no CAN): control socket server + hdtorquectl end to end over a real
# UNIX socket with a fake handler, the systemd unit, install into a temporary prefix.
hdt_add_test(NAME ops_control_protocol_test SOURCES control_protocol_test.cpp LIBS hdt_ctl LABEL unit)
hdt_add_test(NAME ops_control_server_test SOURCES control_server_test.cpp LIBS hdt_ctl hdt_common LABEL unit)
add_dependencies(ops_control_protocol_test hdtorquectl)
add_dependencies(ops_control_server_test hdtorquectl)
# Instance names, the control socket's runtime directory rule, --instance on both command lines.
hdt_add_test(NAME ops_runtime_dir_test SOURCES runtime_dir_test.cpp LIBS hdt_ctl hdt_common LABEL unit)
add_dependencies(ops_runtime_dir_test hdtorquectl hdtorqued)
# hdtorquectl's argument parser; the JSON reader that reads status json back.
hdt_add_test(NAME ops_cli_args_test SOURCES cli_args_test.cpp LIBS hdt_ctl_cli LABEL unit)
hdt_add_test(NAME ops_json_reader_test SOURCES json_reader_test.cpp LIBS hdt_ctl LABEL unit)

# Script tests: what they check is in each script's header.
set(HDT_OPS_BIN_PROGS "")
foreach(prog hdtorquectl hd-vdrive hdtorque-sim hdtorque-latency)
  if(TARGET ${prog})
    list(APPEND HDT_OPS_BIN_PROGS ${prog})
  endif()
endforeach()
set(HDT_OPS_SBIN_PROGS "")
if(TARGET hdtorqued)
  set(HDT_OPS_SBIN_PROGS hdtorqued)
  set(HDT_OPS_UNIT_BINARY $<TARGET_FILE:hdtorqued>)
else()
  # Until the daemon exists, verify the unit against another built program of this tree.
  set(HDT_OPS_UNIT_BINARY $<TARGET_FILE:hdtorquectl>)
endif()
string(REPLACE ";" " " HDT_OPS_BIN_PROGS_STR "${HDT_OPS_BIN_PROGS}")

add_test(NAME Ops.systemd_unit_verifies_and_exposure_is_at_most_2
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/check_systemd_unit.sh ${PROJECT_SOURCE_DIR} ${HDT_OPS_UNIT_BINARY} 2.0)
add_test(NAME Ops.install_into_temporary_prefix_puts_files_where_debian_expects
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/check_install.sh ${PROJECT_SOURCE_DIR} ${CMAKE_BINARY_DIR}
                 "${HDT_OPS_BIN_PROGS_STR}" "${HDT_OPS_SBIN_PROGS}")
add_test(NAME Ops.cpack_builds_a_deb_with_unit_conffile_and_user_creation
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/check_deb_package.sh ${CMAKE_BINARY_DIR} "${HDT_OPS_SBIN_PROGS}")
set_tests_properties(Ops.systemd_unit_verifies_and_exposure_is_at_most_2
                     Ops.install_into_temporary_prefix_puts_files_where_debian_expects
                     Ops.cpack_builds_a_deb_with_unit_conffile_and_user_creation
                     PROPERTIES LABELS unit TIMEOUT 300)
# Every program's --help (EXAMPLES section) and --version (package version, git revision).
set(HDT_OPS_ALL_PROGS "")
foreach(prog hdtorqued hdtorquectl hd-vdrive hdtorque-sim hdtorque-ident hdtorque-latency
             hdtorque-impedance-example hdtorque-arm-client)
  if(TARGET ${prog})
    list(APPEND HDT_OPS_ALL_PROGS ${prog})
  endif()
endforeach()
add_test(NAME Ops.every_program_has_help_with_examples_and_a_version_naming_the_build
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/check_help_version.sh ${CMAKE_RUNTIME_OUTPUT_DIRECTORY}
                 ${PROJECT_VERSION} ${HDT_OPS_ALL_PROGS})
set_tests_properties(Ops.every_program_has_help_with_examples_and_a_version_naming_the_build
                     PROPERTIES LABELS unit TIMEOUT 60 ENVIRONMENT HDT_SOURCE_DIR=${PROJECT_SOURCE_DIR})
# The package test and the install test both run the build's install scripts; not at the same time.
set_tests_properties(Ops.install_into_temporary_prefix_puts_files_where_debian_expects
                     Ops.cpack_builds_a_deb_with_unit_conffile_and_user_creation
                     PROPERTIES RESOURCE_LOCK hdt_install)

# hdtorquectl against the live daemon and virtual drive on vcan (label vcan: tools/vcan-run.sh).
if(TARGET hdtorqued AND TARGET hd-vdrive)
  add_test(NAME Ops.hdtorquectl_against_live_daemon_on_vcan
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/live_hdtorquectl_vcan.sh ${PROJECT_SOURCE_DIR}
                   ${CMAKE_RUNTIME_OUTPUT_DIRECTORY} vcan1)
  set_tests_properties(Ops.hdtorquectl_against_live_daemon_on_vcan PROPERTIES LABELS vcan TIMEOUT 600)
  # Two instances on two buses (vcan2, vcan3): hdtorquectl --instance reaches each; one stopping
  # does not disturb the other.
  hdt_add_test(NAME ops_instances_vcan SOURCES instances_vcan_test.cpp LIBS hdt_test_support hdt_ctl LABEL vcan
               TIMEOUT 600)
  add_dependencies(ops_instances_vcan hdtorqued hd-vdrive hdtorquectl)
endif()

# The arm demo's per-joint summary (tools/plot_arm.py) from synthetic joint CSVs with a known ripple.
add_test(NAME Ops.arm_demo_summary_figures_come_from_the_joint_csvs
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/plot_arm_summary_test.py ${PROJECT_SOURCE_DIR})
set_tests_properties(Ops.arm_demo_summary_figures_come_from_the_joint_csvs PROPERTIES LABELS unit TIMEOUT 120)

# The single-axis demo's summary (tools/plot_demo.py) from a synthetic telemetry CSV with a known ripple.
add_test(NAME Ops.demo_summary_figures_come_from_the_telemetry
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/plot_demo_summary_test.py ${PROJECT_SOURCE_DIR})
set_tests_properties(Ops.demo_summary_figures_come_from_the_telemetry PROPERTIES LABELS unit TIMEOUT 120)

# tests/fuzz: libFuzzer targets, their replay tests, and the RT-exchange stress test.
#
# Each target is one fuzz_<name>.cpp defining LLVMFuzzerTestOneInput. It is built twice:
#   - always with the tests (HDT_BUILD_TESTS): fuzz_replay_<name>, a GoogleTest (label unit) that feeds
#     every file under corpus/<name>/ and regressions/<name>/ to the function — any compiler, so CI
#     replays every known input even without clang;
#   - with HDT_BUILD_FUZZERS=ON (clang only; tools/fuzz.sh): fuzz_<name> in bin/fuzz/, a libFuzzer
#     binary (-fsanitize=fuzzer; the rest of the tree is instrumented by the flags fuzz.sh passes).
set(HDT_FUZZ_TARGETS frame_decoders pdo sdo_client sdo_server error_control cia402 vdrive
    daemon_config control_request exchange_command eds)
set(HDT_FUZZ_LIBS_frame_decoders hdt_canopen hdt_can)
set(HDT_FUZZ_LIBS_pdo hdt_canopen)
set(HDT_FUZZ_LIBS_sdo_client hdt_canopen)
set(HDT_FUZZ_LIBS_sdo_server hdt_canopen)
set(HDT_FUZZ_LIBS_error_control hdt_canopen)
set(HDT_FUZZ_LIBS_cia402 hdt_cia402)
set(HDT_FUZZ_LIBS_vdrive hdt_vdrive)
set(HDT_FUZZ_LIBS_daemon_config hdt_daemon_config)
set(HDT_FUZZ_LIBS_control_request hdt_ctl)
set(HDT_FUZZ_LIBS_exchange_command hdt_exchange)
set(HDT_FUZZ_LIBS_eds hdt_canopen)

foreach(t IN LISTS HDT_FUZZ_TARGETS)
  if(HDT_BUILD_TESTS)
    hdt_add_test(NAME fuzz_replay_${t} SOURCES fuzz_${t}.cpp replay_main.cpp LIBS ${HDT_FUZZ_LIBS_${t}}
                 LABEL unit)
    target_compile_definitions(fuzz_replay_${t} PRIVATE HDT_FUZZ_TARGET="${t}" HDT_FUZZ_SUITE=FuzzReplay_${t})
  endif()
  if(HDT_BUILD_FUZZERS)
    add_executable(fuzz_${t} fuzz_${t}.cpp)
    target_link_libraries(fuzz_${t} PRIVATE ${HDT_FUZZ_LIBS_${t}})
    target_include_directories(fuzz_${t} PRIVATE ${PROJECT_SOURCE_DIR})
    target_compile_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
    target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
    set_target_properties(fuzz_${t} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin/fuzz)
    hdt_warnings(fuzz_${t})
  endif()
endforeach()

if(HDT_BUILD_TESTS)
  # Two threads, millions of operations on SpscRing / Mailbox / LatencyHistogram (see the file).
  hdt_add_test(NAME rt_exchange_stress_test SOURCES rt_exchange_stress_test.cpp LIBS hdt_rt LABEL unit
               TIMEOUT 300)
endif()

if(HDT_BUILD_TESTS)
  # Unit tests for the bugs the fuzzers found (docs/reliability.md).
  hdt_add_test(NAME fuzz_regression_test SOURCES regression_test.cpp LIBS hdt_common hdt_daemon_config LABEL unit)
endif()

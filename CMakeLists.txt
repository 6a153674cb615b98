cmake_minimum_required(VERSION 3.25)
project(hdtorque VERSION 0.1.0 LANGUAGES C CXX)

# ---- options (defaults stated here and in README) ----------------------------------------------
option(HDT_BUILD_TESTS "Build unit and vcan tests" ON)
option(HDT_BUILD_BENCHMARKS "Build Google Benchmark and latency tools" ON)
option(HDT_WERROR "Treat warnings as errors (ON in CI)" OFF)
set(HDT_SANITIZERS "" CACHE STRING "Comma-separated -fsanitize= list, e.g. address,undefined (empty: off)")

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

include(GNUInstallDirs)
include(cmake/Warnings.cmake)
include(cmake/Sanitizers.cmake)

# ---- dependencies: Debian 12 packages only, never downloaded ----------------------------------
find_package(Threads REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(spdlog REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
if(HDT_BUILD_TESTS)
  find_package(GTest REQUIRED)
endif()
if(HDT_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
endif()

# The file installed as /etc/hdtorque/hdtorqued.yaml (cmake/Install.cmake; its test: test_daemon_config).
set(HDT_ETC_CONFIG_SRC ${PROJECT_SOURCE_DIR}/config/hdtorqued-can0.yaml)

# ---- libraries and programs; dependency direction:
#   common <- control, plant, can <- canopen <- cia402 <- vdrive, hdtorqued
#   include (the public client ABI: hdtorque::exchange, hdtorque::client) <- exchange, clients
add_subdirectory(include)
add_subdirectory(common)
add_subdirectory(daemon/control)
add_subdirectory(daemon/design)
add_subdirectory(vcan_sim/plant)
add_subdirectory(drivers/can)
add_subdirectory(drivers/canopen)
add_subdirectory(drivers/cia402)
add_subdirectory(vcan_sim/vdrive)
add_subdirectory(daemon)
add_subdirectory(clients)

if(HDT_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

# libFuzzer targets (clang only, see tools/fuzz.sh) and, with the tests, their replay tests.
option(HDT_BUILD_FUZZERS "Build the libFuzzer targets in tests/fuzz (clang only; see tools/fuzz.sh)" OFF)
if(HDT_BUILD_TESTS OR HDT_BUILD_FUZZERS)
  add_subdirectory(tests/fuzz)
endif()

include(cmake/Install.cmake)

# Programs of the daemon side: hdtorque-sim, hdtorqued, hdtorquectl, benchmarks.
add_subdirectory(sim)
add_subdirectory(hdtorqued)
add_subdirectory(ctl)
if(HDT_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()

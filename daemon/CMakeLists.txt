# Programs of the daemon side: hdtorque-sim, hdtorque-ident, hdtorqued, hdtorquectl, RT helpers, benchmarks.
add_subdirectory(rt)
add_subdirectory(ctl)
add_subdirectory(sim)
add_subdirectory(ident)
add_subdirectory(hdtorqued)
if(HDT_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()

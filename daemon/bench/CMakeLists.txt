# hdtorque-bench: Google Benchmark timings of the RT control path (ControllerStep...).
add_executable(hdtorque-bench hdtorque_bench.cpp)
target_link_libraries(hdtorque-bench PRIVATE hdt_control benchmark::benchmark Threads::Threads)
hdt_warnings(hdtorque-bench)

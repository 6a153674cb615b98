# hdtorque-bench: Google Benchmark timings of the RT control path (ControllerStep...).
add_executable(hdtorque-bench hdtorque_bench.cpp)
target_link_libraries(hdtorque-bench PRIVATE hdt_control_design benchmark::benchmark Threads::Threads)
hdt_warnings(hdtorque-bench)

# hdtorque-exchange-bench: the shared-memory torque exchange (RT cycle cost, write -> RT-visible latency).
add_executable(hdtorque-exchange-bench exchange_bench.cpp)
target_link_libraries(hdtorque-exchange-bench PRIVATE hdt_exchange benchmark::benchmark Threads::Threads)
hdt_warnings(hdtorque-exchange-bench)

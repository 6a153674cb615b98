# hdt_plant: the simulated actuator (P(s), load mechanics, ripple, sensors). Pure computation, no I/O;
# linked by hd-vdrive and hdtorque-sim.
add_library(hdt_plant STATIC plant.cpp)
target_include_directories(hdt_plant PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(hdt_plant PUBLIC hdt_common Eigen3::Eigen)
hdt_warnings(hdt_plant)

if(HDT_BUILD_BENCHMARKS)
  add_executable(hdt-plant-bench plant_bench.cpp)
  target_link_libraries(hdt-plant-bench PRIVATE hdt_plant benchmark::benchmark)
  hdt_warnings(hdt-plant-bench)
endif()

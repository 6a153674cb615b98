// hdt-plant-bench: cost of the plant's RT calls (Google Benchmark). Prints numbers; no pass/fail.
//   build/bin/hdt-plant-bench [--benchmark_filter=...]
#include <benchmark/benchmark.h>

#include <cmath>

#include "vcan_sim/plant/plant.h"

namespace {

using hdtorque::plant::Plant;
using hdtorque::plant::PlantConfig;

// One 1 ms cycle: advance (10 sub-steps of 0.1 ms, two ripple harmonics, moving load) + sample.
void BM_PlantCycle1ms(benchmark::State& state) {
  PlantConfig c;
  c.substep_s = 1e-3 / static_cast<double>(state.range(0));
  Plant p(c, 1);
  double u = 0.0;
  for (auto _ : state) {
    p.advance(u, 1e-3);
    const auto o = p.sample();
    u = -35.4 * std::sin(o.theta_m_rad / 50.0);
    benchmark::DoNotOptimize(o);
  }
  state.SetLabel(std::to_string(state.range(0)) + " sub-steps");
}
BENCHMARK(BM_PlantCycle1ms)->Arg(1)->Arg(10)->Arg(100);

// A cycle whose length changes every call (realtime mode): includes the matrix exponential.
void BM_PlantCycleVaryingDt(benchmark::State& state) {
  PlantConfig c;
  Plant p(c, 1);
  int k = 0;
  for (auto _ : state) {
    p.advance(1.0, (k++ & 1) != 0 ? 1.0e-3 : 1.1e-3);
    benchmark::DoNotOptimize(p.sample());
  }
}
BENCHMARK(BM_PlantCycleVaryingDt);

}  // namespace

BENCHMARK_MAIN();

// Time to build the default multisine (2..250 Hz, every bin, 40 crest rounds) at the loop period
// 1 ms for a period of N samples: what `identify start` spends before the run, off the RT thread.
//   build/bin/hdtorque-ident-bench
#include <benchmark/benchmark.h>

#include "daemon/ident/excitation.h"

namespace {

void BM_MakeMultisine(benchmark::State& st) {
  hdtorque::ident::ExcitationConfig c;
  c.samples_per_period = static_cast<int>(st.range(0));
  std::size_t lines = 0;
  for (auto _ : st) {
    const auto e = hdtorque::ident::make_excitation(c, 1e-3);
    lines = e.lines.size();
    benchmark::DoNotOptimize(e.table.data());
  }
  st.counters["lines"] = static_cast<double>(lines);
}
BENCHMARK(BM_MakeMultisine)->Arg(2000)->Arg(4000)->Arg(8000)->Arg(100000)->Arg(1000000)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();

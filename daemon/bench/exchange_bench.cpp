// hdtorque-exchange-bench: timing of the shared-memory torque exchange (daemon/exchange, Google
// Benchmark). Prints ns per call and, for the latency benchmark, the distribution as counters;
// targets are documented in docs/timing.md, never asserted.
//
//   Exchange_rt_cycle_*        the RT side's per-cycle work: read_command_from_rt() + freshness
//                              step + publish_state_from_rt(), with a new command every cycle
//                              (written by the same thread: the write is included) or none;
//   Exchange_client_write / Exchange_rt_publish   the two seqlock writes alone;
//   Exchange_write_to_rt_visible_latency   a client thread writes a command stamped with
//                              CLOCK_MONOTONIC; an RT thread polling read_command_from_rt() measures
//                              now − stamp when it accepts it (one-way, cache-line transfer between
//                              cores; the same memory path as between processes).
#include <benchmark/benchmark.h>
#include <time.h>

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <memory>
#include <thread>
#include <vector>

#include "daemon/exchange/exchange_rt.h"
#include "daemon/exchange/exchange_segment.h"
#include "daemon/exchange/freshness.h"

namespace ex = hdtorque::exchange;

namespace {

std::uint64_t now_ns() {
  timespec ts{};
  ::clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::uint64_t>(ts.tv_sec) * 1'000'000'000ull + static_cast<std::uint64_t>(ts.tv_nsec);
}

std::unique_ptr<ex::Segment> make_segment(std::uint32_t owner) {
  (void)owner;
  auto seg = std::make_unique<ex::Segment>();
  ex::initialise_segment_non_rt(*seg, "axis0", 1'000'000);
  return seg;
}

// The claim of `seg` as the RT side sees it (token 0, as the commands below carry).
const ex::Claim* claim_of(const ex::Segment* seg) {
  static ex::Claim c;
  c = ex::Claim{seg, 0, 7, 1};
  return &c;
}

ex::Command command(std::uint64_t i, std::uint32_t pid) {
  ex::Command c;
  c.reference_nm = 1.0 + 1e-6 * static_cast<double>(i & 1023);
  c.feedforward_nm = 0.1;
  c.flags = ex::kFlagFeedforward | ex::kFlagAfcOn;
  c.client_pid = pid;
  c.client_seq = i;
  c.client_time_ns = i;
  return c;
}

void rt_cycle(benchmark::State& st, bool new_command) {
  auto seg = make_segment(7);
  ex::ExchangeRt rt(seg.get(), 30.0);
  rt.publish_claim_non_rt(claim_of(seg.get()));
  ex::FreshnessConfig fc;
  ex::FreshnessState fs = ex::freshness_init(fc);
  ex::State s;
  s.afc_count = 2;
  s.afc_harmonic[0] = 2;
  s.afc_harmonic[1] = 4;
  std::uint64_t i = 0;
  for (auto _ : st) {
    if (new_command || i == 0) ex::write_command(seg->command, command(i, 7));
    const ex::CommandRead r = rt.read_command_from_rt();
    ex::FreshnessInput in;
    in.new_command = r.status == ex::ReadStatus::accepted;
    in.command = r.command;
    const ex::FreshnessOutput o = ex::freshness_step_from_rt(fc, fs, in);
    s.cycle = ++i;
    s.reference_nm = o.reference_nm;
    s.source = static_cast<std::uint32_t>(o.source);
    rt.publish_state_from_rt(s);
    benchmark::DoNotOptimize(o);
  }
}

}  // namespace

static void Exchange_rt_cycle_new_command_each_cycle(benchmark::State& st) { rt_cycle(st, true); }
BENCHMARK(Exchange_rt_cycle_new_command_each_cycle);

static void Exchange_rt_cycle_no_new_command(benchmark::State& st) { rt_cycle(st, false); }
BENCHMARK(Exchange_rt_cycle_no_new_command);

static void Exchange_client_write(benchmark::State& st) {
  auto seg = make_segment(7);
  std::uint64_t i = 0;
  for (auto _ : st) ex::write_command(seg->command, command(++i, 7));
  benchmark::DoNotOptimize(seg->command.seq.load());
}
BENCHMARK(Exchange_client_write);

static void Exchange_rt_publish(benchmark::State& st) {
  auto seg = make_segment(7);
  ex::ExchangeRt rt(seg.get(), 30.0);
  rt.publish_claim_non_rt(claim_of(seg.get()));
  ex::State s;
  for (auto _ : st) {
    ++s.cycle;
    rt.publish_state_from_rt(s);
  }
  benchmark::DoNotOptimize(seg->state.seq.load());
}
BENCHMARK(Exchange_rt_publish);

static void Exchange_write_to_rt_visible_latency(benchmark::State& st) {
  auto seg = make_segment(7);
  ex::ExchangeRt rt(seg.get(), 30.0);
  rt.publish_claim_non_rt(claim_of(seg.get()));
  std::atomic<bool> stop{false};
  std::atomic<std::uint64_t> seen{0};
  std::vector<std::uint64_t> lat;
  lat.reserve(1 << 20);
  std::thread rt_thread([&] {
    while (!stop.load(std::memory_order_relaxed)) {
      const ex::CommandRead r = rt.read_command_from_rt();
      if (r.status != ex::ReadStatus::accepted) continue;
      const std::uint64_t t = now_ns();
      if (lat.size() < lat.capacity()) lat.push_back(t - r.command.client_time_ns);
      seen.store(r.command.client_seq, std::memory_order_release);
    }
  });
  std::uint64_t i = 0;
  for (auto _ : st) {
    ++i;
    ex::Command c = command(i, 7);
    c.client_time_ns = now_ns();
    ex::write_command(seg->command, c);
    while (seen.load(std::memory_order_acquire) != i) {
    }
  }
  stop.store(true);
  rt_thread.join();
  if (!lat.empty()) {
    std::sort(lat.begin(), lat.end());
    auto q = [&](double p) { return static_cast<double>(lat[static_cast<std::size_t>(p * static_cast<double>(lat.size() - 1))]); };
    st.counters["p50_ns"] = q(0.5);
    st.counters["p99_ns"] = q(0.99);
    st.counters["max_ns"] = static_cast<double>(lat.back());
    st.counters["samples"] = static_cast<double>(lat.size());
  }
}
BENCHMARK(Exchange_write_to_rt_visible_latency)->UseRealTime()->MinTime(1.0);
BENCHMARK_MAIN();

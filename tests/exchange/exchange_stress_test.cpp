// Stress test of the seqlock blocks of the torque exchange (daemon/exchange): real threads, millions
// of writes. Each written block is internally consistent (every field a function of one counter,
// one field a checksum of the others); the reader checks every copy it accepts, so an accepted torn
// copy — words from two different writes — fails the test. The same program is the workload
// ThreadSanitizer checks for data races (tools/tsan.sh).
//
//   command block: a client thread writes as fast as it can; the RT thread calls
//     read_command_from_rt() in a loop (at most two copies per call) and validates each accepted one;
//   state block: the RT thread publishes as fast as it can; a client thread reads with try_read_state().
#include <gtest/gtest.h>

#include <atomic>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <thread>

#include "daemon/exchange/exchange_rt.h"
#include "daemon/exchange/exchange_segment.h"

namespace ex = hdtorque::exchange;

namespace {

#if defined(__SANITIZE_THREAD__)
constexpr std::uint64_t kWrites = 200'000;  // ThreadSanitizer: ~10x slower per operation
#else
constexpr std::uint64_t kWrites = 2'000'000;
#endif
constexpr std::uint32_t kPid = 77;

std::uint64_t mix(std::uint64_t v) { return (v * 0x9E3779B97F4A7C15ull) ^ (v >> 7) ^ 0x5bd1e995ull; }

ex::Command command_for(std::uint64_t i) {
  ex::Command c;
  c.client_seq = i;
  c.reference_nm = static_cast<double>(i % 1000) * 0.001;
  c.feedforward_nm = -static_cast<double>(i % 777) * 0.001;
  c.flags = ex::kFlagFeedforward | ((i & 1) ? ex::kFlagAfcOn : 0u);
  c.client_pid = kPid;
  c.client_time_ns = mix(i);  // checksum of the sequence
  return c;
}

bool consistent(const ex::Command& c) {
  const ex::Command w = command_for(c.client_seq);
  return c.reference_nm == w.reference_nm && c.feedforward_nm == w.feedforward_nm && c.flags == w.flags &&
         c.client_time_ns == w.client_time_ns && c.client_pid == w.client_pid;
}

ex::State state_for(std::uint64_t k) {
  ex::State s;
  s.cycle = k;
  s.sync_time_ns = mix(k);
  s.sensor_torque_nm = static_cast<double>(k % 4096) * 0.25;
  s.motor_position_rad = static_cast<double>(k % 333);
  s.motor_speed_rad_s = -static_cast<double>(k % 555);
  s.applied_torque_nm = static_cast<double>(k & 0xFF);
  for (std::size_t i = 0; i < ex::kMaxHarmonics; ++i) {
    s.afc_amplitude_nm[i] = static_cast<double>((k + i) % 97);
    s.afc_harmonic[i] = static_cast<std::uint32_t>((k + 2 * i) & 0xFFFF);
  }
  s.statusword = static_cast<std::uint32_t>(k & 0xFFFF);
  s.stale_switches = k;
  s.client_seq_seen = mix(k + 1);  // checksum: written last
  return s;
}

bool consistent(const ex::State& s) {
  const ex::State w = state_for(s.cycle);
  bool ok = s.sync_time_ns == w.sync_time_ns && s.sensor_torque_nm == w.sensor_torque_nm &&
            s.motor_position_rad == w.motor_position_rad && s.motor_speed_rad_s == w.motor_speed_rad_s &&
            s.applied_torque_nm == w.applied_torque_nm && s.statusword == w.statusword &&
            s.stale_switches == w.stale_switches && s.client_seq_seen == w.client_seq_seen;
  for (std::size_t i = 0; i < ex::kMaxHarmonics; ++i)
    ok = ok && s.afc_amplitude_nm[i] == w.afc_amplitude_nm[i] && s.afc_harmonic[i] == w.afc_harmonic[i];
  return ok;
}

}  // namespace

TEST(ExchangeStress, rt_reader_never_accepts_a_torn_command_while_a_client_hammers_the_block) {
  auto seg = std::make_unique<ex::Segment>();
  ex::initialise_segment_non_rt(*seg, "axis0", 1'000'000);
  ex::ExchangeRt rt(seg.get(), 10.0);
  const ex::Claim claim{seg.get(), 0, kPid, 1};
  rt.publish_claim_non_rt(&claim);
  std::atomic<bool> done{false};
  std::thread client([&] {
    for (std::uint64_t i = 1; i <= kWrites; ++i) ex::write_command(seg->command, command_for(i));
    done.store(true, std::memory_order_release);
  });
  std::uint64_t accepted = 0, bad = 0, backwards = 0, last = 0, calls = 0, unchanged = 0;
  auto take = [&] {
    ++calls;
    const ex::CommandRead r = rt.read_command_from_rt();
    if (r.status == ex::ReadStatus::unchanged) ++unchanged;
    if (r.status != ex::ReadStatus::accepted) return;
    ++accepted;
    if (!consistent(r.command)) ++bad;
    if (r.command.client_seq < last) ++backwards;
    last = r.command.client_seq;
  };
  while (!done.load(std::memory_order_acquire)) take();
  client.join();
  take();
  std::printf("command block: %llu reader calls, %llu unchanged, %llu accepted, %llu torn (rejected)\n",
              static_cast<unsigned long long>(calls), static_cast<unsigned long long>(unchanged),
              static_cast<unsigned long long>(accepted),
              static_cast<unsigned long long>(rt.rejected(ex::Reject::torn)));
  EXPECT_EQ(bad, 0u) << "torn copies accepted";
  EXPECT_EQ(backwards, 0u);
  EXPECT_EQ(last, kWrites) << "the final write must be seen";
  EXPECT_GE(accepted, 1u);  // on a loaded machine the two threads may only ever run in turns
  for (std::size_t i = 1; i < ex::kRejectCount; ++i) EXPECT_EQ(rt.rejected(static_cast<ex::Reject>(i)), 0u) << i;
}

TEST(ExchangeStress, client_reader_never_accepts_a_torn_state_while_rt_publishes) {
  auto seg = std::make_unique<ex::Segment>();
  ex::initialise_segment_non_rt(*seg, "axis0", 1'000'000);
  ex::ExchangeRt rt(seg.get(), 10.0);
  std::atomic<bool> done{false};
  std::thread rt_thread([&] {
    for (std::uint64_t k = 1; k <= kWrites / 2; ++k) {
      ex::State s = state_for(k);
      rt.publish_state_from_rt(s);
    }
    done.store(true, std::memory_order_release);
  });
  std::uint64_t whole = 0, refused = 0, bad = 0, backwards = 0, last = 0;
  auto take = [&] {
    ex::State s;
    if (!ex::try_read_state(seg->state, s)) {
      ++refused;
      return;
    }
    if (s.cycle == 0) return;  // the zeroed block before the first publication
    ++whole;
    if (!consistent(s) && ++bad == 1) {
      const ex::State w = state_for(s.cycle);
      std::printf("first torn state: cycle %llu sync %llu/%llu y %g/%g theta %g/%g seen %llu/%llu h0 %u/%u a7 %g/%g\n",
                  static_cast<unsigned long long>(s.cycle), static_cast<unsigned long long>(s.sync_time_ns),
                  static_cast<unsigned long long>(w.sync_time_ns), s.sensor_torque_nm, w.sensor_torque_nm,
                  s.motor_position_rad, w.motor_position_rad, static_cast<unsigned long long>(s.client_seq_seen),
                  static_cast<unsigned long long>(w.client_seq_seen), s.afc_harmonic[0], w.afc_harmonic[0],
                  s.afc_amplitude_nm[7], w.afc_amplitude_nm[7]);
    }
    if (s.cycle < last) ++backwards;
    last = s.cycle;
  };
  while (!done.load(std::memory_order_acquire)) take();
  rt_thread.join();
  take();
  std::printf("state block: %llu whole copies, %llu refused mid-write\n", static_cast<unsigned long long>(whole),
              static_cast<unsigned long long>(refused));
  EXPECT_EQ(bad, 0u) << "torn copies accepted";
  EXPECT_EQ(backwards, 0u);
  EXPECT_EQ(last, kWrites / 2);
}

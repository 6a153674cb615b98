// Stress tests of the RT/non-RT exchange (daemon/rt): two real threads hammering the lock-free
// SPSC ring, the triple-buffer mailbox and the latency histogram, checking every value. They prove
// ordering and integrity under the normal build and are the workload ThreadSanitizer checks
// (tools/tsan.sh) for data races in the same code.
//
//   SpscRing: the producer pushes 0, 1, 2, ... (retrying when full, as a lossless user would; and a
//     second run that never retries, as the RT loop does); the consumer checks every value arrives
//     exactly once, in order, and (lossy run) that pushed == popped + drops.
//   Mailbox: the writer publishes {seq, f(seq), g(seq)}; the reader checks each taken value is
//     whole (never torn between two publications), seq never goes backwards, and the last one arrives.
//   LatencyHistogram: one RT writer, a non-RT reader taking summaries concurrently; the final count
//     and extremes are exact.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdint>
#include <thread>

#include "daemon/rt/histogram.h"
#include "daemon/rt/mailbox.h"
#include "daemon/rt/spsc_ring.h"

namespace {

using hdtorque::rt::LatencyHistogram;
using hdtorque::rt::Mailbox;
using hdtorque::rt::SpscRing;

#if defined(__SANITIZE_THREAD__)
constexpr std::uint64_t kScale = 1;   // ThreadSanitizer: ~10x slower per operation
#else
constexpr std::uint64_t kScale = 4;
#endif

struct Sample {  // like a telemetry row: several words that must travel together
  std::uint64_t seq;
  double value;
  std::uint64_t check;
};

std::uint64_t mix(std::uint64_t v) { return v * 0x9E3779B97F4A7C15ull ^ (v >> 7); }

}  // namespace

TEST(RtExchangeStress, spsc_ring_delivers_every_value_in_order_exactly_once) {
  static SpscRing<Sample, 256> ring;
  const std::uint64_t n = 500'000 * kScale;
  std::thread producer([&] {
    for (std::uint64_t i = 0; i < n; ++i) {
      const Sample s{i, static_cast<double>(i) * 0.5, mix(i)};
      while (!ring.try_push(s)) std::this_thread::yield();
    }
  });
  std::uint64_t expected = 0;
  std::uint64_t bad = 0;
  while (expected < n) {
    Sample s{};
    if (!ring.try_pop(s)) {
      std::this_thread::yield();
      continue;
    }
    if (s.seq != expected || s.check != mix(expected) || s.value != static_cast<double>(expected) * 0.5) ++bad;
    ++expected;
  }
  producer.join();
  EXPECT_EQ(bad, 0u);
  Sample extra{};
  EXPECT_FALSE(ring.try_pop(extra));
  EXPECT_EQ(ring.size(), 0u);
}

TEST(RtExchangeStress, spsc_ring_that_never_blocks_counts_every_value_it_drops) {
  static SpscRing<Sample, 64> ring;
  const std::uint64_t n = 500'000 * kScale;
  std::atomic<bool> done{false};
  std::uint64_t pushed = 0;
  std::thread producer([&] {
    for (std::uint64_t i = 0; i < n; ++i) {
      if (ring.try_push(Sample{i, 0.0, mix(i)})) ++pushed;
    }
    done.store(true, std::memory_order_release);
  });
  std::uint64_t popped = 0, last = 0, out_of_order = 0, corrupt = 0;
  bool first = true;
  for (;;) {
    Sample s{};
    if (ring.try_pop(s)) {
      if (s.check != mix(s.seq)) ++corrupt;
      if (!first && s.seq <= last) ++out_of_order;
      first = false;
      last = s.seq;
      ++popped;
    } else if (done.load(std::memory_order_acquire)) {
      if (!ring.try_pop(s)) break;  // drained after the producer finished
      if (s.check != mix(s.seq)) ++corrupt;
      if (!first && s.seq <= last) ++out_of_order;
      first = false;
      last = s.seq;
      ++popped;
    }
  }
  producer.join();
  EXPECT_EQ(corrupt, 0u);
  EXPECT_EQ(out_of_order, 0u);
  EXPECT_EQ(popped, pushed);
  EXPECT_EQ(pushed + ring.drops(), n);
}

TEST(RtExchangeStress, mailbox_reader_never_sees_a_torn_or_older_value_and_gets_the_last_one) {
  struct Command {
    std::uint64_t seq;
    double a;
    std::uint64_t b;
    std::uint64_t c;
  };
  static Mailbox<Command> box;
  const std::uint64_t n = 250'000 * kScale;
  std::atomic<bool> done{false};
  std::thread writer([&] {
    for (std::uint64_t i = 1; i <= n; ++i) box.publish(Command{i, static_cast<double>(i), mix(i), ~i});
    done.store(true, std::memory_order_release);
  });
  std::uint64_t last = 0, torn = 0, backwards = 0, taken = 0;
  for (;;) {
    const bool finished = done.load(std::memory_order_acquire);
    Command c{};
    if (box.take(c)) {
      ++taken;
      if (c.a != static_cast<double>(c.seq) || c.b != mix(c.seq) || c.c != ~c.seq) ++torn;
      if (c.seq <= last) ++backwards;
      last = c.seq;
    } else if (finished) {
      break;  // nothing new after the writer finished: `last` must be its final value
    }
  }
  writer.join();
  EXPECT_EQ(torn, 0u);
  EXPECT_EQ(backwards, 0u);
  EXPECT_EQ(last, n);
  EXPECT_GT(taken, 0u);
  EXPECT_EQ(taken + box.overwritten(), n);
}

TEST(RtExchangeStress, latency_histogram_counts_exactly_while_read_concurrently) {
  static LatencyHistogram h;
  const std::uint64_t n = 250'000 * kScale;
  std::atomic<bool> done{false};
  std::thread rt([&] {
    for (std::uint64_t i = 0; i < n; ++i) h.record_from_rt(static_cast<std::int64_t>((i % 30'000) * 1000));
    done.store(true, std::memory_order_release);
  });
  std::uint64_t snapshots = 0, regressions = 0, prev = 0;
  while (!done.load(std::memory_order_acquire)) {
    const auto s = h.summary_non_rt();
    if (s.count < prev) ++regressions;
    prev = s.count;
    ++snapshots;
  }
  rt.join();
  const auto s = h.summary_non_rt();
  EXPECT_EQ(regressions, 0u);
  EXPECT_EQ(s.count, n);
  EXPECT_EQ(h.count(), n);
  EXPECT_DOUBLE_EQ(s.min_us, 0.0);
  EXPECT_DOUBLE_EQ(s.max_us, 29'999.0);
  EXPECT_GT(snapshots, 0u);
}

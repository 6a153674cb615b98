// LatencyHistogram: lock-free statistics of a duration recorded once per cycle by one RT thread
// and read at any time by non-RT threads.
//
// Buckets of 1 µs from 0 to kBuckets-1 µs plus an overflow bucket; exact min, max and sum are kept
// beside them. record_from_rt() is wait-free (relaxed atomic increments, one writer). Percentiles
// come from the buckets and are therefore resolved to 1 µs (the overflow bucket reports max).
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <limits>
#include <string>

#include "common/rt_annotations.h"
namespace hdtorque::rt {

struct LatencySummary {
  std::uint64_t count = 0;
  double min_us = 0, avg_us = 0, p50_us = 0, p99_us = 0, p999_us = 0, max_us = 0;
  // "min 3.1 avg 7.9 p99 21 p99.9 40 max 73 (us, n=10000)"
  std::string to_string() const;
};

class LatencyHistogram {
 public:
  static constexpr std::size_t kBuckets = 20000;  // 0 .. 19.999 ms at 1 µs, then overflow

  void record_from_rt(std::int64_t ns) noexcept HDT_NONBLOCKING {
    if (ns < 0) ns = 0;
    const auto v = static_cast<std::uint64_t>(ns);
    std::size_t b = static_cast<std::size_t>(v / 1000);
    if (b > kBuckets) b = kBuckets;
    buckets_[b].fetch_add(1, std::memory_order_relaxed);
    count_.fetch_add(1, std::memory_order_relaxed);
    sum_ns_.fetch_add(v, std::memory_order_relaxed);
    if (v < min_ns_.load(std::memory_order_relaxed)) min_ns_.store(v, std::memory_order_relaxed);
    if (v > max_ns_.load(std::memory_order_relaxed)) max_ns_.store(v, std::memory_order_relaxed);
  }

  // Non-RT: a consistent-enough snapshot (counts may move while reading).
  LatencySummary summary_non_rt() const;
  std::uint64_t count() const noexcept { return count_.load(std::memory_order_relaxed); }
  // Non-RT: re-bins into n+1 counts: counts[i] = values in [edge_{i-1}, edge_i) µs (edge_{-1} = 0),
  // counts[n] = values >= edge_{n-1} (overflow included). Edges ascending, in whole µs.
  void rebin_non_rt(const std::uint64_t* upper_edges_us, std::size_t n, std::uint64_t* counts) const;

 private:
  std::array<std::atomic<std::uint64_t>, kBuckets + 1> buckets_{};
  std::atomic<std::uint64_t> count_{0};
  std::atomic<std::uint64_t> sum_ns_{0};
  std::atomic<std::uint64_t> min_ns_{std::numeric_limits<std::uint64_t>::max()};
  std::atomic<std::uint64_t> max_ns_{0};
};

}  // namespace hdtorque::rt

#include "daemon/rt/histogram.h"

#include <cstdio>

namespace hdtorque::rt {

std::string LatencySummary::to_string() const {
  char buf[200];
  std::snprintf(buf, sizeof buf, "min %.1f avg %.1f p50 %.0f p99 %.0f p99.9 %.0f max %.1f (us, n=%llu)",
                min_us, avg_us, p50_us, p99_us, p999_us, max_us,
                static_cast<unsigned long long>(count));
  return buf;
}

LatencySummary LatencyHistogram::summary_non_rt() const {
  LatencySummary s;
  s.count = count_.load(std::memory_order_relaxed);
  if (s.count == 0) return s;
  s.min_us = static_cast<double>(min_ns_.load(std::memory_order_relaxed)) / 1000.0;
  s.max_us = static_cast<double>(max_ns_.load(std::memory_order_relaxed)) / 1000.0;
  s.avg_us = static_cast<double>(sum_ns_.load(std::memory_order_relaxed)) / 1000.0 /
             static_cast<double>(s.count);
  // Percentile = upper edge of the first bucket whose cumulative count reaches q·n, clamped to
  // [min, max] so that a sharp distribution reports its real extremes.
  const double n = static_cast<double>(s.count);
  const double targets[3] = {0.5 * n, 0.99 * n, 0.999 * n};
  double* outs[3] = {&s.p50_us, &s.p99_us, &s.p999_us};
  std::uint64_t cum = 0;
  int next = 0;
  for (std::size_t b = 0; b <= kBuckets && next < 3; ++b) {
    cum += buckets_[b].load(std::memory_order_relaxed);
    while (next < 3 && static_cast<double>(cum) >= targets[next]) {
      double v = b == kBuckets ? s.max_us : static_cast<double>(b + 1);
      if (v > s.max_us) v = s.max_us;
      if (v < s.min_us) v = s.min_us;
      *outs[next++] = v;
    }
  }
  for (; next < 3; ++next) *outs[next] = s.max_us;
  return s;
}

void LatencyHistogram::rebin_non_rt(const std::uint64_t* upper_edges_us, std::size_t n,
                                    std::uint64_t* counts) const {
  for (std::size_t i = 0; i <= n; ++i) counts[i] = 0;
  std::size_t bin = 0;
  for (std::size_t b = 0; b <= kBuckets; ++b) {
    while (bin < n && b >= upper_edges_us[bin]) ++bin;
    counts[bin] += buckets_[b].load(std::memory_order_relaxed);
  }
}

}  // namespace hdtorque::rt

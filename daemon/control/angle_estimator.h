// Motor angle and speed from encoder counts, once per sample period T.
//
//     Δ[k]  = wrap(c[k] − c[k−1])           (int32 arithmetic, or modulo `modulo_counts`)
//     θm[k] = θm[k−1] + 2π Δ[k] / counts_per_rev        (unwrapped; θm[0] = 2π c[0] / cpr)
//     ωm[k] = LPF_fc(2π Δ[k] / (cpr T))                  (first-order, bilinear, pre-warped)
// RT-safe. A jump larger than max_jump_counts in one cycle is treated as a glitch: θm keeps
// the previous speed's extrapolation and State::glitches counts it.
// After cycles without a sample, step(c, n) takes the count n cycles after the previous one:
//     ωraw = 2π Δ / (cpr n T),  the speed filter stepped n times with it (as if sampled every
//     cycle at the mean speed), the glitch bound n·max_jump_counts; n is clamped to 1..kMaxElapsed.
#pragma once

#include <cstdint>

#include "common/rt_annotations.h"
#include "daemon/control/filters.h"

namespace hdtorque::control {

struct AngleEstimatorConfig {
  std::int64_t counts_per_rev = 6000;
  std::int64_t modulo_counts = 0;     // 0: position wraps as int32; else position is in [0, m)
  double speed_filter_hz = 50.0;
  std::int64_t max_jump_counts = 0;   // 0: no glitch rejection
};

struct AngleEstimate {
  double theta_m_rad = 0.0;
  double omega_m_rad_s = 0.0;
};

class AngleEstimator {
 public:
  struct State {
    bool initialised = false;
    std::int32_t last_counts = 0;
    double theta_m_rad = 0.0;
    double omega_raw_rad_s = 0.0;
    std::uint64_t glitches = 0;
  };

  AngleEstimator() = default;
  AngleEstimator(const AngleEstimatorConfig& cfg, double period_s);
  static constexpr std::uint32_t kMaxElapsed = 1000;
  // RT-safe. elapsed_cycles: cycles since the previous step (1: no sample missed).
  AngleEstimate step(std::int32_t counts, std::uint32_t elapsed_cycles = 1) noexcept HDT_NONBLOCKING;
  void reset() noexcept;
  const State& state() const noexcept { return st_; }

 private:
  AngleEstimatorConfig cfg_{};
  double T_ = 1e-3;
  double rad_per_count_ = 0.0;
  FirstOrderLowPass speed_lp_{};
  State st_{};
};

}  // namespace hdtorque::control

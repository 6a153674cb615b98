#include "daemon/control/angle_estimator.h"

#include <cmath>
#include <cstdlib>

namespace hdtorque::control {

AngleEstimator::AngleEstimator(const AngleEstimatorConfig& cfg, double period_s)
    : cfg_(cfg),
      T_(period_s),
      rad_per_count_(2.0 * M_PI / static_cast<double>(cfg.counts_per_rev > 0 ? cfg.counts_per_rev : 1)),
      speed_lp_(cfg.speed_filter_hz, period_s) {}

void AngleEstimator::reset() noexcept {
  st_ = State{};
  speed_lp_.reset();
}

AngleEstimate AngleEstimator::step(std::int32_t counts, std::uint32_t elapsed_cycles) noexcept {
  const std::uint32_t n = elapsed_cycles < 1 ? 1 : (elapsed_cycles > kMaxElapsed ? kMaxElapsed : elapsed_cycles);
  const double nT = static_cast<double>(n) * T_;
  if (!st_.initialised) {
    st_.initialised = true;
    st_.last_counts = counts;
    st_.theta_m_rad = static_cast<double>(counts) * rad_per_count_;
    speed_lp_.reset(0.0);
    return {st_.theta_m_rad, 0.0};
  }
  std::int64_t delta = 0;
  if (cfg_.modulo_counts > 0) {
    const std::int64_t m = cfg_.modulo_counts;
    delta = (static_cast<std::int64_t>(counts) - st_.last_counts) % m;
    if (delta > m / 2) delta -= m;
    if (delta < -m / 2) delta += m;
  } else {
    // Two's-complement difference: correct across the int32 wrap.
    delta = static_cast<std::int32_t>(static_cast<std::uint32_t>(counts) - static_cast<std::uint32_t>(st_.last_counts));
  }
  st_.last_counts = counts;
  double dtheta = static_cast<double>(delta) * rad_per_count_;
  if (cfg_.max_jump_counts > 0 && std::llabs(delta) > cfg_.max_jump_counts * static_cast<std::int64_t>(n)) {
    ++st_.glitches;
    dtheta = speed_lp_.value() * nT;  // extrapolate with the last speed
  }
  st_.theta_m_rad += dtheta;
  st_.omega_raw_rad_s = dtheta / nT;
  double w = 0.0;
  for (std::uint32_t i = 0; i < n; ++i) w = speed_lp_.step(st_.omega_raw_rad_s);
  return {st_.theta_m_rad, w};
}

}  // namespace hdtorque::control

#include "daemon/control/afc_guard.h"

#include <algorithm>
#include <cmath>

namespace hdtorque::control {

const char* to_string(GuardReason r) noexcept {
  switch (r) {
    case GuardReason::none: return "none";
    case GuardReason::residual_growth: return "residual_growth";
    case GuardReason::amplitude_bound: return "amplitude_bound";
    case GuardReason::non_finite: return "non_finite";
    case GuardReason::estimate_wander: return "estimate_wander";
    case GuardReason::residual_creep: return "residual_creep";
  }
  return "?";
}

// The sample rules: time at the amplitude bound, a non-finite estimate, the bound held too long.
// true: the sample tripped (v.trip set).
bool AfcGuard::sample_rules_from_rt(State& s, const Sample& in, Verdict& v) const noexcept {
  if (in.adapted) {
    if (in.at_bound) {
      s.at_bound_s += T_;
    } else {
      s.at_bound_s = std::max(0.0, s.at_bound_s - 0.25 * T_);  // leaky: oscillating at the bound counts
    }
    if (!std::isfinite(in.x.real()) || !std::isfinite(in.x.imag())) {
      v.trip = GuardReason::non_finite;
      return true;
    }
    if (cfg_.enabled && s.at_bound_s >= cfg_.hold_s) {
      v.trip = GuardReason::amplitude_bound;
      v.limit_nm = bound_nm_;
      return true;
    }
  }
  return false;
}

// Adds the sample to the window of harmonic `order` (nd demodulations of the other harmonics);
// true when the window has covered its angle (π for an even order, 2π for an odd one).
bool AfcGuard::accumulate_from_rt(State& s, int order, const Sample& in, std::size_t nd) noexcept {
  const double win = (order % 2 == 0) ? M_PI : 2.0 * M_PI;
  if (s.window_n == 0) {
    s.window_start_rad = in.theta_m_rad;
    s.window_travel_rad = 0.0;
    s.window_resume = false;
  } else if (s.window_resume) {  // the first sample after an off: the window goes on from here
    s.window_start_rad = in.theta_m_rad;
    s.window_resume = false;
  }
  s.window_last_rad = in.theta_m_rad;
  s.window_sum += in.demod;
  s.window_e_sum += in.eps;
  s.window_ee_sum += in.eps * in.eps;
  for (std::size_t j = 0; j < nd; ++j) s.window_demod_sums[j] += in.demods[j];
  s.window_x_sum += in.x;
  s.window_xx_sum += in.x.real() * in.x.real() + in.x.imag() * in.x.imag();
  ++s.window_n;
  return s.window_travel_rad + std::abs(in.theta_m_rad - s.window_start_rad) >= win;
}

// Closes the completed window: its residual, wander and noise floor into s, the sums restarted,
// the residual phasor and the mean estimate into v.
void AfcGuard::close_window_from_rt(State& s, std::size_t nd, Verdict& v) const noexcept {
  const double n = static_cast<double>(s.window_n);
  const std::complex<double> resid = 2.0 * s.window_sum / n;
  const std::complex<double> xbar = s.window_x_sum / n;
  s.residual_nm = std::abs(resid);
  s.wander_nm = std::sqrt(std::max(0.0, s.window_xx_sum / n - std::norm(xbar)));
  // Noise floor: ε's variance without its mean and the ripple of the AFC's harmonics over the
  // window (this one's alone when the others are not given), as the rms of a residual of n
  // samples (white: E|2 mean(ε e^{-jhθ})|² = 4 σ² / n). What else ε has counts as noise: the
  // estimate errs high, towards not tripping on noise.
  {
    const double me = s.window_e_sum / n;
    double var = s.window_ee_sum / n - me * me;
    if (nd == 0) var -= 0.5 * s.residual_nm * s.residual_nm;
    for (std::size_t j = 0; j < nd; ++j) var -= 0.5 * std::norm(2.0 * s.window_demod_sums[j] / n);
    s.noise_nm = 2.0 * std::sqrt(std::max(0.0, var) / n);
  }
  s.window_e_sum = 0.0;
  s.window_ee_sum = 0.0;
  s.window_demod_sums = {};
  s.window_xx_sum = 0.0;
  s.window_sum = {};
  s.window_x_sum = {};
  s.window_n = 0;
  ++s.windows;
  s.guard_time_s += n * T_;
  v.window_done = true;
  v.residual = resid;
  v.mean_x = xbar;
}

// The creep rule on the window just closed: the reference from the first windows, then the mean of
// the last nc windows against it. true: creeping (limit into creep_limit).
bool AfcGuard::creep_from_rt(State& s, double& creep_limit) const noexcept {
  const auto nc = static_cast<std::uint32_t>(std::clamp(cfg_.creep_windows, 0, Config::kMaxCreepWindows));
  bool creep = false;
  if (s.windows <= static_cast<std::uint32_t>(std::max(cfg_.warmup_windows, 1)) ||
      s.guard_time_s <= cfg_.creep_reference_s) {
    s.residual_start_nm = std::max(s.residual_start_nm, s.residual_nm);
  } else if (nc > 0) {
    s.creep_ring[s.creep_seen % nc] = s.residual_nm;
    s.noise_ring[s.creep_seen % nc] = s.noise_nm * s.noise_nm;
    ++s.creep_seen;
    if (s.creep_seen >= nc) {
      double sum = 0.0, noise = 0.0;
      for (std::uint32_t j = 0; j < nc; ++j) {
        sum += s.creep_ring[j];
        noise += s.noise_ring[j];
      }
      s.creep_mean_nm = sum / static_cast<double>(nc);
      s.noise_mean_nm = std::sqrt(noise / static_cast<double>(nc));
      creep_limit = std::max(cfg_.creep_ratio * std::max(s.residual_start_nm, cfg_.floor_nm),
                             cfg_.creep_noise_ratio * s.noise_mean_nm);
      creep = s.creep_mean_nm > creep_limit;
    }
  }
  return creep;
}

// The window rules (guard enabled, residual finite): growth over the minimum, wander of the
// estimate, creep over the reference; the first that holds trips.
void AfcGuard::window_rules_from_rt(State& s, const Sample& in, Verdict& v) const noexcept {
  // The minimum includes the first windows (the ripple before the AFC acted).
  if (s.residual_min_nm <= 0.0 || s.residual_nm < s.residual_min_nm) s.residual_min_nm = s.residual_nm;
  // Creep: reference from the first windows, then the mean of the last nc windows.
  double creep_limit = 0.0;
  const bool creep = creep_from_rt(s, creep_limit);
  const double limit = cfg_.growth_ratio * std::max(s.residual_min_nm, cfg_.floor_nm);
  const auto confirm = static_cast<std::uint32_t>(std::max(cfg_.confirm_windows, 1));
  const bool armed = s.windows > static_cast<std::uint32_t>(std::max(cfg_.warmup_windows, 0));
  const bool over = armed && s.residual_nm > limit;
  s.over_windows = over ? s.over_windows + 1 : 0;
  const double wander_limit = cfg_.wander_ratio * std::max(std::abs(v.mean_x), cfg_.floor_nm);
  const bool wander = armed && in.adapt && s.wander_nm > wander_limit;
  s.wander_windows = wander ? s.wander_windows + 1 : 0;
  if (over && s.over_windows >= confirm) {
    v.trip = GuardReason::residual_growth;
    v.limit_nm = limit;
  } else if (wander && s.wander_windows >= confirm) {
    v.trip = GuardReason::estimate_wander;
    v.limit_nm = wander_limit;
  } else if (creep) {
    v.trip = GuardReason::residual_creep;
    v.limit_nm = creep_limit;
  }
}

AfcGuard::Verdict AfcGuard::step_from_rt(State& s, int order, const Sample& in) const noexcept {
  Verdict v;
  if (sample_rules_from_rt(s, in, v)) return v;
  if (!measure_windows_) return v;
  const std::size_t nd = in.demods != nullptr ? std::min(in.n_demods, kMaxDemods) : 0;
  if (!accumulate_from_rt(s, order, in, nd)) return v;
  close_window_from_rt(s, nd, v);
  if (!cfg_.enabled) return v;
  if (!std::isfinite(s.residual_nm)) {
    v.trip = GuardReason::non_finite;
    return v;
  }
  window_rules_from_rt(s, in, v);
  return v;
}

bool AfcGuard::rearm_due_from_rt(State& s, std::uint32_t auto_rearms) const noexcept {
  if (!(cfg_.rearm_after_s > 0.0 && auto_rearms < static_cast<std::uint32_t>(std::max(cfg_.max_auto_rearms, 0))))
    return false;
  s.frozen_s += T_;
  return s.frozen_s >= cfg_.rearm_after_s;
}

void AfcGuard::tripped_from_rt(State& s) noexcept {
  s.window_sum = {};
  s.window_e_sum = 0.0;
  s.window_ee_sum = 0.0;
  s.window_demod_sums = {};
  s.window_n = 0;
  s.at_bound_s = 0.0;
  s.frozen_s = 0.0;
}

void AfcGuard::mode_changed_from_rt(State& s) noexcept {
  s.windows = 0;
  s.over_windows = 0;
  s.wander_windows = 0;
  drop_window(s);
  s.residual_min_nm = 0.0;
}

void AfcGuard::paused_from_rt(State& s) noexcept {
  if (s.window_n == 0 || s.window_resume) return;
  s.window_travel_rad += std::abs(s.window_last_rad - s.window_start_rad);  // the angle covered so far
  s.window_resume = true;
}

void AfcGuard::resumed_from_rt(State& s) noexcept {
  s.residual_min_nm = std::max(s.residual_min_nm, s.residual_start_nm);
}

void AfcGuard::drop_window(State& s) noexcept {
  s.window_n = 0;
  s.window_sum = {};
  s.window_x_sum = {};
  s.window_xx_sum = 0.0;
  s.window_e_sum = 0.0;
  s.window_ee_sum = 0.0;
  s.window_demod_sums = {};
  s.window_travel_rad = 0.0;
  s.window_resume = false;
}

}  // namespace hdtorque::control

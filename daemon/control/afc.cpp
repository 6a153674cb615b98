#include "daemon/control/afc.h"

#include <algorithm>
#include <cmath>

namespace hdtorque::control {

const char* to_string(AfcMode m) noexcept {
  switch (m) {
    case AfcMode::off: return "off";
    case AfcMode::conventional: return "conventional";
    case AfcMode::dob: return "dob";
  }
  return "?";
}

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

double AfcHarmonicState::amplitude_nm() const noexcept { return std::hypot(a_nm, b_nm); }

Afc::Afc(const AfcConfig& cfg, double period_s, double loop_delay_cycles, Tables tables)
    : cfg_(cfg), T_(period_s), lead_cycles_(loop_delay_cycles + 0.5), tables_(std::move(tables)) {
  n_ = std::min(cfg_.harmonics.size(), kMaxHarmonics);
  for (std::size_t i = 0; i < n_; ++i) {
    hc_[i] = cfg_.harmonics[i];
    h_[i].order = hc_[i].order;
  }
  set_mode(cfg_.mode);
  reset();
}

void Afc::set_mode(AfcMode m) noexcept {
  mode_ = m;
  for (std::size_t i = 0; i < n_; ++i) {
    h_[i].gain = m == AfcMode::dob ? hc_[i].gain_dob : m == AfcMode::conventional ? hc_[i].gain_conventional : 0.0;
    h_[i].windows = 0;
    h_[i].over_windows = 0;
    h_[i].wander_windows = 0;
    h_[i].window_n = 0;
    h_[i].window_sum = {};
    h_[i].window_x_sum = {};
    h_[i].window_xx_sum = 0.0;
    h_[i].residual_min_nm = 0.0;
    h_[i].at_bound_s = 0.0;
  }
}

void Afc::set_gain(std::size_t i, double g) noexcept {
  if (i >= n_ || !std::isfinite(g) || g < 0.0) return;
  if (mode_ == AfcMode::dob) hc_[i].gain_dob = g;
  if (mode_ == AfcMode::conventional) hc_[i].gain_conventional = g;
  if (mode_ != AfcMode::off) h_[i].gain = g;
}

void Afc::rearm(AfcHarmonicState& h) noexcept {
  h.a_nm = h.b_nm = 0.0;
  h.residual_nm = h.residual_min_nm = h.residual_start_nm = h.creep_mean_nm = 0.0;
  h.creep_ring = {};
  h.creep_seen = 0;
  h.guard_time_s = 0.0;
  h.at_bound_s = 0.0;
  h.windows = 0;
  h.over_windows = 0;
  h.wander_windows = 0;
  h.wander_nm = 0.0;
  h.window_n = 0;
  h.window_sum = {};
  h.window_x_sum = {};
  h.window_xx_sum = 0.0;
  h.have_prev = false;
  const double p2 = cfg_.adaptive_phase_prior_nm * cfg_.adaptive_phase_prior_nm;
  h.phase_sxr = {p2, 0.0};
  h.phase_sxx = p2;
  h.phase_correction = {1.0, 0.0};
  if (h.frozen) ++h.rearms;
  h.frozen = false;
  h.frozen_by_guard = false;
  h.frozen_s = 0.0;
}

void Afc::reset() noexcept {
  for (std::size_t i = 0; i < n_; ++i) {
    rearm(h_[i]);
    h_[i].auto_rearms = 0;
  }
}

void Afc::set_frozen(std::size_t i, bool frozen) noexcept {
  if (i >= n_) return;
  h_[i].frozen = frozen;
  h_[i].frozen_by_guard = false;  // a manual freeze or unfreeze is never re-armed automatically
}

std::uint32_t Afc::guard_events() const noexcept {
  std::uint32_t n = 0;
  for (std::size_t i = 0; i < n_; ++i) n += h_[i].guard_events;
  return n;
}

std::complex<double> Afc::rotation(double w) const noexcept {
  const auto& tab = mode_ == AfcMode::conventional ? tables_.conventional : tables_.dob;
  if (tab.size() < 2 || !(tables_.w_max_rad_s > 0.0)) return {1.0, 0.0};
  const double aw = std::abs(w);
  const double x = std::min(aw / tables_.w_max_rad_s, 1.0) * static_cast<double>(tab.size() - 1);
  const std::size_t i = std::min(static_cast<std::size_t>(x), tab.size() - 2);
  const double f = x - static_cast<double>(i);
  std::complex<double> r = (1.0 - f) * tab[i] + f * tab[i + 1];
  const double m = std::abs(r);
  r = m > 1e-12 ? r / m : std::complex<double>(1.0, 0.0);
  return w < 0.0 ? std::conj(r) : r;
}

double Afc::phase_advance_rad(double w) const noexcept {
  if (!cfg_.phase_advance) return 0.0;
  return std::arg(rotation(w));
}

void Afc::trip(AfcHarmonicState& h, GuardReason r, double limit_nm) noexcept {
  h.trip_residual_nm = r == GuardReason::residual_creep ? h.creep_mean_nm : h.residual_nm;
  h.trip_wander_nm = h.wander_nm;
  h.trip_limit_nm = limit_nm;
  h.trip_amplitude_nm = h.amplitude_nm();
  h.trip_at_bound_s = h.at_bound_s;
  h.a_nm = h.b_nm = 0.0;
  h.frozen = true;
  h.frozen_by_guard = true;
  h.frozen_s = 0.0;
  h.last_reason = r;
  ++h.guard_events;
  h.window_sum = {};
  h.window_n = 0;
  h.at_bound_s = 0.0;
}

double Afc::output_from_rt(double theta, double omega) const noexcept {
  if (mode_ == AfcMode::off || n_ == 0 || !std::isfinite(theta) || !std::isfinite(omega)) return 0.0;
  const double theta_ff = cfg_.predict_angle ? theta + omega * lead_cycles_ * T_ : theta;
  const std::complex<double> f1(std::cos(theta_ff), std::sin(theta_ff));
  double u_ff = 0.0;
  for (std::size_t i = 0; i < n_; ++i) {
    std::complex<double> fh(1.0, 0.0);
    for (int p = 0; p < hc_[i].order; ++p) fh *= f1;
    u_ff += h_[i].a_nm * fh.real() + h_[i].b_nm * fh.imag();
  }
  return u_ff;
}

double Afc::step(double eps_dob, double eps_conv, double theta, double omega) noexcept {
  if (mode_ == AfcMode::off || n_ == 0) return 0.0;
  const double eps = mode_ == AfcMode::dob ? eps_dob : eps_conv;
  if (!std::isfinite(eps) || !std::isfinite(theta) || !std::isfinite(omega)) return 0.0;

  const bool adapt = std::abs(omega) >= cfg_.min_speed_rad_s;
  const double theta_ff = cfg_.predict_angle ? theta + omega * lead_cycles_ * T_ : theta;
  // e^{jθ} and e^{jθff}; harmonics by repeated multiplication (two sincos per step).
  const std::complex<double> e1(std::cos(theta), std::sin(theta));
  const std::complex<double> f1(std::cos(theta_ff), std::sin(theta_ff));
  const double w_nyq = M_PI / T_;

  double u_ff = 0.0;
  for (std::size_t i = 0; i < n_; ++i) {
    AfcHarmonicState& h = h_[i];
    const int order = hc_[i].order;
    std::complex<double> eh(1.0, 0.0), fh(1.0, 0.0);
    for (int p = 0; p < order; ++p) {
      eh *= e1;
      fh *= f1;
    }
    // ε e^{-jhθ}: its mean is half the residual phasor at this harmonic.
    const std::complex<double> demod = eps * std::conj(eh);
    if (h.frozen && h.frozen_by_guard && cfg_.guard.rearm_after_s > 0.0 &&
        h.auto_rearms < static_cast<std::uint32_t>(std::max(cfg_.guard.max_auto_rearms, 0))) {
      h.frozen_s += T_;
      if (h.frozen_s >= cfg_.guard.rearm_after_s) {
        rearm(h);
        ++h.auto_rearms;
        ++h.auto_rearms_total;
      }
    }
    if (!h.frozen) {
      const double w = static_cast<double>(order) * omega;
      if (adapt && h.gain > 0.0 && std::abs(w) < w_nyq) {
        std::complex<double> rot = cfg_.phase_advance ? rotation(w) : std::complex<double>(1.0, 0.0);
        if (cfg_.adaptive_phase) rot *= h.phase_correction;
        std::complex<double> x(h.a_nm, -h.b_nm);
        x += h.gain * T_ * demod * rot;
        const double m = std::abs(x);
        if (m > cfg_.max_amplitude_nm) {
          x *= cfg_.max_amplitude_nm / m;
          h.at_bound_s += T_;
        } else {
          h.at_bound_s = std::max(0.0, h.at_bound_s - 0.25 * T_);  // leaky: oscillating at the bound counts
        }
        h.a_nm = x.real();
        h.b_nm = -x.imag();
        if (!std::isfinite(h.a_nm) || !std::isfinite(h.b_nm)) {
          trip(h, GuardReason::non_finite, 0.0);
        } else if (cfg_.guard.enabled) {
          if (h.at_bound_s >= cfg_.guard.hold_s) trip(h, GuardReason::amplitude_bound, cfg_.max_amplitude_nm);
        }
      }
      // Residual per angle window: divergence guard and (optionally) the adaptive phase.
      if (!h.frozen && (cfg_.guard.enabled || cfg_.adaptive_phase)) {
        const double win = (order % 2 == 0) ? M_PI : 2.0 * M_PI;
        if (h.window_n == 0) h.window_start_rad = theta;
        h.window_sum += demod;
        h.window_x_sum += std::complex<double>(h.a_nm, -h.b_nm);
        h.window_xx_sum += h.a_nm * h.a_nm + h.b_nm * h.b_nm;
        ++h.window_n;
        if (std::abs(theta - h.window_start_rad) >= win) {
          const double n = static_cast<double>(h.window_n);
          const std::complex<double> resid = 2.0 * h.window_sum / n;
          const std::complex<double> xbar = h.window_x_sum / n;
          h.residual_nm = std::abs(resid);
          h.wander_nm = std::sqrt(std::max(0.0, h.window_xx_sum / n - std::norm(xbar)));
          h.window_xx_sum = 0.0;
          h.window_sum = {};
          h.window_x_sum = {};
          h.window_n = 0;
          ++h.windows;
          h.guard_time_s += n * T_;
          if (cfg_.adaptive_phase && adapt) {
            if (h.have_prev) {
              const std::complex<double> dx = xbar - h.prev_x;
              const std::complex<double> dr = resid - h.prev_residual;
              const double rho = cfg_.adaptive_phase_forgetting;
              const double k = (1.0 - rho) * cfg_.adaptive_phase_prior_nm * cfg_.adaptive_phase_prior_nm;
              const std::complex<double> rot_nom =
                  cfg_.phase_advance ? rotation(static_cast<double>(order) * omega) : std::complex<double>(1.0, 0.0);
              h.phase_sxr = rho * h.phase_sxr + k - dr * std::conj(dx) * rot_nom;
              h.phase_sxx = rho * h.phase_sxx + k + std::norm(dx);
              const std::complex<double> c = h.phase_sxr / h.phase_sxx;
              if (std::abs(c) > 1e-9 && std::isfinite(c.real()) && std::isfinite(c.imag()))
                h.phase_correction = std::conj(c) / std::abs(c);
            }
            h.prev_x = xbar;
            h.prev_residual = resid;
            h.have_prev = true;
          }
          if (!cfg_.guard.enabled) {
            // nothing else to check
          } else if (!std::isfinite(h.residual_nm)) {
            trip(h, GuardReason::non_finite, 0.0);
          } else {
            // The minimum includes the first windows (the ripple before the AFC acted).
            if (h.residual_min_nm <= 0.0 || h.residual_nm < h.residual_min_nm) h.residual_min_nm = h.residual_nm;
            // Creep: reference from the first windows, then the mean of the last nc windows.
            const auto nc = static_cast<std::uint32_t>(std::clamp(cfg_.guard.creep_windows, 0, AfcGuardConfig::kMaxCreepWindows));
            bool creep = false;
            double creep_limit = 0.0;
            if (h.windows <= static_cast<std::uint32_t>(std::max(cfg_.guard.warmup_windows, 1)) ||
                h.guard_time_s <= cfg_.guard.creep_reference_s) {
              h.residual_start_nm = std::max(h.residual_start_nm, h.residual_nm);
            } else if (nc > 0) {
              h.creep_ring[h.creep_seen % nc] = h.residual_nm;
              ++h.creep_seen;
              if (h.creep_seen >= nc) {
                double sum = 0.0;
                for (std::uint32_t j = 0; j < nc; ++j) sum += h.creep_ring[j];
                h.creep_mean_nm = sum / static_cast<double>(nc);
                creep_limit = cfg_.guard.creep_ratio * std::max(h.residual_start_nm, cfg_.guard.floor_nm);
                creep = h.creep_mean_nm > creep_limit;
              }
            }
            const double limit = cfg_.guard.growth_ratio * std::max(h.residual_min_nm, cfg_.guard.floor_nm);
            const auto confirm = static_cast<std::uint32_t>(std::max(cfg_.guard.confirm_windows, 1));
            const bool armed = h.windows > static_cast<std::uint32_t>(std::max(cfg_.guard.warmup_windows, 0));
            const bool over = armed && h.residual_nm > limit;
            h.over_windows = over ? h.over_windows + 1 : 0;
            const double wander_limit = cfg_.guard.wander_ratio * std::max(std::abs(xbar), cfg_.guard.floor_nm);
            const bool wander = armed && adapt && h.wander_nm > wander_limit;
            h.wander_windows = wander ? h.wander_windows + 1 : 0;
            if (over && h.over_windows >= confirm)
              trip(h, GuardReason::residual_growth, limit);
            else if (wander && h.wander_windows >= confirm)
              trip(h, GuardReason::estimate_wander, wander_limit);
            else if (creep)
              trip(h, GuardReason::residual_creep, creep_limit);
          }
        }
      }
    }
    // u_ff = a cos(hθff) + b sin(hθff)
    u_ff += h.a_nm * fh.real() + h.b_nm * fh.imag();
  }
  return u_ff;
}

}  // namespace hdtorque::control

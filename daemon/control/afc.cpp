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

double AfcHarmonicState::amplitude_nm() const noexcept { return std::hypot(a_nm, b_nm); }

Afc::Afc(const AfcConfig& cfg, double period_s, double loop_delay_cycles, Tables tables)
    : cfg_(cfg), T_(period_s), lead_cycles_(loop_delay_cycles + 0.5), tables_(std::move(tables)),
      guard_(cfg.guard, cfg.max_amplitude_nm, period_s, cfg.guard.enabled || cfg.adaptive_phase) {
  w_check_max_ = 2.0 * M_PI * cfg_.check.speed_max_rps;
  n_ = std::min(cfg_.harmonics.size(), kMaxHarmonics);
  for (std::size_t i = 0; i < n_; ++i) {
    hc_[i] = cfg_.harmonics[i];
    h_[i].order = hc_[i].order;
  }
  set_mode(cfg_.mode);
  reset();
}

void Afc::set_mode(AfcMode m) noexcept {
  const AfcMode before = mode_;
  mode_ = m;
  for (std::size_t i = 0; i < n_; ++i) {
    AfcHarmonicState& h = h_[i];
    h.gain = m == AfcMode::dob ? hc_[i].gain_dob : m == AfcMode::conventional ? hc_[i].gain_conventional : 0.0;
    if (m == before) continue;  // `afc on` while on: nothing restarts
    if (m == AfcMode::off) {
      // Off: the estimates go (the next `on` starts from zero, no torque step); the guard's
      // evidence, trips and frozen harmonics stay.
      h.a_nm = h.b_nm = 0.0;
      AfcGuard::paused_from_rt(h.guard);
    } else if (before == AfcMode::off) {
      AfcGuard::resumed_from_rt(h.guard);
    } else {
      AfcGuard::mode_changed_from_rt(h.guard);  // conventional <-> dob: ε changes meaning
    }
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
  h.guard = AfcGuard::State{};
  h.phase = AfcAdaptivePhase::initial(cfg_.adaptive_phase_prior_nm);
  if (h.frozen) ++h.rearms;
  h.frozen = false;
  h.frozen_by_guard = false;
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
  h.trip_residual_nm = r == GuardReason::residual_creep ? h.guard.creep_mean_nm : h.guard.residual_nm;
  h.trip_wander_nm = h.guard.wander_nm;
  h.trip_limit_nm = limit_nm;
  h.trip_amplitude_nm = h.amplitude_nm();
  h.trip_at_bound_s = h.guard.at_bound_s;
  h.a_nm = h.b_nm = 0.0;
  h.frozen = true;
  h.frozen_by_guard = true;
  h.last_reason = r;
  ++h.guard_events;
  AfcGuard::tripped_from_rt(h.guard);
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

  // Adapts only where the loop stability check looked (afc_stability.h): from min_speed_rad_s up
  // to check.speed_max_rps (and, per harmonic, below Nyquist).
  const bool adapt = std::abs(omega) >= cfg_.min_speed_rad_s && std::abs(omega) <= w_check_max_;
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
    if (h.frozen && h.frozen_by_guard && guard_.rearm_due_from_rt(h.guard, h.auto_rearms)) {
      rearm(h);
      ++h.auto_rearms;
      ++h.auto_rearms_total;
    }
    if (!h.frozen) {
      const double w = static_cast<double>(order) * omega;
      AfcGuard::Sample s;
      s.adapt = adapt;
      if (adapt && h.gain > 0.0 && std::abs(w) < w_nyq) {
        // X_h ← X_h + g_h T ε e^{-jhθ} R_h, |X_h| clipped to the bound.
        std::complex<double> rot = cfg_.phase_advance ? rotation(w) : std::complex<double>(1.0, 0.0);
        if (cfg_.adaptive_phase) rot *= h.phase.correction;
        std::complex<double> x(h.a_nm, -h.b_nm);
        x += h.gain * T_ * demod * rot;
        const double m = std::abs(x);
        s.adapted = true;
        s.at_bound = m > cfg_.max_amplitude_nm;
        if (s.at_bound) x *= cfg_.max_amplitude_nm / m;
        h.a_nm = x.real();
        h.b_nm = -x.imag();
      }
      s.x = std::complex<double>(h.a_nm, -h.b_nm);
      s.demod = demod;
      s.theta_m_rad = theta;
      const AfcGuard::Verdict v = guard_.step_from_rt(h.guard, order, s);
      if (v.window_done && cfg_.adaptive_phase && adapt) {
        const std::complex<double> rot_nom = cfg_.phase_advance ? rotation(w) : std::complex<double>(1.0, 0.0);
        AfcAdaptivePhase::window_from_rt(h.phase, v.residual, v.mean_x, rot_nom, cfg_.adaptive_phase_forgetting,
                                         cfg_.adaptive_phase_prior_nm);
      }
      if (v.trip != GuardReason::none) trip(h, v.trip, v.limit_nm);
    }
    // u_ff = a cos(hθff) + b sin(hθff)
    u_ff += h.a_nm * fh.real() + h.b_nm * fh.imag();
  }
  return u_ff;
}

}  // namespace hdtorque::control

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
  ramp_cycles_ = static_cast<std::uint32_t>(std::lround(std::max(0.0, cfg_.switch_on_ramp_s) / T_));
  gain_ramp_cycles_ = static_cast<std::uint32_t>(std::lround(std::max(0.0, cfg_.switch_on_gain_ramp_s) / T_));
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
      h.ramp_left = 0;
      h.gain_ramp_left = 0;
    } else if (before == AfcMode::off) {
      AfcGuard::resumed_from_rt(h.guard);
      if (m == AfcMode::dob && cfg_.seed_from_dob && h.gain > 0.0) seed_from_rt(i);
    } else {
      AfcGuard::mode_changed_from_rt(h.guard);  // conventional <-> dob: ε changes meaning
    }
  }
  if (before == AfcMode::off && m != AfcMode::off && cfg_.map_table) cfg_.map_table->on_reset_from_rt();
}

void Afc::set_estimate_from_rt(std::size_t i, double a, double b, bool ramp_gain) noexcept {
  if (i >= n_ || !std::isfinite(a) || !std::isfinite(b)) return;
  AfcHarmonicState& h = h_[i];
  const double m = std::hypot(a, b);
  const double k = m > cfg_.max_amplitude_nm ? cfg_.max_amplitude_nm / m : 1.0;
  h.a_nm = k * a;
  h.b_nm = k * b;
  h.ramp_left = 0;
  h.gain_ramp_left = ramp_gain ? gain_ramp_cycles_ : 0;
}

void Afc::set_gain(std::size_t i, double g) noexcept {
  if (i >= n_ || !std::isfinite(g) || g < 0.0) return;
  if (mode_ == AfcMode::dob) hc_[i].gain_dob = g;
  if (mode_ == AfcMode::conventional) hc_[i].gain_conventional = g;
  if (mode_ != AfcMode::off) {
    const bool added = !(h_[i].gain > 0.0) && g > 0.0;
    h_[i].gain = g;
    if (added && mode_ == AfcMode::dob && cfg_.seed_from_dob) seed_from_rt(i);  // a harmonic added
  }
}

std::complex<double> Afc::dob_response(double w) const noexcept {
  const auto& tab = tables_.dob_response;
  if (tab.size() < 2 || !(tables_.w_max_rad_s > 0.0)) return {0.0, 0.0};
  const double aw = std::abs(w);
  if (aw > tables_.w_max_rad_s) return {0.0, 0.0};
  const double x = aw / tables_.w_max_rad_s * static_cast<double>(tab.size() - 1);
  const std::size_t i = std::min(static_cast<std::size_t>(x), tab.size() - 2);
  const double f = x - static_cast<double>(i);
  const std::complex<double> r = (1.0 - f) * tab[i] + f * tab[i + 1];
  return w < 0.0 ? std::conj(r) : r;
}

// The switch-on of harmonic i (afc.h, "Switch-on from the DOB's estimate"): the seed, its envelope
// (one raised-cosine step S plus c S', c = −1/p with p the mode's pole seen by the phasor at
// w = h ωm; without a mode one raised cosine of switch_on_ramp_s) and, after it, the gain rising
// from 0 over switch_on_gain_ramp_s (ξ still carries a transient of the switch-on that the full
// gain would integrate).
void Afc::seed_from_rt(std::size_t i) noexcept {
  AfcHarmonicState& h = h_[i];
  h.ramp_left = 0;
  h.gain_ramp_left = 0;
  if (!h.seed_valid || h.frozen) return;
  const double om = h.seed_omega_rad_s;
  const double w = static_cast<double>(hc_[i].order) * om;
  if (std::abs(om) < cfg_.min_speed_rad_s || std::abs(om) > w_check_max_ || std::abs(w) >= M_PI / T_) return;
  const std::complex<double> g = dob_response(w);
  if (!(std::abs(g) > 1e-6)) return;
  // The loop's fixed point: ξ_h = Ξ − G X = 0.
  std::complex<double> x = std::complex<double>(h.seed_xi_re, h.seed_xi_im) / g;
  const double m = std::abs(x);
  if (!std::isfinite(m)) return;
  if (m > cfg_.max_amplitude_nm) x *= cfg_.max_amplitude_nm / m;
  h.seed_a_nm = x.real();
  h.seed_b_nm = -x.imag();
  ++h.seeds;
  h.gain_ramp_left = gain_ramp_cycles_;
  // The envelope: one step; around the mode the IMC leaves undamped, with the term that cancels
  // the mode's pole in the phasor's response.
  h.ramp_n = ramp_cycles_;
  h.ramp_c_re = h.ramp_c_im = 0.0;
  const double wd = tables_.mode_w_rad_s;
  if (wd > 0.0) {
    const std::complex<double> p(-tables_.mode_decay_per_s, std::copysign(wd, w) - w);
    const double len = std::min(std::max(4.0 * M_PI / (std::abs(w) + wd), M_PI / std::abs(p)), cfg_.max_shaping_s);
    h.ramp_n = static_cast<std::uint32_t>(std::lround(len / T_));
    const std::complex<double> c = -1.0 / p;
    if (h.ramp_n > 0 && std::isfinite(c.real()) && std::isfinite(c.imag())) {
      h.ramp_c_re = c.real();
      h.ramp_c_im = c.imag();
    }
  }
  if (h.ramp_n == 0) {
    h.a_nm = h.seed_a_nm;
    h.b_nm = h.seed_b_nm;
  } else {
    h.ramp_left = h.ramp_n;
  }
}

void Afc::restart_projection_from_rt() noexcept {
  win_open_ = false;
  for (std::size_t i = 0; i < n_; ++i) h_[i].seed_valid = false;
}

void Afc::project_from_rt(double xi, double theta, double omega, std::complex<double> e1) noexcept {
  if (!win_open_) {
    win_open_ = true;
    win_theta0_ = theta;
    win_e0_ = std::conj(e1);
    win_omega_sum_ = 0.0;
    win_w_sum_ = 0.0;
    win_n_ = 0;
    for (std::size_t i = 0; i < n_; ++i) sums_[i] = Sums{};
  }
  // Raised-cosine (Hann) weight over the revolution, 0 at both ends: ξ carries the sensor noise
  // amplified by Q_do P^-1 up to the DOB's cut-off, which a window with hard edges leaks into the
  // fit at h ωm (quasi_constant.yaml at 11.4 rps: 4.8 % rms error of Ξ_2 per revolution, 0.7 %
  // with this weight).
  const double wgt = 0.5 * (1.0 - (e1 * win_e0_).real());
  for (std::size_t i = 0; i < n_; ++i) {
    std::complex<double> eh(1.0, 0.0);
    for (int p = 0; p < hc_[i].order; ++p) eh *= e1;
    Sums& q = sums_[i];
    const double c = eh.real(), s = eh.imag();
    const double wc = wgt * c, ws = wgt * s;
    q.x += wgt * xi;
    q.xc += xi * wc;
    q.xs += xi * ws;
    q.c += wc;
    q.s += ws;
    q.cc += wc * c;
    q.ss += ws * s;
    q.cs += wc * s;
  }
  win_omega_sum_ += wgt * omega;
  win_w_sum_ += wgt;
  ++win_n_;
  // A window longer than a revolution at min_speed_rad_s: too slow to fit, start again.
  const double max_n = 2.0 * M_PI / (std::max(cfg_.min_speed_rad_s, 1e-3) * T_);
  if (static_cast<double>(win_n_) > max_n) {
    restart_projection_from_rt();
    return;
  }
  if (std::abs(theta - win_theta0_) < 2.0 * M_PI) return;
  // One revolution: weighted least squares of ξ onto (1, c, s), by Cramer's rule on the normal
  // equations.
  const double n = win_w_sum_;
  if (!(n > 0.0)) {
    restart_projection_from_rt();
    return;
  }
  for (std::size_t i = 0; i < n_; ++i) {
    const Sums& q = sums_[i];
    const double m00 = n, m01 = q.c, m02 = q.s, m11 = q.cc, m12 = q.cs, m22 = q.ss;
    const double det = m00 * (m11 * m22 - m12 * m12) - m01 * (m01 * m22 - m12 * m02) + m02 * (m01 * m12 - m11 * m02);
    AfcHarmonicState& h = h_[i];
    if (!(std::abs(det) > 1e-9 * n * n * n)) {
      h.seed_valid = false;
      continue;
    }
    const double ca = (m00 * (q.xc * m22 - m12 * q.xs) - q.x * (m01 * m22 - m12 * m02) + m02 * (m01 * q.xs - q.xc * m02)) / det;
    const double cb = (m00 * (m11 * q.xs - q.xc * m12) - m01 * (m01 * q.xs - q.xc * m02) + q.x * (m01 * m12 - m11 * m02)) / det;
    // ξ ≈ c0 + ca cos hθ + cb sin hθ = c0 + Re((ca − j cb) e^{jhθ}).
    h.seed_xi_re = ca;
    h.seed_xi_im = -cb;
    h.seed_omega_rad_s = win_omega_sum_ / n;
    h.seed_valid = std::isfinite(ca) && std::isfinite(cb);
  }
  win_open_ = false;
}

void Afc::rearm(AfcHarmonicState& h) noexcept {
  h.a_nm = h.b_nm = 0.0;
  h.ramp_left = 0;
  h.gain_ramp_left = 0;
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
  if (cfg_.map_table) cfg_.map_table->on_reset_from_rt();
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
  h.ramp_left = 0;
  h.gain_ramp_left = 0;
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

// The seed's shaped envelope for harmonic h (its adaptation holds until it is complete):
// X = X_seed (S + c S') at cycle kk of ramp_n, S(f) = (1 − cos πf) / 2, S' = π sin(πf) / (2 L).
void Afc::ramp_seed_from_rt(AfcHarmonicState& h) noexcept {
  const double n = static_cast<double>(h.ramp_n);
  const double f = std::clamp(static_cast<double>(h.ramp_n - h.ramp_left + 1) / n, 0.0, 1.0);
  const double s = 0.5 * (1.0 - std::cos(M_PI * f));
  const double ds = 0.5 * M_PI / (n * T_) * std::sin(M_PI * f);
  std::complex<double> x = std::complex<double>(h.seed_a_nm, -h.seed_b_nm) *
                           (s + ds * std::complex<double>(h.ramp_c_re, h.ramp_c_im));
  const double m = std::abs(x);
  if (m > cfg_.max_amplitude_nm) x *= cfg_.max_amplitude_nm / m;
  h.a_nm = x.real();
  h.b_nm = -x.imag();
  --h.ramp_left;
}

// X_h ← X_h + g_h T ε e^{-jhθ} R_h(w), |X_h| clipped to the bound (s.adapted, s.at_bound).
void Afc::adapt_estimate_from_rt(AfcHarmonicState& h, double w, std::complex<double> demod,
                                 AfcGuard::Sample& s) noexcept {
  std::complex<double> rot = cfg_.phase_advance ? rotation(w) : std::complex<double>(1.0, 0.0);
  if (cfg_.adaptive_phase) rot *= h.phase.correction;
  std::complex<double> x(h.a_nm, -h.b_nm);
  double g = h.gain;
  if (cfg_.min_notch_q > 0.0) g = std::min(g, std::abs(w) / cfg_.min_notch_q);
  if (h.gain_ramp_left > 0) {
    // After a switch-on the gain rises from 0 (raised cosine): the integrator does not act at
    // full gain on the transient the switch-on leaves in ξ.
    const double f = 1.0 - static_cast<double>(h.gain_ramp_left) / static_cast<double>(gain_ramp_cycles_);
    g *= 0.5 * (1.0 - std::cos(M_PI * f));
    --h.gain_ramp_left;
  }
  x += g * T_ * demod * rot;
  const double m = std::abs(x);
  s.adapted = true;
  s.at_bound = m > cfg_.max_amplitude_nm;
  if (s.at_bound) x *= cfg_.max_amplitude_nm / m;
  h.a_nm = x.real();
  h.b_nm = -x.imag();
}

// One sample of a harmonic that is not frozen: the envelope or the adaptation, then the guard (and
// the adaptive phase on a completed window); a trip zeroes and freezes it.
void Afc::update_harmonic_from_rt(std::size_t i, const HarmonicSample& in) noexcept {
  AfcHarmonicState& h = h_[i];
  const int order = hc_[i].order;
  const double w = static_cast<double>(order) * in.omega;
  AfcGuard::Sample s;
  const bool ramping = h.ramp_left > 0;
  s.adapt = in.adapt && !ramping;
  if (ramping) {
    ramp_seed_from_rt(h);
  } else if (in.adapt && h.gain > 0.0 && std::abs(w) < in.w_nyq) {
    adapt_estimate_from_rt(h, w, in.demods[i], s);
  }
  s.x = std::complex<double>(h.a_nm, -h.b_nm);
  s.demod = in.demods[i];
  s.eps = in.eps;
  s.demods = in.demods;
  s.n_demods = n_;
  s.theta_m_rad = in.theta;
  const AfcGuard::Verdict v = guard_.step_from_rt(h.guard, order, s);
  if (v.window_done && cfg_.adaptive_phase && in.adapt) {
    const std::complex<double> rot_nom = cfg_.phase_advance ? rotation(w) : std::complex<double>(1.0, 0.0);
    AfcAdaptivePhase::window_from_rt(h.phase, v.residual, v.mean_x, rot_nom, cfg_.adaptive_phase_forgetting,
                                     cfg_.adaptive_phase_prior_nm);
  }
  if (v.trip != GuardReason::none) trip(h, v.trip, v.limit_nm);
}

double Afc::step(double eps_dob, double eps_conv, double theta, double omega) noexcept {
  if (n_ == 0) return 0.0;
  if (cfg_.seed_from_dob) {
    if (std::isfinite(eps_dob) && std::isfinite(theta) && std::isfinite(omega))
      project_from_rt(eps_dob, theta, omega, std::complex<double>(std::cos(theta), std::sin(theta)));
    else
      restart_projection_from_rt();
  }
  if (mode_ == AfcMode::off) return 0.0;
  const double eps = mode_ == AfcMode::dob ? eps_dob : eps_conv;
  if (!std::isfinite(eps) || !std::isfinite(theta) || !std::isfinite(omega)) return 0.0;

  // Adapts only where the loop stability check looked (afc_stability.h): from min_speed_rad_s up
  // to check.speed_max_rps (and, per harmonic, below Nyquist).
  const bool adapt = std::abs(omega) >= cfg_.min_speed_rad_s && std::abs(omega) <= w_check_max_;
  if (cfg_.map_table) cfg_.map_table->step_from_rt(*this, eps_dob, theta, omega, adapt);  // warm start (afc_map.h)
  const double theta_ff = cfg_.predict_angle ? theta + omega * lead_cycles_ * T_ : theta;
  // e^{jθ} and e^{jθff}; harmonics by repeated multiplication (two sincos per step).
  const std::complex<double> e1(std::cos(theta), std::sin(theta));
  const std::complex<double> f1(std::cos(theta_ff), std::sin(theta_ff));
  const double w_nyq = M_PI / T_;

  // ε e^{-jhθ} of every harmonic (its mean is half the residual phasor at that harmonic; the guard
  // of each takes all of them for its noise floor) and e^{jhθff}.
  std::array<std::complex<double>, kMaxHarmonics> demods{}, fhs{};
  for (std::size_t i = 0; i < n_; ++i) {
    std::complex<double> eh(1.0, 0.0), fh(1.0, 0.0);
    for (int p = 0; p < hc_[i].order; ++p) {
      eh *= e1;
      fh *= f1;
    }
    demods[i] = eps * std::conj(eh);
    fhs[i] = fh;
  }

  const HarmonicSample in{adapt, eps, theta, omega, w_nyq, demods.data()};
  double u_ff = 0.0;
  for (std::size_t i = 0; i < n_; ++i) {
    AfcHarmonicState& h = h_[i];
    const std::complex<double> fh = fhs[i];
    if (h.frozen && h.frozen_by_guard && guard_.rearm_due_from_rt(h.guard, h.auto_rearms)) {
      rearm(h);
      ++h.auto_rearms;
      ++h.auto_rearms_total;
    }
    if (!h.frozen) update_harmonic_from_rt(i, in);
    // u_ff = a cos(hθff) + b sin(hθff)
    u_ff += h.a_nm * fh.real() + h.b_nm * fh.imag();
  }
  return u_ff;
}

}  // namespace hdtorque::control

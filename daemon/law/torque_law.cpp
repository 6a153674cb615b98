#include "daemon/law/torque_law.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>

#include "daemon/design/design_torque_controller.h"
#include "daemon/config/daemon_config.h"
#include "daemon/config/law_binding.h"

namespace hdtorque::daemon {

std::string TorqueLaw::check_gain_change_non_rt(int harmonic, double gain, std::size_t axis) const {
  double g[kMaxHarmonics];
  bool frozen[kMaxHarmonics];
  const int n = harmonic_gains(g, frozen, static_cast<int>(kMaxHarmonics));
  const control::AfcMode mode = afc_mode_from_any();
  if (mode == control::AfcMode::off) {
    char b[200];
    std::snprintf(b, sizeof b,
                  "gain %g for harmonic %d on axis %zu refused: the AFC is off, and a gain applies to the mode "
                  "that runs; turn it on first (hdtorquectl afc on [dob|conventional])",
                  gain, harmonic, axis);
    return b;
  }
  const std::vector<double> current(g, g + n);  // the active mode's gains
  return daemon::check_gain_change_non_rt(ctl_.config(), mode, current, harmonic, gain, axis);
}

std::unique_ptr<TorqueLaw> make_torque_law_non_rt(const AxisConfig& axis) {
  return std::make_unique<TorqueLaw>(axis.controller, axis.reference);
}

namespace {
// The controller's configuration with its AFC pointing to the law's warm-start table.
control::ControllerConfig with_map(const control::ControllerConfig& ctl, control::AfcMap* map) {
  control::ControllerConfig c = ctl;
  c.afc.map_table = map;
  return c;
}
std::vector<int> afc_orders(const control::ControllerConfig& ctl) {
  std::vector<int> o;
  for (const auto& h : ctl.afc.harmonics) o.push_back(h.order);
  return o;
}
}  // namespace

TorqueLaw::TorqueLaw(const control::ControllerConfig& ctl, const control::ReferenceConfig& ref)
    : map_(std::make_unique<control::AfcMap>(ctl.afc.map, afc_orders(ctl), ctl.period_s)),
      ctl_(control::design_torque_controller(with_map(ctl, map_.get()))), est_(ctl.estimator, ctl.period_s), configured_ref_(ref),
      refs_{control::ReferenceGenerator(ref), control::ReferenceGenerator(ref)},
      configured_mode_(ctl.afc.mode), harmonics_(ctl_.afc()) {
  afc_mode_.store(static_cast<int>(ctl_.afc_mode()));
  ref_type_.store(static_cast<int>(ref.type));
}

LawOutput TorqueLaw::update_from_rt(const LawInput& in) noexcept {
  if (hold_pending_) {  // the previous cycle's held command, as the drive applies it
    ctl_.hold_from_rt(in.applied_nm);
    hold_pending_ = false;
    for (int i = 0; i < deferred_count_; ++i) apply_command_from_rt(deferred_[i]);
    deferred_count_ = 0;
  }
  map_->service_from_rt();  // `hdtorquectl afc save`: the snapshot of the warm-start map
  if (ident_.on_cycle_from_rt(in).ended) ident_ended_from_rt();
  LawOutput o = in.held;
  if (in.controlling) {
    if (in.start) reset_state_from_rt();
    if (in.fresh) {
      o = step_from_rt(in);
    } else {
      if (ident_.active_from_rt() || hold_) o = ident_step_from_rt(last_y_, false, last_theta_, last_omega_);
      hold_pending_ = !in.start;  // a law just reset has no step to hold
    }
  }
  report_from_rt(o.report);
  return o;
}

void TorqueLaw::report_from_rt(LawReport& r) const noexcept {
  if (!ext_) return;
  r.theta_m_rad = last_theta_;
  r.omega_m_rad_s = last_omega_;
  r.u_afc_nm = last_u_ff_afc_;
  r.safe_reference_nm = refs_[active_.load(std::memory_order_relaxed)].state().r_nm;
  r.afc_on = ctl_.afc_mode() != control::AfcMode::off;
  const std::size_t n = std::min(ctl_.harmonic_count(), static_cast<std::size_t>(kLawReportHarmonics));
  for (std::size_t i = 0; i < n; ++i) {
    const auto& h = ctl_.harmonic(i);
    r.harmonic_order[i] = h.order;
    r.harmonic_a_nm[i] = h.a_nm;
    r.harmonic_b_nm[i] = h.b_nm;
  }
  r.harmonic_count = static_cast<int>(n);
}

LawOutput TorqueLaw::step_from_rt(const LawInput& in) noexcept {
  const control::AngleEstimate ae = est_.step(in.counts, in.elapsed_cycles);
  if (ident_.active_from_rt() || hold_) {
    const LawOutput o = ident_step_from_rt(in.y_nm, true, ae.theta_m_rad, ae.omega_m_rad_s);
    publish_from_rt();
    return o;
  }
  control::ReferenceGenerator& ref = refs_[active_.load(std::memory_order_relaxed)];
  control::ControllerInput ci;
  ci.y_nm = in.y_nm;
  ci.theta_m_rad = ae.theta_m_rad;
  ci.omega_m_rad_s = ae.omega_m_rad_s;
  ci.r_nm = ref.step(in.t_s, ae.theta_m_rad);
  // reference.preview: the IMC follows the generator's r(k + n) (two-degree-of-freedom path).
  const double n_ahead = control::preview_cycles(ref.config(), ctl_.reference_delay_cycles());
  const double generator_preview =
      n_ahead > 0.0 ? ref.preview_from_rt(in.t_s, ae.theta_m_rad, ae.omega_m_rad_s, n_ahead * ctl_.config().period_s)
                    : std::numeric_limits<double>::quiet_NaN();
  ci.r_preview_nm = generator_preview;
  if (ext_) {  // the client's reference and feedforward, after the freshness policy
    const exchange::FreshnessOutput& fo = ext_->step_from_rt(ci.r_nm);
    external_afc_from_rt(fo.afc_on);
    ci.r_nm = fo.reference_nm;
    ci.feedforward_nm = fo.feedforward_nm;
    // The client's slope (layout version 4) gives r(k + n) = r + (dr/dt) n T, n = the controller's
    // reference delay; a ramp to or from the safe reference is previewed as the ramp it is, onto
    // the target's value n cycles on (the client's slope, the safe generator's preview, or its
    // value now); the safe generator's preview while it alone is followed; otherwise none.
    ci.r_preview_nm = std::numeric_limits<double>::quiet_NaN();
    const double lim = ctl_.config().torque_limit_nm;
    const double n_ref = ctl_.reference_delay_cycles();
    const double ahead_s = n_ref * ctl_.config().period_s;
    if (fo.has_rate) {
      ci.r_preview_nm = std::clamp(fo.reference_nm + fo.reference_rate_nm_s * ahead_s, -lim, lim);
    } else if (fo.has_ramp) {
      double x_ahead = fo.ramp.target_nm;
      if (fo.ramp.target_has_rate) {
        x_ahead += fo.ramp.target_rate_nm_s * ahead_s;
      } else if (fo.source == exchange::Source::configured && std::isfinite(generator_preview)) {
        x_ahead = generator_preview;
      }
      ci.r_preview_nm = std::clamp(exchange::ramp_preview_nm(fo.ramp, n_ref, x_ahead), -lim, lim);
    } else if (fo.source == exchange::Source::configured && !fo.ramping) {
      ci.r_preview_nm = generator_preview;
    }
  }
  ci.limit_nm = in.limit_nm;
  ci.hold_adaptation = in.hold_adaptation;
  map_->set_load_from_rt(ci.r_nm);  // the warm-start map's load bin
  const control::ControllerOutput co = ctl_.step(ci);
  // controller.afc.switch_on_revolution: the controller may have switched its AFC on by itself.
  afc_mode_.store(static_cast<int>(ctl_.afc_mode()), std::memory_order_relaxed);
  last_y_ = in.y_nm;
  last_theta_ = ae.theta_m_rad;
  last_omega_ = ae.omega_m_rad_s;
  last_u_ff_afc_ = co.u_ff_nm;
  LawOutput o;
  o.r_nm = ci.r_nm;
  o.u_nm = co.u_nm;
  o.u_fb_nm = co.u_fb_nm;
  o.u_ff_nm = co.u_ff_nm;
  o.xi_nm = co.xi_nm;
  o.theta_m_rad = ae.theta_m_rad;
  o.omega_m_rad_s = ae.omega_m_rad_s;
  o.afc_mode = static_cast<std::uint8_t>(ctl_.afc_mode());
  publish_from_rt();
  return o;
}

LawOutput TorqueLaw::ident_step_from_rt(double y_nm, bool fresh, double theta, double omega) noexcept {
  last_y_ = y_nm;
  last_theta_ = theta;
  last_omega_ = omega;
  LawOutput o;
  o.theta_m_rad = theta;
  o.omega_m_rad_s = omega;
  o.afc_mode = 0;
  if (!ident_.active_from_rt()) return o;  // hold: zero torque
  o.r_nm = ident_.reference_from_rt();
  bool sat = false;
  if (ident_.running_from_rt() && ident_.mode_from_rt() == IdentMode::free) {
    if (fresh) {
      control::ControllerInput ci;
      ci.y_nm = y_nm;
      ci.theta_m_rad = theta;
      ci.omega_m_rad_s = omega;
      ci.r_nm = o.r_nm;
      ci.hold_adaptation = true;  // the AFC is off here; nor may afc.switch_on_revolution switch it on
      const control::ControllerOutput co = ctl_.step(ci);
      last_u_free_ = co.u_nm;
      sat = co.saturated;
      o.u_fb_nm = co.u_fb_nm;
      o.xi_nm = co.xi_nm;
    }
  }
  const IdentRun::Step s = ident_.step_from_rt(y_nm, fresh, last_u_free_, sat, theta, omega);
  o.u_nm = s.u_nm;
  if (s.ended) ident_ended_from_rt();
  return o;
}

void TorqueLaw::ident_ended_from_rt() noexcept {
  ctl_.reset();
  last_u_free_ = 0.0;
  if (ident_.state_from_any() == IdentState::done) {
    ctl_.set_afc_mode(afc_before_);
    hold_ = false;
  } else {
    hold_ = true;
  }
  hold_pub_.store(hold_, std::memory_order_release);
  afc_mode_.store(static_cast<int>(ctl_.afc_mode()), std::memory_order_relaxed);
}

void TorqueLaw::attach_external_non_rt(exchange::Segment* segment, const exchange::FreshnessConfig& fc) {
  ext_ = std::make_unique<ExternalReference>(segment, fc, ctl_.config().torque_limit_nm);
}

void TorqueLaw::external_afc_from_rt(bool on) noexcept {
  const int want = on ? 1 : 0;
  if (want == ext_afc_req_) return;  // an edge of the request: hdtorquectl afc on/off still act between
  ext_afc_req_ = want;
  control::AfcMode m = control::AfcMode::off;
  if (on) m = configured_mode_ == control::AfcMode::off ? control::AfcMode::dob : configured_mode_;
  ctl_.set_afc_mode(m);
  afc_mode_.store(static_cast<int>(m), std::memory_order_relaxed);
}

bool TorqueLaw::prepare_identification_non_rt(IdentPlan* plan, LawCommand& cmd) {
  IdentPlan* expected = nullptr;
  if (!pending_plan_.compare_exchange_strong(expected, plan, std::memory_order_acq_rel)) return false;
  cmd = LawCommand{};
  cmd.kind = LawCommand::Kind::ident_start;
  return true;
}

void TorqueLaw::publish_from_rt() noexcept { harmonics_.publish_from_rt(ctl_.afc()); }

int TorqueLaw::poll_guard_events_non_rt(GuardEvent* out, int max) {
  return harmonics_.poll_guard_events_non_rt(out, max);
}

std::uint64_t TorqueLaw::guard_trips_from_any() const noexcept {
  const HarmonicSnapshot s = harmonics_.snapshot_non_rt();
  std::uint64_t n = 0;
  for (int i = 0; i < s.count; ++i) n += s.h[static_cast<std::size_t>(i)].trips;
  return n;
}

std::uint64_t TorqueLaw::guard_rearms_from_any() const noexcept {
  const HarmonicSnapshot s = harmonics_.snapshot_non_rt();
  std::uint64_t n = 0;
  for (int i = 0; i < s.count; ++i) n += s.h[static_cast<std::size_t>(i)].rearms;
  return n;
}

void TorqueLaw::reset_state_from_rt() noexcept {
  ctl_.reset();
  est_.reset();
}

void TorqueLaw::command_from_rt(const LawCommand& cmd) noexcept {
  if (hold_pending_ && deferred_count_ < static_cast<int>(std::size(deferred_))) {
    deferred_[deferred_count_++] = cmd;
    return;
  }
  apply_command_from_rt(cmd);
}

void TorqueLaw::apply_command_from_rt(const LawCommand& cmd) noexcept {
  using K = LawCommand::Kind;
  // During a run and in the hold the AFC stays off: afc on/off set the mode restored afterwards.
  if ((ident_.active_from_rt() || hold_) && (cmd.kind == K::afc_on || cmd.kind == K::afc_off)) {
    if (cmd.kind == K::afc_off) {
      afc_before_ = control::AfcMode::off;
    } else {
      control::AfcMode m = configured_mode_;
      if (cmd.afc_kind == 1) m = control::AfcMode::conventional;
      if (cmd.afc_kind == 2) m = control::AfcMode::dob;
      if (m == control::AfcMode::off) m = control::AfcMode::dob;
      afc_before_ = m;
    }
    return;
  }
  switch (cmd.kind) {
    case K::afc_on: {
      control::AfcMode m = configured_mode_;
      if (cmd.afc_kind == 1) m = control::AfcMode::conventional;
      if (cmd.afc_kind == 2) m = control::AfcMode::dob;
      if (m == control::AfcMode::off) m = control::AfcMode::dob;
      ctl_.set_afc_mode(m);
      break;
    }
    case K::afc_off: ctl_.set_afc_mode(control::AfcMode::off); break;
    case K::afc_reset:
      ctl_.reset_afc();
      map_->clear_from_rt();  // the operator restarts the adaptation: the warm-start map goes too
      break;
    case K::reference_constant:
      refs_[active_.load(std::memory_order_relaxed)].set_value_from_rt(cmd.a);
      break;
    case K::reference_slot: {
      const int slot = cmd.harmonic & 1;
      const double r_now = refs_[active_.load(std::memory_order_relaxed)].state().r_nm;
      refs_[slot].reset();
      if (cmd.from_current) refs_[slot].rebase_from_rt(r_now);  // a step from the reference in force
      active_.store(slot, std::memory_order_release);
      pending_.store(-1, std::memory_order_release);
      ref_type_.store(static_cast<int>(refs_[slot].config().type), std::memory_order_relaxed);
      break;
    }
    case K::gain:
      for (std::size_t i = 0; i < ctl_.harmonic_count(); ++i)
        if (ctl_.harmonic(i).order == cmd.harmonic) ctl_.set_gain(i, cmd.a);
      break;
    case K::reset: reset_state_from_rt(); break;
    case K::ident_start: {
      IdentPlan* p = pending_plan_.exchange(nullptr, std::memory_order_acq_rel);
      if (p == nullptr || ident_.active_from_rt()) break;
      if (!hold_) afc_before_ = ctl_.afc_mode();
      ctl_.set_afc_mode(control::AfcMode::off);
      ctl_.reset();
      last_u_free_ = 0.0;
      hold_ = false;
      hold_pub_.store(false, std::memory_order_release);
      ident_.start_from_rt(p);
      if (!ident_.active_from_rt()) ident_ended_from_rt();  // refused plan: the hold
      break;
    }
    case K::ident_abort: ident_.abort_from_rt(); break;
    case K::ident_release:
      if (hold_ && !ident_.active_from_rt()) {
        hold_ = false;
        hold_pub_.store(false, std::memory_order_release);
        ctl_.reset();
        ctl_.set_afc_mode(afc_before_);
      }
      break;
    default: break;  // other reference kinds arrive as reference_slot
  }
  publish_from_rt();
  afc_mode_.store(static_cast<int>(ctl_.afc_mode()), std::memory_order_relaxed);
}

int TorqueLaw::harmonics(int* orders, double* cos_nm, double* sin_nm, int max) const noexcept {
  const HarmonicSnapshot s = harmonics_.snapshot_non_rt();
  const int n = std::min(max, s.count);
  for (int i = 0; i < n; ++i) {
    const auto& h = s.h[static_cast<std::size_t>(i)];
    orders[i] = h.order;
    cos_nm[i] = h.a_nm;
    sin_nm[i] = h.b_nm;
  }
  return n;
}

int TorqueLaw::harmonic_gains(double* gain, bool* frozen, int max) const noexcept {
  const HarmonicSnapshot s = harmonics_.snapshot_non_rt();
  const int n = std::min(max, s.count);
  for (int i = 0; i < n; ++i) {
    gain[i] = s.h[static_cast<std::size_t>(i)].gain;
    frozen[i] = s.h[static_cast<std::size_t>(i)].frozen;
  }
  return n;
}

bool TorqueLaw::prepare_reference_non_rt(const control::ReferenceConfig& ref, LawCommand& cmd) {
  if (pending_.load(std::memory_order_acquire) >= 0) return false;
  const int slot = 1 - active_.load(std::memory_order_acquire);
  control::ReferenceConfig r = ref;  // the axis' reference.preview applies to run-time references too
  r.preview = configured_ref_.preview;
  r.preview_cycles = configured_ref_.preview_cycles;
  refs_[slot] = control::ReferenceGenerator(r);
  pending_.store(slot, std::memory_order_release);
  cmd = LawCommand{};
  cmd.kind = LawCommand::Kind::reference_slot;
  cmd.harmonic = slot;
  return true;
}

}  // namespace hdtorque::daemon

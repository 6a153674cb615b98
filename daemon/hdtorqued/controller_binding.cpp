#include "daemon/hdtorqued/controller_binding.h"

#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <limits>
#include <string>

#include "daemon/control/afc_stability.h"
#include "daemon/control/control_yaml.h"

namespace hdtorque::daemon {

void bind_axis_config_non_rt(AxisConfig& axis, const ConfigNode& controller, const ConfigNode* reference,
                             double period_s) {
  ConfigNode ctl_node = controller;
  // The CAN cycle latches the command at the next SYNC: the bus delay is exactly one cycle here
  // (hdtorque-sim may simulate others). Checked first: the AFC check depends on it.
  if (ctl_node.has("loop_delay_cycles")) {
    ConfigNode probe = controller;
    const double l = probe.get_in_range("loop_delay_cycles", 0.0, 20.0, 1.0);
    if (l != 1.0)
      probe.fail("loop_delay_cycles", "must be 1 for hdtorqued: the command computed in cycle k is latched at "
                                      "SYNC k+1 (got " + std::to_string(l) + ")");
  }
  axis.controller = control::load_controller_config(ctl_node, period_s);
  const control::ControllerConfig& ctl = axis.controller;
  if (reference && is_external_reference(*reference)) {
    ConfigNode ref_node = *reference;
    axis.external = load_external_reference_config(ref_node, period_s);
    if (exchange::segment_name("default", axis.name).empty())
      ref_node.fail("type", "an external reference names its segment after the axis: axis name '" + axis.name +
                                "' must be 1..31 characters of A-Z a-z 0-9 _ -");
    // The law's generator is the safe reference (safe: zero leaves it at constant 0, unused).
    if (axis.external->freshness.safe == exchange::SafeReference::configured)
      axis.reference = axis.external->safe_reference;
  } else if (reference) {
    ConfigNode ref_node = *reference;
    axis.reference = control::load_reference_config(ref_node, period_s);
  }
  axis.scaling.torque_limit_nm = ctl.torque_limit_nm;
  // In output Nm: rated (motor side) x gear ratio x efficiency x 0x6072 / 1000. A rated torque read
  // from the drive is checked after the upload (torque_scaling_problem, at start-up).
  if (axis.scaling.rated_given) {
    const std::string why = torque_limit_problem(axis.scaling, axis.scaling.rated_torque_nm);
    if (!why.empty()) ctl_node.fail("torque_limit_nm", why);
  }
  axis.scaling.counts_per_rev = static_cast<double>(ctl.estimator.counts_per_rev);
}

std::string check_gain_change_non_rt(const control::ControllerConfig& cfg, control::AfcMode mode,
                                     const std::vector<double>& current_gains, int harmonic, double gain,
                                     std::size_t axis) {
  if (mode == control::AfcMode::off) mode = control::AfcMode::dob;
  control::ControllerConfig c = cfg;
  std::size_t idx = c.afc.harmonics.size();
  for (std::size_t i = 0; i < c.afc.harmonics.size(); ++i) {
    auto& h = c.afc.harmonics[i];
    const double g = i < current_gains.size() ? current_gains[i]
                                              : (mode == control::AfcMode::dob ? h.gain_dob : h.gain_conventional);
    (mode == control::AfcMode::dob ? h.gain_dob : h.gain_conventional) = g;
    if (h.order == harmonic) idx = i;
  }
  char head[160];
  std::snprintf(head, sizeof head, "gain %g for harmonic %d on axis %zu refused: ", gain, harmonic, axis);
  if (idx == c.afc.harmonics.size()) return std::string(head) + "harmonic not configured";
  auto& target = mode == control::AfcMode::dob ? c.afc.harmonics[idx].gain_dob : c.afc.harmonics[idx].gain_conventional;
  auto largest = [&]() {
    control::ControllerConfig z = c;
    (mode == control::AfcMode::dob ? z.afc.harmonics[idx].gain_dob : z.afc.harmonics[idx].gain_conventional) = 0.0;
    char b[64];
    std::snprintf(b, sizeof b, "; largest stable gain %.4g", control::max_stable_gain(z, mode, idx));
    return std::string(b);
  };
  try {
    if (!(gain >= 0.0) || gain * c.period_s > 1.0)
      return std::string(head) + "gain times period exceeds 1 (" + control::to_string(mode) + " AFC)" + largest();
    target = gain;
    const control::AfcStabilityReport r = control::check_afc_stability(c, mode);
    if (r.ok) return "";
    return std::string(head) + r.describe() + largest();
  } catch (const std::exception& e) {
    return std::string(head) + e.what();
  }
}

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
      ctl_(with_map(ctl, map_.get())), est_(ctl.estimator, ctl.period_s), configured_ref_(ref),
      refs_{control::ReferenceGenerator(ref), control::ReferenceGenerator(ref)},
      configured_mode_(ctl.afc.mode), harmonics_(ctl_.afc()) {
  afc_mode_.store(static_cast<int>(ctl_.afc_mode()));
  ref_type_.store(static_cast<int>(ref.type));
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
    // reference delay; the safe generator's preview only while it alone is followed (not during a
    // ramp to or from it); otherwise none.
    ci.r_preview_nm = std::numeric_limits<double>::quiet_NaN();
    if (fo.has_rate) {
      const double lim = ctl_.config().torque_limit_nm;
      const double ahead = fo.reference_nm + fo.reference_rate_nm_s * ctl_.reference_delay_cycles() * ctl_.config().period_s;
      ci.r_preview_nm = std::clamp(ahead, -lim, lim);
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

void TorqueLaw::cycle_from_rt(const LawCycleInfo& info) noexcept {
  map_->service_from_rt();  // `hdtorquectl afc save`: the snapshot of the warm-start map
  if (ext_) ext_->read_from_rt();
  if (ident_.on_cycle_from_rt(info).ended) ident_ended_from_rt();
}

void TorqueLaw::missed_from_rt(LawOutput& held) noexcept {
  if (!ident_.active_from_rt() && !hold_) return;
  held = ident_step_from_rt(last_y_, false, last_theta_, last_omega_);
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

void TorqueLaw::applied_from_rt(const LawApplied& a) noexcept {
  if (!ext_) return;
  exchange::State s;
  s.cycle = a.cycle;
  s.sync_time_ns = static_cast<std::uint64_t>(a.sync_ns);
  s.sensor_torque_nm = a.y_nm;
  s.motor_position_rad = last_theta_;
  s.motor_speed_rad_s = last_omega_;
  s.applied_torque_nm = a.u_nm;
  s.u_ff_nm = (a.fault_flags & kLawFaultNotControlling) ? 0.0 : last_u_ff_afc_;
  const std::size_t n = std::min(ctl_.harmonic_count(), exchange::kMaxHarmonics);
  for (std::size_t i = 0; i < n; ++i) {
    const auto& h = ctl_.harmonic(i);
    s.afc_amplitude_nm[i] = std::hypot(h.a_nm, h.b_nm);
    s.afc_harmonic[i] = static_cast<std::uint32_t>(h.order);
  }
  s.afc_count = static_cast<std::uint32_t>(n);
  s.statusword = a.statusword;
  s.fault_flags = a.fault_flags;
  s.afc_on = ctl_.afc_mode() != control::AfcMode::off ? 1u : 0u;
  ext_->publish_from_rt(s, refs_[active_.load(std::memory_order_relaxed)].state().r_nm);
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

namespace {

// Non-RT: printf into a string of exactly the length the text needs.
__attribute__((format(printf, 1, 2))) std::string format_non_rt(const char* fmt, ...) {
  std::va_list args;
  va_start(args, fmt);
  std::va_list again;
  va_copy(again, args);
  const int n = std::vsnprintf(nullptr, 0, fmt, args);
  va_end(args);
  std::string s(n > 0 ? static_cast<std::size_t>(n) : 0, '\0');
  if (n > 0) std::vsnprintf(s.data(), s.size() + 1, fmt, again);
  va_end(again);
  return s;
}

// Non-RT: what a trip of e.reason reports after the common prefix: the values it was decided on.
std::string guard_trip_detail(const GuardEvent& e) {
  using control::GuardReason;
  switch (e.reason) {
    case GuardReason::residual_growth:
      return format_non_rt("window residual %.4f Nm > limit %.4f Nm, estimate |X| %.4f Nm before zeroing (trip %u)",
                           e.residual_nm, e.limit_nm, e.amplitude_nm, e.trips);
    case GuardReason::estimate_wander:
      return format_non_rt("estimate wandered %.4f Nm rms in one window > limit %.4f Nm (|X| %.4f Nm before "
                           "zeroing, residual %.4f Nm; trip %u)",
                           e.wander_nm, e.limit_nm, e.amplitude_nm, e.residual_nm, e.trips);
    case GuardReason::residual_creep:
      return format_non_rt("mean residual of the last windows %.4f Nm > limit %.4f Nm (crept above its level "
                           "before the AFC acted), estimate |X| %.4f Nm before zeroing (trip %u)",
                           e.residual_nm, e.limit_nm, e.amplitude_nm, e.trips);
    case GuardReason::amplitude_bound:
      return format_non_rt("estimate |X| %.4f Nm held at the bound %.4f Nm for %.3f s, last window residual "
                           "%.4f Nm (trip %u)",
                           e.amplitude_nm, e.limit_nm, e.at_bound_s, e.residual_nm, e.trips);
    default:  // none, non_finite and any reason without a detail of its own
      break;
  }
  return format_non_rt("last window residual %.4g Nm, estimate |X| %.4g Nm (trip %u)", e.residual_nm,
                       e.amplitude_nm, e.trips);
}

}  // namespace

std::string describe_guard_event(const std::string& axis_name, const GuardEvent& e) {
  if (e.rearmed && e.automatic) {
    return format_non_rt("axis %s: AFC harmonic %d re-armed automatically (afc.guard.rearm_after_s; estimate "
                         "zeroed, guard restarted; re-arm %u, %u of them automatic, trips %u)",
                         axis_name.c_str(), e.harmonic, e.rearms, e.auto_rearms, e.trips);
  }
  if (e.rearmed) {
    return format_non_rt("axis %s: AFC harmonic %d re-armed (estimate zeroed, guard restarted; re-arm %u, trips %u)",
                         axis_name.c_str(), e.harmonic, e.rearms, e.trips);
  }
  return format_non_rt("axis %s: AFC harmonic %d frozen by the divergence guard (%s): ", axis_name.c_str(),
                       e.harmonic, control::to_string(e.reason)) +
         guard_trip_detail(e);
}

void TorqueLaw::reset_from_rt() noexcept {
  ctl_.reset();
  est_.reset();
}

void TorqueLaw::command_from_rt(const LawCommand& cmd) noexcept {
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
    case K::reset: reset_from_rt(); break;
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

#include "daemon/law/ident_run.h"

#include <algorithm>
#include <cmath>

namespace hdtorque::daemon {

const char* to_string(IdentState s) {
  switch (s) {
    case IdentState::idle: return "idle";
    case IdentState::running: return "running";
    case IdentState::ramping: return "ramping";
    case IdentState::done: return "done";
    case IdentState::aborted: return "aborted";
  }
  return "?";
}

const char* to_string(IdentStop s) {
  switch (s) {
    case IdentStop::none: return "none";
    case IdentStop::completed: return "completed";
    case IdentStop::abort_requested: return "abort requested";
    case IdentStop::drive_fault: return "drive fault";
    case IdentStop::drive_not_enabled: return "drive left operation enabled";
    case IdentStop::request_changed: return "axis no longer requested to run (heartbeat loss, shutdown or fault handling)";
    case IdentStop::tpdo_stale: return "TPDOs missing (the loop went to zero torque)";
    case IdentStop::tpdo_missed: return "TPDOs missed in a row during the run";
    case IdentStop::output_limit: return "|y| above identification.max_output_nm";
    case IdentStop::saturation: return "saturated share above identification.max_saturation_share";
    case IdentStop::non_finite: return "non-finite sensor torque";
    case IdentStop::invalid_plan: return "invalid run plan";
    case IdentStop::motion_speed: return "motor speed above identification.locked_max_speed_rad_s (is the output locked?)";
    case IdentStop::motion_travel: return "motor angle travelled above identification.locked_max_travel_rad (is the output locked?)";
  }
  return "?";
}

const char* to_string(IdentMode m) { return m == IdentMode::free ? "imc" : "open_loop"; }

void IdentPlan::allocate_record_non_rt() {
  excitation_nm.assign(total_samples, 0.0);
  u_nm.assign(total_samples, 0.0);
  y_nm.assign(total_samples, 0.0);
  saturated.assign(total_samples, 0);
}

void IdentRun::start_from_rt(IdentPlan* plan) noexcept {
  if (plan == nullptr || active_from_rt()) return;
  plan_ = plan;
  i_ = 0;
  sat_after_settle_ = 0;
  missed_run_ = 0;
  abort_ = false;
  last_u_ = 0.0;
  why_ = IdentStop::none;
  stop_value_.store(0.0, std::memory_order_relaxed);
  stop_.store(IdentStop::none, std::memory_order_relaxed);
  samples_.store(0, std::memory_order_relaxed);
  st_ = IdentState::running;
  state_.store(IdentState::running, std::memory_order_release);
  const std::size_t n = plan->total_samples;
  if (plan->table.empty() || n == 0 || plan->excitation_nm.size() < n || plan->u_nm.size() < n ||
      plan->y_nm.size() < n || plan->saturated.size() < n || plan->settle_samples > n) {
    why_ = IdentStop::invalid_plan;
    stop_.store(why_, std::memory_order_release);
    end_from_rt(IdentState::aborted);
  }
}

void IdentRun::abort_from_rt() noexcept {
  if (st_ == IdentState::running) abort_ = true;
}

void IdentRun::stop_from_rt(IdentStop why, double u_now, bool straight_to_zero) noexcept {
  why_ = why;
  stop_.store(why, std::memory_order_release);
  ramp_from_ = u_now;
  ramp_k_ = 0;
  ramp_total_ = plan_->ramp_cycles;
  ramp_leg1_ = straight_to_zero ? ramp_total_ : (ramp_total_ + 1) / 2;
  ramp_to_ = straight_to_zero ? 0.0 : plan_->bias_nm;
  st_ = IdentState::ramping;
  state_.store(IdentState::ramping, std::memory_order_release);
}

void IdentRun::end_from_rt(IdentState final_state) noexcept {
  const std::uint64_t id = plan_ ? plan_->id : 0;
  plan_ = nullptr;
  st_ = final_state;
  state_.store(final_state, std::memory_order_release);
  finished_id_.store(id, std::memory_order_release);
}

double IdentRun::ramp_from_rt() noexcept {
  ++ramp_k_;
  if (ramp_k_ >= ramp_total_) return 0.0;  // the last ramp cycle (or no ramp) sends zero
  const double bias = ramp_to_;
  if (ramp_k_ <= ramp_leg1_)
    return ramp_from_ + (bias - ramp_from_) * static_cast<double>(ramp_k_) / static_cast<double>(ramp_leg1_);
  const double j = static_cast<double>(ramp_k_ - ramp_leg1_);
  const double l2 = static_cast<double>(ramp_total_ - ramp_leg1_);
  return bias * (1.0 - j / l2);
}

IdentRun::Step IdentRun::on_cycle_from_rt(const LawInput& info) noexcept {
  Step s;
  if (!active_from_rt()) return s;
  if (!info.controlling) {
    // The cycle sends zero torque already (or the drive does not apply it): the run ends now.
    IdentStop why = IdentStop::request_changed;
    if (info.drive_fault) why = IdentStop::drive_fault;
    else if (!info.run_requested) why = IdentStop::request_changed;
    else if (!info.drive_enabled) why = IdentStop::drive_not_enabled;
    else if (info.stale) why = IdentStop::tpdo_stale;
    if (st_ == IdentState::ramping && why_ != IdentStop::none) why = why_;  // already stopping
    why_ = why;
    stop_.store(why, std::memory_order_release);
    end_from_rt(IdentState::aborted);
    s.ended = true;
    return s;
  }
  if (!info.run_requested && st_ == IdentState::running) stop_from_rt(IdentStop::request_changed, last_u_);
  return s;
}

double IdentRun::reference_from_rt() const noexcept {
  if (plan_ == nullptr || st_ != IdentState::running) return 0.0;
  return plan_->bias_nm + plan_->table[i_ % plan_->table.size()];
}

IdentRun::Step IdentRun::step_from_rt(double y_nm, bool fresh, double u_free, bool sat_free, double theta_m_rad,
                                      double omega_m_rad_s) noexcept {
  Step s;
  if (!active_from_rt()) return s;
  IdentPlan& p = *plan_;
  if (st_ == IdentState::running) {
    if (fresh) {
      missed_run_ = 0;
    } else {
      ++missed_run_;
      missed_total_.fetch_add(1, std::memory_order_relaxed);
    }
    if (i_ == 0) theta0_ = theta_m_rad;
    const double speed = std::abs(omega_m_rad_s), travel = std::abs(theta_m_rad - theta0_);
    const bool guard = p.mode == IdentMode::locked;
    if (abort_) stop_from_rt(IdentStop::abort_requested, last_u_);
    else if (!std::isfinite(y_nm)) stop_from_rt(IdentStop::non_finite, last_u_);
    else if (std::abs(y_nm) > p.max_output_nm) stop_from_rt(IdentStop::output_limit, last_u_);
    else if (missed_run_ > p.max_missed) stop_from_rt(IdentStop::tpdo_missed, last_u_);
    else if (guard && !(speed <= p.max_speed_rad_s)) {
      stop_value_.store(speed, std::memory_order_relaxed);
      stop_from_rt(IdentStop::motion_speed, last_u_, true);
    } else if (guard && !(travel <= p.max_travel_rad)) {
      stop_value_.store(travel, std::memory_order_relaxed);
      stop_from_rt(IdentStop::motion_travel, last_u_, true);
    }
  }
  if (st_ == IdentState::running) {
    const double e = p.table[i_ % p.table.size()];
    double u = 0.0;
    bool sat = false;
    if (p.mode == IdentMode::locked) {
      const double v = p.bias_nm + e;
      u = std::clamp(v, -p.limit_nm, p.limit_nm);
      sat = std::abs(v) > p.limit_nm;
    } else {
      u = std::isfinite(u_free) ? std::clamp(u_free, -p.limit_nm, p.limit_nm) : 0.0;
      sat = sat_free || std::abs(u_free) >= p.limit_nm;
    }
    // The plan's arrays are written only here, one index per cycle, by this thread.
    p.excitation_nm[i_] = e;
    p.u_nm[i_] = u;
    p.y_nm[i_] = y_nm;
    p.saturated[i_] = sat ? 1 : 0;
    if (sat && i_ >= p.settle_samples) ++sat_after_settle_;
    ++i_;
    samples_.store(i_, std::memory_order_release);
    last_u_ = u;
    s.u_nm = u;
    const double allowed = p.max_saturation_share * static_cast<double>(p.total_samples - p.settle_samples);
    if (static_cast<double>(sat_after_settle_) > allowed) stop_from_rt(IdentStop::saturation, u);
    else if (i_ >= p.total_samples) stop_from_rt(IdentStop::completed, u);
    return s;
  }
  // Ramping.
  s.u_nm = ramp_from_rt();
  last_u_ = s.u_nm;
  if (ramp_k_ >= ramp_total_) {
    end_from_rt(why_ == IdentStop::completed ? IdentState::done : IdentState::aborted);
    s.ended = true;
  }
  return s;
}

}  // namespace hdtorque::daemon

#include "daemon/control/controller.h"

#include <algorithm>
#include <cmath>
#include <utility>

namespace hdtorque::control {

TorqueController::TorqueController(ControllerDesign d) : cfg_(std::move(d.config)) {
  model_ = SosFilter(d.model);
  qim_pinv_ = SosFilter(d.qim_pinv);
  qdo_pinv_ = SosFilter(d.qdo_pinv);
  qdo_ = SosFilter(d.qdo);
  delay_ = DelayLine(cfg_.model_delay_cycles);
  afc_ = Afc(cfg_.afc, cfg_.period_s, cfg_.loop_delay_cycles, std::move(d.afc_tables));
  settle_cycles_ = d.settle_cycles;
  reference_delay_cycles_ = d.reference_delay_cycles;
}

void TorqueController::reset() noexcept {
  model_.reset();
  qim_pinv_.reset();
  qdo_pinv_.reset();
  qdo_.reset();
  delay_.reset();
  afc_.reset();
  st_ = State{};
  d_last_ = r_last_ = u_ff_last_ = 0.0;
  settle_left_ = 0;
  switched_on_ = false;
  theta_first_ = std::numeric_limits<double>::quiet_NaN();
}

void TorqueController::hold_from_rt(double applied_nm) noexcept {
  ++st_.held_steps;
  settle_left_ = settle_cycles_;
  const double applied = std::isfinite(applied_nm) ? applied_nm : 0.0;
  const double vd = delay_.peek();
  const double ym = model_.step(vd);
  const double y_hat = ym + d_last_;
  (void)qim_pinv_.step(r_last_ - d_last_);
  (void)qdo_pinv_.step(y_hat);
  (void)qdo_.step(vd);
  delay_.push(applied + u_ff_last_);
}

ControllerOutput TorqueController::step(const ControllerInput& in) noexcept {
  ++st_.steps;
  if (!std::isfinite(in.y_nm) || !std::isfinite(in.theta_m_rad) || !std::isfinite(in.omega_m_rad_s) ||
      !std::isfinite(in.r_nm) || !std::isfinite(in.feedforward_nm) || std::isinf(in.r_preview_nm)) {
    ++st_.invalid_inputs;
    hold_from_rt(0.0);  // the caller sends zero: the blocks advance with it
    ControllerOutput out{};
    out.valid = false;
    st_.last = out;
    return out;
  }
  ControllerOutput out{};
  const double vd = delay_.peek();                  // applied feedback part, D cycles ago
  out.y_model_nm = model_.step(vd);                 // internal model
  const double r_imc = std::isnan(in.r_preview_nm) ? in.r_nm : in.r_preview_nm;  // two-degree-of-freedom path
  out.u_fb_nm = qim_pinv_.step(r_imc - (in.y_nm - out.y_model_nm));
  // ξ's first step after a reset: Q_do P⁻¹ starts in the steady state of the measured output
  // (before it nothing was applied, so all of y is disturbance), not from rest, whose step
  // response would be a large transient of ξ.
  if (st_.steps == 1) qdo_pinv_.reset(in.y_nm);
  out.xi_nm = qdo_pinv_.step(in.y_nm) - qdo_.step(vd);
  const bool hold_afc = in.hold_adaptation || settle_left_ > 0;
  if (settle_left_ > 0) --settle_left_;
  if (hold_afc) afc_.restart_projection_from_rt();  // ξ of these cycles is not the ripple
  if (cfg_.afc.switch_on_revolution > 0.0 && !switched_on_ && !in.hold_adaptation) {
    // The AFC switched on at a fixed motor revolution since the first step (once, if off then).
    if (std::isnan(theta_first_)) theta_first_ = in.theta_m_rad;
    if (std::abs(in.theta_m_rad - theta_first_) >= 2.0 * M_PI * cfg_.afc.switch_on_revolution) {
      switched_on_ = true;
      if (afc_.mode() == AfcMode::off) afc_.set_mode(cfg_.afc.switch_on_mode);
    }
  }
  out.u_ff_nm = hold_afc ? afc_.output_from_rt(in.theta_m_rad, in.omega_m_rad_s)
                                   : afc_.step(out.xi_nm, in.y_nm - in.r_nm, in.theta_m_rad, in.omega_m_rad_s);
  const double u = out.u_fb_nm - out.u_ff_nm + in.feedforward_nm;
  const double lim = std::min(cfg_.torque_limit_nm, std::max(0.0, in.limit_nm));  // NaN -> 0
  out.u_nm = std::clamp(u, -lim, lim);
  out.saturated = out.u_nm != u;
  if (!std::isfinite(u)) {  // never expected; if it happens, torque goes to zero and we start over
    reset();
    ++st_.invalid_inputs;
    ControllerOutput zero{};
    zero.valid = false;
    st_.last = zero;
    return zero;
  }
  if (out.saturated) ++st_.saturated_steps;
  delay_.push(out.u_nm + out.u_ff_nm);              // what of u_fb was actually applied
  d_last_ = in.y_nm - out.y_model_nm;
  r_last_ = r_imc;
  u_ff_last_ = out.u_ff_nm;
  st_.last = out;
  return out;
}

}  // namespace hdtorque::control

// TorqueController: IMC feedback + disturbance observer + AFC, one step per sample period T
// (1 ms on the CAN bus; 0.1024 ms in the paper). Construct non-RT; step() is RT-safe.
//
// Per cycle k (y_k sampled at SYNC k; the command u_k is latched at SYNC k+1, so with the
// bus delay L = 1 it first shows in y_{k+2}):
//     v_d   = z^-D v                      internal-model / DOB input: applied feedback part, delayed
//     ym    = P(z) v_d                    internal model (bilinear P, eq. 1)
//     u_fb  = [Q_im P^-1](z) (r − (y − ym))                                    (IMC, eq. 3–4)
//     ξ     = [Q_do P^-1](z) y − Q_do(z) v_d                                   (DOB, eq. 10)
//     u_ff  = AFC(ε = ξ or y − r, θm, ωm)                                      (eq. 6–8, 11–13)
//     u     = sat(u_fb − u_ff, ±torque_limit)
//     v     = u + u_ff                    the part of u_fb actually applied (= u_fb unless saturated)
// The internal model is driven by the IMC's own (applied) output, never by u: the AFC's
// cancellation must not reappear as a model error that the IMC then fights.
// D (model_delay_cycles, may be fractional) matches the bilinear model to the sampled
// ZOH + bus path: ZOH adds ≈ ½ cycle over the bilinear model, the bus L cycles, so D = L + ½
// (1.5 on CAN; measured in tests/control: the nominal step response then equals Q_im
// delayed by D cycles).
//
// Run-time bound (ControllerInput::limit_nm, the stop ramp): u = sat(u_fb − u_ff, ±min(limit_nm,
// torque_limit_nm)); the internal model and the DOB see v of the bounded command, so a shrinking bound
// is applied torque the IMC knows about, not a disturbance it fights (no wind-up of u_fb). With
// ControllerInput::hold_adaptation the AFC keeps its estimates (u_ff from them, no adaptation, no
// guard windows).
//
// A cycle without a usable sample (hold_from_rt(applied)): the drive keeps applying the command it
// has, and every block advances one cycle so that the delay line and the filters stay aligned with
// the plant:
//     v     = applied + u_ff(last step)    pushed into the delay line
//     ym    = P(z) v_d                     as in step()
//     ŷ     = ym + (y − ym)(last step)     the last disturbance estimate held
//     u_fb  = [Q_im P^-1](z) (r_last − (ŷ − ym)),   ξ = [Q_do P^-1](z) ŷ − Q_do(z) v_d   (not applied)
// AFC estimates are not adapted, neither in the held cycles nor in the first S = ceil(2 / (f_do T))
// steps after them (two periods of the DOB cut-off f_do): the measured y then replaces ŷ, a step into
// [Q_do P^-1](z) whose transient in ξ is no ripple. State::held_steps counts the held cycles.
//
// afc.switch_on_revolution > 0: once the motor has turned that many revolutions since the first
// step (after construction or reset()), a step without hold_adaptation switches the AFC to
// afc.switch_on_mode if it is off then (once; the switch-on is then the AFC's, afc.h).
//
// Bad input (non-finite y, θm, ωm or r): u = 0, the blocks advance as for hold_from_rt(0) (zero is
// what the drive applies), State::invalid_inputs counts.
#pragma once

#include <cstddef>
#include <cstdint>
#include <limits>

#include "common/rt_annotations.h"
#include "daemon/control/afc.h"
#include "daemon/control/controller_config.h"
#include "daemon/control/controller_design.h"
#include "daemon/control/filters.h"

namespace hdtorque::control {

struct ControllerInput {
  double y_nm = 0.0;            // sensor torque
  double theta_m_rad = 0.0;     // unwrapped motor angle
  double omega_m_rad_s = 0.0;   // filtered motor speed
  double r_nm = 0.0;            // reference
  // External torque feedforward (a client's, reference.type external): added to u before the
  // saturation and, unlike the AFC part, seen by the internal model (it is part of the applied
  // feedback path, so the feedback does not fight it). Non-finite: the input is rejected.
  double feedforward_nm = 0.0;
  // Run-time torque bound (the stop ramp): |u| <= min(limit_nm, torque_limit_nm); NaN or < 0 -> 0.
  double limit_nm = std::numeric_limits<double>::infinity();
  bool hold_adaptation = false; // AFC estimates kept, not adapted (u_ff still applied)
  // Two-degree-of-freedom reference path: the reference n cycles ahead, r(k + n), which the IMC
  // follows instead of r_nm (u_fb = [Q_im P^-1](z) (r(k + n) − (y − ym))); the feedback from
  // y − ym is unchanged. With n = reference_delay_cycles() the nominal y follows r without the
  // loop's delay. NaN: no preview (the IMC gets r_nm); ±infinity: the input is rejected.
  double r_preview_nm = std::numeric_limits<double>::quiet_NaN();
};

struct ControllerOutput {
  double u_nm = 0.0;      // command to send (saturated)
  double u_fb_nm = 0.0;   // IMC output
  double u_ff_nm = 0.0;   // AFC output (u = u_fb − u_ff before saturation)
  double xi_nm = 0.0;     // DOB output
  double y_model_nm = 0.0;
  bool saturated = false;
  bool valid = true;      // false: input was rejected, u = 0
};

class TorqueController {
 public:
  struct State {
    ControllerOutput last{};
    std::uint64_t steps = 0;
    std::uint64_t saturated_steps = 0;
    std::uint64_t invalid_inputs = 0;
    std::uint64_t held_steps = 0;   // hold_from_rt() cycles (also those of invalid inputs)
  };

  // Non-RT (copies the tables): takes the discretised blocks of a design as they are; designs
  // nothing. The design is design_torque_controller(cfg) (daemon/design/design_torque_controller.h),
  // which throws DesignError on an invalid configuration.
  explicit TorqueController(ControllerDesign d);

  // RT-safe, allocation-free.
  ControllerOutput step(const ControllerInput& in) noexcept HDT_NONBLOCKING;
  // RT-safe, allocation-free: one cycle without a usable sample while the drive applies
  // `applied_nm` (the held command, after any bound the caller applied; non-finite -> 0).
  void hold_from_rt(double applied_nm) noexcept HDT_NONBLOCKING;
  // Zero state (filters, delay line, AFC estimates); the mode and gains are kept.
  void reset() noexcept HDT_NONBLOCKING;

  void set_afc_mode(AfcMode m) noexcept { afc_.set_mode(m); }
  AfcMode afc_mode() const noexcept { return afc_.mode(); }
  void set_gain(std::size_t harmonic_index, double g) noexcept { afc_.set_gain(harmonic_index, g); }
  void reset_afc() noexcept { afc_.reset(); }

  const State& state() const noexcept { return st_; }
  const Afc& afc() const noexcept { return afc_; }
  std::size_t harmonic_count() const noexcept { return afc_.harmonic_count(); }
  const AfcHarmonicState& harmonic(std::size_t i) const noexcept { return afc_.harmonic(i); }
  std::uint32_t guard_events() const noexcept { return afc_.guard_events(); }
  const ControllerConfig& config() const noexcept { return cfg_; }
  // The delay of the nominal reference response y/r in cycles: the group delay of Q_im at DC
  // (Σ Re(1/z_i) − Σ Re(1/p_i) over its zeros and poles, e.g. order/wc for the standard design)
  // over T, plus the bus delay L (the nominal step response is Q_im delayed by L cycles, measured
  // in tests/control: Imc.nominal_step_response_equals_qim_delayed_by_the_bus_cycle). The preview
  // `auto` (reference.h) uses it: 21 cycles for wc = 200 rad/s, order 4, T = 1 ms, L = 1.
  double reference_delay_cycles() const noexcept { return reference_delay_cycles_; }

  // Discretised blocks, for tests and documentation.
  const SosCascade& model() const noexcept { return model_.coefficients(); }
  const SosCascade& imc_controller() const noexcept { return qim_pinv_.coefficients(); }
  const SosCascade& dob_inverse() const noexcept { return qdo_pinv_.coefficients(); }
  const SosCascade& dob_filter() const noexcept { return qdo_.coefficients(); }

 private:
  ControllerConfig cfg_;
  SosFilter model_, qim_pinv_, qdo_pinv_, qdo_;
  DelayLine delay_;
  Afc afc_;
  State st_{};
  double d_last_ = 0.0;     // y − ym of the last step with a valid sample
  double r_last_ = 0.0;     // its IMC reference (r(k + n) with a preview)
  double u_ff_last_ = 0.0;  // its feedforward (part of the command the drive holds)
  std::uint32_t settle_cycles_ = 0;  // S: steps without adaptation after a hold
  std::uint32_t settle_left_ = 0;
  double theta_first_ = std::numeric_limits<double>::quiet_NaN();  // θm of the first step (afc.switch_on_revolution)
  bool switched_on_ = false;
  double reference_delay_cycles_ = 0.0;
};

}  // namespace hdtorque::control

// Adaptive feedforward cancellation of torque ripple at harmonics of the motor angle.
//
// Per harmonic h (an integer multiple of the motor angle θm) the AFC keeps a phasor estimate
// X_h = a_h - j b_h of the ripple referred to the plant input and produces
//     u_ff[k] = Σ_h  a_h cos(h θff[k]) + b_h sin(h θff[k])                      (eq. 8 / 13)
// from the adaptation (once per sample period T, only while |ωm| >= min_speed)
//     X_h[k+1] = X_h[k] + g_h T ε[k] e^{-j h θm[k]} · R_h(h ωm)                 (eq. 6–7 / 11–12)
// where ε = y − r (conventional AFC) or ε = ξ, the DOB output (DOB-AFC).
//  - Notch quality (min_notch_q = Q > 0): g_h is used as min(g_h, h |ωm| / Q). In the loop from ε
//    to ε the adaptation is a notch at h ωm of width g_h; above h |ωm| / Q it is no longer
//    narrow, and at low speed it reaches down to the DOB's slowly varying part (friction, load),
//    which on a geared actuator with motor friction makes it wander. The cap keeps the
//    adaptation's time constant at 1/(2π h / Q) of a revolution or less at every speed.
//
//  - Angle prediction (predict_angle): θff = θm + ωm (L + ½) T, the angle at the middle of the
//    zero-order-hold interval in which the command acts (L = bus delay in cycles).
//  - Phase advance (phase_advance): R_h = conj(G(jω)) / |G(jω)| with G the known loop from u_ff
//    to ε at ω = h ωm: Q_do(e^{jωT}) for the DOB-AFC (plant-independent), the nominal
//    (1 − Q_im z^-D) P(e^{jωT}) for the conventional one, times the residual delay
//    e^{-jω(L + ½)T} when the angle is not predicted. Tabulated by the design over
//    [0, Nyquist]; interpolated on the RT path.
//  - Safety: |X_h| is clipped to max_amplitude_nm. The divergence guard (afc_guard.h: AfcGuard)
//    watches each harmonic per sample and per window of the motor angle; a tripped harmonic is
//    frozen with X_h = 0 and counted (AfcHarmonicState::guard_events, with the values that tripped
//    it); it stays frozen until reset_afc() / Afc::reset(), which counts the re-arm
//    (AfcHarmonicState::rearms), or, with guard.rearm_after_s > 0, until that time has passed (at
//    most max_auto_rearms times between two resets; counted in rearms and auto_rearms_total).
//    Switching the AFC off and on neither re-arms nor restarts the guard's evidence; off zeroes
//    the estimates.
//  - Adaptive phase (experimental, afc_adaptive_phase.h): a measured correction of R_h.
//  - Switch-on from the DOB's estimate (seed_from_dob, DOB-AFC only): every cycle, also while
//    off, the step accumulates the sums of the least-squares fit of ξ onto 1, cos hθ, sin hθ over
//    one motor revolution, weighted by a raised cosine of the angle into the revolution (ξ's
//    broadband noise does not leak in through the window's edges; O(1) per cycle, nothing
//    allocated); at the end of a revolution the fit
//    Ξ_h (ξ ≈ c0 + Re(Ξ_h e^{jhθ})) and the revolution's mean speed are kept. When the AFC goes on
//    (off -> dob, or a harmonic's gain from 0 to > 0) each harmonic starts from the fixed point of
//    its loop, X_h = Ξ_h / G(j h ωm) with G the nominal loop from u_ff to ξ (Q_do, the delay
//    compensated by the angle prediction), instead of 0. No-rise rule: the seed is applied with the
//    adaptation held (the integrator acting on the residual a ramp still leaves would overshoot)
//    along an envelope that does not make the lightly damped mode the standard IMC leaves in the
//    disturbance response ring (Tables::mode_w_rad_s, ωd, decay σ). For a sinusoid at w = h ωm
//    whose phasor changes, that mode is a pole of the phasor's response at
//        p = −σ + j (sgn(w) ωd − w)
//    (the sideband of the mode nearest to w), so the envelope is one raised-cosine step S(t),
//    0 → 1 over L, with its derivative added:
//        X_h(t) = X_seed (S(t) + c S'(t)),   c = −1/p                                   (shaping)
//    In the Laplace domain S(s)(1 − s/p): the factor cancels the pole, the mode's part of the
//    output follows S without ringing, and the final value is X_seed. L = max(4π / (|w| + ωd),
//    π / |p|), at most max_shaping_s: the step's spectrum is zero at the mode's other sideband, and
//    |c S'| <= 1/2 (a harmonic close to the mode, |p| small, gets a slower step, not a large
//    quadrature part). |X_h| is clipped to max_amplitude_nm along it. Without such a mode, one
//    raised cosine of switch_on_ramp_s (c = 0). Then the
//    adaptation continues from the seed. Without a fit of the last revolution (speed outside the
//    adaptation range, a hold, the first revolution) the harmonic starts from 0 as before.
//    conventional mode keeps the paper's switch-on from 0.
// The library never logs: the daemon reads the counters and the last GuardReason.
#pragma once

#include <array>
#include <complex>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "common/rt_annotations.h"
#include "daemon/control/afc_adaptive_phase.h"
#include "daemon/control/afc_guard.h"
#include "daemon/control/afc_map.h"
namespace hdtorque::control {

enum class AfcMode : std::uint8_t { off = 0, conventional = 1, dob = 2 };
const char* to_string(AfcMode m) noexcept;

struct AfcHarmonicConfig {
  int order = 2;                    // h: multiple of the motor angle
  double gain_dob = 100.0;          // g_h used in AfcMode::dob (1/s)
  double gain_conventional = 3.5;   // g_h used in AfcMode::conventional (1/s)
};

// Range and bound of the AFC loop stability check (afc_stability.h: check_afc_stability).
// YAML controller.afc.check: {speed_min_rps, speed_max_rps, speeds, min_phase_margin_deg}.
// The AFC adapts only at speeds the check covers: it holds above speed_max_rps, and the check
// adds speeds below speed_min_rps down to min_speed_rad_s (where the adaptation starts).
struct AfcCheckConfig {
  double speed_min_rps = 0.5;        // motor speeds checked: log-spaced over [min, max]
  double speed_max_rps = 40.0;
  int speeds = 60;
  double min_phase_margin_deg = 15.0;  // calibrated against hdtorque-sim (docs/control.md)
  double max_sensitivity_db = 14.0;    // peak of |1/(1 + L)| (|1 + L| >= 0.2); calibrated likewise
};

struct AfcConfig {
  AfcMode mode = AfcMode::dob;
  std::vector<AfcHarmonicConfig> harmonics{{2, 100.0, 3.5}, {4, 100.0, 3.5}};
  bool phase_advance = true;
  bool predict_angle = true;
  // Experimental (off by default): corrects the phase advance per harmonic from the measured
  // response of the residual to changes of the estimate (for a plant far from the model):
  // c = Σ ρ^i (−ΔR conj(ΔX) R_nom) / Σ ρ^i |ΔX|², per angle window, leaking towards 1.
  bool adaptive_phase = false;
  double adaptive_phase_forgetting = 0.8;   // ρ per window
  double adaptive_phase_prior_nm = 0.05;    // weight of the nominal phase, as an equivalent |ΔX|
  double max_amplitude_nm = 10.0;   // per harmonic
  double min_speed_rad_s = 1.0;     // adaptation holds below this |ωm| (and above check.speed_max_rps)
  double min_notch_q = 0.0;         // > 0: g_h is at most h |ωm| / min_notch_q (above); 0: off
  bool seed_from_dob = true;        // DOB-AFC switch-on from the DOB's estimate (above)
  double switch_on_ramp_s = 0.04;   // the seed's envelope (raised cosine) where no mode is shaped around, s
  double max_shaping_s = 0.15;      // longest envelope where a mode is shaped around (L above), s
  double switch_on_gain_ramp_s = 0.2;  // after the envelope, the adaptation gain rises from 0 over this, s
  // > 0: the controller switches its AFC on by itself (to switch_on_mode) when the motor has turned
  // this many revolutions since its first step, if it is off then (once; TorqueController).
  double switch_on_revolution = 0.0;
  AfcMode switch_on_mode = AfcMode::dob;
  AfcGuardConfig guard{};
  AfcCheckConfig check{};           // used by the loader and the daemon, not by Afc itself
  // Warm start (afc_map.h): the bins (YAML controller.afc.map) and the table the AFC records into
  // and starts from; the table is the law's (not from YAML, nullptr: none), and outlives the Afc.
  AfcMapConfig map{};
  AfcMap* map_table = nullptr;
};

struct AfcHarmonicState {
  int order = 0;
  double gain = 0.0;       // gain of the active mode
  double a_nm = 0.0;       // cos amplitude
  double b_nm = 0.0;       // sin amplitude
  bool frozen = false;
  bool frozen_by_guard = false;     // frozen by a trip (set_frozen() freezes are never re-armed automatically)
  std::uint32_t auto_rearms = 0;    // automatic re-arms since construction or the last reset()
  GuardReason last_reason = GuardReason::none;
  std::uint32_t guard_events = 0;   // trips since construction (never reset)
  std::uint32_t rearms = 0;         // frozen harmonics unfrozen (reset() or automatically) since construction
  std::uint32_t auto_rearms_total = 0;  // of which automatic (never reset)
  // The last trip, for the daemon's log: the window residual and the level it was compared with
  // (growth_ratio · max(min residual, floor) for residual_growth, max(|mean X|, floor) for
  // estimate_wander, the bound for amplitude_bound), |X_h| just before it was zeroed, the time it
  // had spent at the bound and the wander of the estimate in the last window.
  double trip_residual_nm = 0.0;
  double trip_limit_nm = 0.0;
  double trip_amplitude_nm = 0.0;
  double trip_at_bound_s = 0.0;
  double trip_wander_nm = 0.0;
  AfcGuard::State guard{};          // the divergence guard's windows and counts (residual_nm, ...)
  AfcAdaptivePhase::State phase{};  // the adaptive phase's sums and correction
  // Switch-on from the DOB's estimate: the fit of ξ over the last complete revolution (seed_valid),
  // the seed X_h applied at the last switch-on and the cycles of its ramp still to go.
  bool seed_valid = false;
  double seed_xi_re = 0.0, seed_xi_im = 0.0;   // Ξ_h of the last revolution
  double seed_omega_rad_s = 0.0;               // its mean motor speed
  double seed_a_nm = 0.0, seed_b_nm = 0.0;     // the seed applied at the last switch-on
  std::uint32_t seeds = 0;                     // switch-ons that started from a seed
  std::uint32_t ramp_left = 0;                 // cycles of the shaped envelope still to go
  std::uint32_t ramp_n = 0;                    // its length L in cycles
  double ramp_c_re = 0.0, ramp_c_im = 0.0;     // c = −1/p of the mode it shapes around (0: none)
  std::uint32_t gain_ramp_left = 0;            // adapting cycles of the gain ramp still to go
  double amplitude_nm() const noexcept;
};

class Afc {
 public:
  static constexpr std::size_t kMaxHarmonics = 8;  // per axis; the loader refuses more (control_yaml.cpp)
  static_assert(kMaxHarmonics <= AfcGuard::kMaxDemods, "the guard's noise floor takes every harmonic");
  static constexpr std::size_t kPhaseTable = 512;

  // loop_phase_dob / loop_phase_conventional: unit phasors conj(G)/|G| tabulated on
  // [0, nyquist] (kPhaseTable points), built by design_torque_controller (daemon/design, non-RT).
  struct Tables {
    std::vector<std::complex<double>> dob;
    std::vector<std::complex<double>> conventional;
    std::vector<std::complex<double>> dob_response;  // G of the DOB-AFC itself (not normalised), for the seed
    double mode_w_rad_s = 0.0;      // damped frequency of the mode the switch-on shapes around (0: none)
    double mode_decay_per_s = 0.0;  // its decay rate ζ ωn
    double w_max_rad_s = 0.0;
  };

  Afc() = default;
  Afc(const AfcConfig& cfg, double period_s, double loop_delay_cycles, Tables tables);

  // RT-safe. eps_dob = ξ, eps_conv = y − r. Adapts (when allowed) and returns u_ff for this
  // command (to be subtracted from u_fb).
  double step(double eps_dob, double eps_conv, double theta_m_rad, double omega_m_rad_s) noexcept HDT_NONBLOCKING;
  // RT-safe: u_ff from the current estimates, nothing adapted and no guard window advanced (the
  // estimates held, e.g. during the stop ramp).
  double output_from_rt(double theta_m_rad, double omega_m_rad_s) const noexcept HDT_NONBLOCKING;

  // Keeps the estimates across conventional <-> dob; off zeroes them (u_ff = 0, and the next on
  // starts from zero). The guard's evidence, trips and frozen harmonics survive every switch (afc_guard.h);
  // setting the mode already active changes nothing.
  void set_mode(AfcMode m) noexcept;
  AfcMode mode() const noexcept { return mode_; }
  // Sets g of harmonic index i for the active mode (no-op for a bad index, a non-finite g < 0, or while off).
  void set_gain(std::size_t i, double g) noexcept;
  // Zeroes the estimates, re-arms the guard, unfreezes every harmonic (also a latched one) and
  // restores the automatic re-arm budget (guard.max_auto_rearms).
  void reset() noexcept;
  void set_frozen(std::size_t i, bool frozen) noexcept;
  // RT-safe: restarts the revolution fit and forgets the last one (ξ is not to be trusted: a held
  // sample, the settling after it, the stop ramp).
  void restart_projection_from_rt() noexcept HDT_NONBLOCKING;

  // RT-safe: harmonic i continues from X_h = a − j b (clipped to max_amplitude_nm; any switch-on
  // envelope ends; ramp_gain: the adaptation gain rises over switch_on_gain_ramp_s as after a seed,
  // else any gain ramp ends): the warm start (afc_map.h). No-op for a bad index or non-finite values.
  void set_estimate_from_rt(std::size_t i, double a_nm, double b_nm, bool ramp_gain = false) noexcept HDT_NONBLOCKING;
  // G of the DOB-AFC loop from u_ff to ξ at loop frequency w (0 outside the table), for the map's check.
  std::complex<double> dob_loop_response_from_rt(double w_rad_s) const noexcept HDT_NONBLOCKING {
    return dob_response(w_rad_s);
  }

  std::size_t harmonic_count() const noexcept { return n_; }
  const AfcHarmonicState& harmonic(std::size_t i) const noexcept { return h_[i]; }
  std::uint32_t guard_events() const noexcept;
  const AfcConfig& config() const noexcept { return cfg_; }
  // Phase advance applied at loop frequency w (for tests and logs), radians.
  double phase_advance_rad(double w_rad_s) const noexcept;

 private:
  std::complex<double> rotation(double w_rad_s) const noexcept;
  void trip(AfcHarmonicState& h, GuardReason r, double limit_nm) noexcept;  // zero, freeze, count
  void rearm(AfcHarmonicState& h) noexcept;  // zero the estimate, restart the guard, unfreeze
  void project_from_rt(double xi, double theta, double omega, std::complex<double> e1) noexcept HDT_NONBLOCKING;
  void seed_from_rt(std::size_t i) noexcept HDT_NONBLOCKING;  // switch-on of harmonic i
  std::complex<double> dob_response(double w_rad_s) const noexcept;
  // The steps of step() (afc.cpp): what every harmonic of one sample shares, then per harmonic.
  struct HarmonicSample {
    bool adapt = false;         // |ωm| within the adapted range
    double eps = 0.0;           // ε of the active mode
    double theta = 0.0;         // θm
    double omega = 0.0;         // ωm
    double w_nyq = 0.0;         // π / T
    const std::complex<double>* demods = nullptr;  // ε e^{-jhθ} of every harmonic
  };
  void update_harmonic_from_rt(std::size_t i, const HarmonicSample& in) noexcept HDT_NONBLOCKING;
  void ramp_seed_from_rt(AfcHarmonicState& h) noexcept HDT_NONBLOCKING;
  void adapt_estimate_from_rt(AfcHarmonicState& h, double w, std::complex<double> demod,
                              AfcGuard::Sample& s) noexcept HDT_NONBLOCKING;

  // The revolution fit's sums (per harmonic: Σwξ, Σwξc, Σwξs, Σwc, Σws, Σwcc, Σwss, Σwcs with
  // c, s = cos, sin hθ and w the raised-cosine weight of afc.cpp) and the window's start angle,
  // cycle count, Σw and Σwωm.
  struct Sums {
    double x = 0, xc = 0, xs = 0, c = 0, s = 0, cc = 0, ss = 0, cs = 0;
  };
  std::array<Sums, kMaxHarmonics> sums_{};
  double win_theta0_ = 0.0;
  std::complex<double> win_e0_{1.0, 0.0};  // e^{-jθ} at the window's start (the weight's phase)
  double win_omega_sum_ = 0.0;            // Σ w ωm
  double win_w_sum_ = 0.0;                // Σ w
  std::uint32_t win_n_ = 0;
  bool win_open_ = false;
  std::uint32_t ramp_cycles_ = 0;
  std::uint32_t gain_ramp_cycles_ = 0;

  AfcConfig cfg_{};
  double T_ = 1e-3;
  double lead_cycles_ = 1.5;
  Tables tables_{};
  AfcGuard guard_{};
  AfcMode mode_ = AfcMode::off;
  double w_check_max_ = 0.0;  // rad/s: 2π check.speed_max_rps, the fastest speed adapted at
  std::size_t n_ = 0;
  std::array<AfcHarmonicConfig, kMaxHarmonics> hc_{};
  std::array<AfcHarmonicState, kMaxHarmonics> h_{};
};

}  // namespace hdtorque::control

// Stability of the AFC loop at constant motor speed (non-RT; design side).
//
// The adaptation (afc.h) for harmonic h at motor speed ωm, loop frequency w0 = h ωm, is
//     X[k+1] = X[k] + g T ε[k] e^{-j h θ[k]} R(w0)
//     u_ff[k] = Re(X[k+1] e^{j h θff[k]}),   θff = θ + ωm p T
// (Afc::step adapts first and then outputs, hence X[k+1]; p = L + ½ with angle prediction, 0
// without). At constant speed θ[k] = ωm T k + θ0; the modulation by e^{-jhθ}, the integrator and
// the demodulation by e^{jhθff} form the LTI resonator (θ0 cancels)
//     C_h(z) = (g T / 2) [ c  · z e^{-j w0 T} / (z e^{-j w0 T} − 1)
//                        + c* · z e^{+j w0 T} / (z e^{+j w0 T} − 1) ],   c = R(w0) e^{j w0 p T}.
//
// The loop seen by u_ff (controller.h, r = 0, no saturation, d = 0). Blocks of the controller:
// P_m(z) the bilinear model, C_q = [Q_im P^-1](z), Q_d = C_q P_m = bilinear Q_im, Q_do(z),
// C_do = [Q_do P^-1](z), Δ(z) = (1 − f) z^-n + f z^-(n+1) the delay line (D = n + f). The true
// sampled path from the command u[k] to y[k] is H(z) = z^-L P_zoh(z): the command is latched one
// bus cycle later (L = loop_delay_cycles) and held (ZOH) over a period; P_zoh is the exact ZOH
// discretisation of the true plant (from its poles p_i and residues r_i:
// P_zoh(z) = Σ r_i (e^{p_i T} − 1) / (p_i (z − e^{p_i T})), plus D z^-1 for a biproper plant).
// With u = u_fb − u_ff, v = u_fb:
//     u_fb = C_q (−y + P_m Δ u_fb)        ⇒ u_fb = −K y,  K = C_q / (1 − Q_d Δ)
//     y    = H (u_fb − u_ff)              ⇒ y = −H u_ff / (1 + H K)
//     ξ    = C_do y − Q_do Δ u_fb = (C_do + Q_do Δ K) y
// Writing F = 1 − Q_d Δ + C_q H (so 1 + H K = F / (1 − Q_d Δ)), ε = −G u_ff with
//     DOB-AFC (ε = ξ):          G = H [C_do (1 − Q_d Δ) + Q_do Δ C_q] / F
//     conventional (ε = y − r): G = H (1 − Q_d Δ) / F.
// On the nominal plant (H ≈ P_m Δ: F ≈ 1) G_dob ≈ Q_do Δ and G_conv ≈ (1 − Q_d Δ) P_m Δ, the
// loops the phase-advance tables compensate. Since u_ff = Σ_h C_h ε, the characteristic equation is
//     1 + L(z) = 0,   L = G Σ_h C_h,
// over the harmonics that adapt at that speed (gain > 0, |ωm| >= min_speed, h ωm < Nyquist).
// Verified against TorqueController driven by a ZOH plant (tests/control/afc_stability_test.cpp).
//
// What is checked, per speed (log-spaced over check.speed_min_rps .. speed_max_rps):
//  - Closed-loop stability, by the argument principle: the winding number of
//    F + N_G Σ_h C_h (= F (1 + L), N_G the numerator of G) around 0 on the circle |z| = 1 + 1e-8.
//    All its poles are inside (stable blocks, the resonators' poles on the unit circle), so the
//    number of closed-loop poles on or outside the unit circle is minus that winding number. This
//    includes the IMC loop itself on a mismatched plant (zeros of F).
//  - Phase margin: at every crossover |L(e^{jωT})| = 1, ω in [0, Nyquist], PM = 180° − |arg L|;
//    crossovers are attributed to the nearest resonator pole w0 (bands split half-way between the
//    poles; ω = 0 belongs to the lowest). The row's margin is the smallest in its band; for an
//    unstable loop the worst row of that speed reports it negated (the locus has passed −1).
//  - Sensitivity peak: max over the band of |1/(1 + L)| in dB (grid minimum of |1 + L|, refined by
//    golden-section search). It bounds the distance of L from −1 at every frequency, which the
//    phase margin does not: the conventional AFC's G carries the plant's lightly damped mode and its
//    limit is a near-touch of −1 there, with a large phase margin at the crossover.
//  - Gain margin (reported only): −20 log10 |L| at the phase crossovers (L real and negative,
//    refined by bisection on Im L; also at ω = 0 and Nyquist) with |L| < 1; +inf when none.
// A row is ok when the loop is stable, PM >= check.min_phase_margin_deg (15°) and the sensitivity
// peak <= check.max_sensitivity_db (14 dB). The bounds are calibrated in docs/control.md against
// hdtorque-sim on the nominal plant (DOB-AFC 100 accepted, 175/200 refused; conventional 3.5
// accepted, 6.5 refused; DOB-AFC without phase advance refused from 16.4 rps).
// Not modelled: saturation, the amplitude bound, the guard, the adaptive phase, speed changes.
#pragma once

#include <complex>
#include <cstddef>
#include <string>
#include <vector>

#include "daemon/control/controller.h"
#include "daemon/design/design_torque_controller.h"

namespace hdtorque::control {

struct AfcMarginRow {
  int order = 0;
  double speed_rps = 0.0;       // motor speed
  double loop_hz = 0.0;         // h ωm / 2π
  double phase_margin_deg = 0.0;
  double gain_margin_db = 0.0;  // +inf: no phase crossover below |L| = 1
  bool ok = true;
  bool stable = true;           // closed loop at this speed (all harmonics) has no pole on/outside |z| = 1
  double sensitivity_db = 0.0;  // peak of |1/(1 + L)| over the harmonic's segment, dB
};

struct AfcStabilityReport {
  bool ok = true;
  AfcMode mode = AfcMode::dob;
  double min_phase_margin_deg = 0.0;  // the bounds it was checked against
  double max_sensitivity_db = 0.0;
  double worst_margin_deg = 0.0;      // smallest phase margin over all rows
  int worst_order = 0;
  double worst_speed_rps = 0.0;
  bool worst_unstable = false;        // the worst row's closed loop has poles on/outside |z| = 1
  double worst_sensitivity_db = 0.0;  // the worst row's sensitivity peak
  std::vector<AfcMarginRow> rows;     // per speed, per harmonic (in config order)
  // One line naming the worst row and the bounds, e.g. "AFC loop unstable at harmonic 4, 14.1 rps:
  // phase margin -38.5°, sensitivity peak 32.4 dB (needs >= 15°, sensitivity peak <= 14.0 dB)",
  // "AFC loop margins too small at ..." or "AFC loop (dob) stable, tightest at harmonic 2, 0.5 rps: ...".
  std::string describe() const;
};

// Checks the AFC loop of `mode` (dob or conventional; off: ok, no rows) with the gains of that
// mode in cfg.afc.harmonics over cfg.afc.check. true_plant: the plant the loop runs on (default:
// cfg.plant_model). Throws DesignError when cfg does not design (validate()).
AfcStabilityReport check_afc_stability(const ControllerConfig& cfg, AfcMode mode,
                                       const ContinuousTf* true_plant = nullptr);

// Largest gain of harmonic `harmonic_index` (for `mode`) that passes check_afc_stability with the
// other harmonics at their configured gains, by bisection on [0, 1/T] (relative tolerance 1 %).
// 0 when even gain 0 fails (another harmonic is unstable); 1/T when that passes.
double max_stable_gain(const ControllerConfig& cfg, AfcMode mode, std::size_t harmonic_index,
                       const ContinuousTf* true_plant = nullptr);

// Margin table, one line per harmonic: worst speed and phase margin, e.g.
// "  h2  worst 40.0 rps (80.0 Hz): PM 61.3°, GM 14.2 dB  ok".
std::string margin_summary(const AfcStabilityReport& r);

// The loop pieces, for tests and documentation. Construct non-RT (designs the controller).
class AfcLoopModel {
 public:
  AfcLoopModel(const ControllerConfig& cfg, AfcMode mode, const ContinuousTf* true_plant = nullptr);
  // G(z) at z (ε = −G u_ff); on the unit circle use z = e^{jωT}.
  std::complex<double> g(std::complex<double> z) const;
  std::complex<double> g_at(double w_rad_s) const;
  // F(z) = 1 − Q_d Δ + C_q H and the numerator N_G (G = N_G / F).
  std::complex<double> f(std::complex<double> z) const;
  std::complex<double> n_g(std::complex<double> z) const;
  void f_and_n_g(std::complex<double> z, std::complex<double>& f, std::complex<double>& n_g) const;
  // The resonator C_h(z) of one harmonic at motor speed ωm with gain g.
  std::complex<double> resonator(int order, double gain, double omega_m_rad_s, std::complex<double> z) const;
  double period_s() const noexcept { return T_; }
  // arg R(w0): the phase advance the controller applies at loop frequency w0 (0 when off).
  double phase_advance_rad(double w0_rad_s) const;
  // Closed-loop poles of the IMC loop alone (zeros of F) on or outside the unit circle.
  int imc_unstable_poles() const;

 private:
  ControllerConfig cfg_;
  AfcMode mode_;
  double T_ = 1e-3;
  TorqueController ctl_;   // the discretised blocks and the phase advance actually applied
  std::vector<std::complex<double>> zoh_poles_, zoh_coef_;  // e^{p_i T}, r_i (e^{p_i T} − 1)/p_i
  double zoh_direct_ = 0.0;
};

}  // namespace hdtorque::control

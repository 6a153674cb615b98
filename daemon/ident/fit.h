// Continuous-time rational model fitted to a measured sampled frequency response (non-RT).
//
// What is measured. The record's u is held (ZOH) over one cycle and applied L = loop_delay_cycles
// cycles late, so the measured H is the sampled path
//     H(e^{jωT}) = z^{−L} · P_d(z),   z = e^{jωT},
//     P_d(z) = C (zI − A_d)^{−1} B_d + D,  A_d = expm(A T),  B_d = ∫_0^T expm(A t) dt · B,
// with (A, B, C, D) a realisation of P(s). sampled_response() computes exactly this: the realisation
// is the controllable canonical form on the time scale 1/ω0 (ω0 = |a_n/a_0|^{1/n}, entries O(1)) and
// [A_d B_d; 0 1] = expm([A B; 0 0] T) (Eigen's matrix exponential).
//
// Model. P(s) = N̂(s) / D̂(s),
//     D̂(s) = Π_i (s²/ω_i² + 2 ζ_i s/ω_i + 1) · [s/a + 1]          (unit DC gain; bracket when n odd)
//     N̂(s) = Σ_{j=0..m} c_j (s/ω_s)^j,   ω_s = 2π f_max of the usable lines   (c_0 = DC gain)
// Parameters: θ = (log ω_i, log ζ_i, [log a], c_0 .. c_m). Every value of θ is a stable model (ω, ζ,
// a > 0), so the optimiser cannot wander into unstable poles; ζ_i > 1 is allowed (a pair of real
// poles), so an even-order model needs no decision on how many poles are real. All parameters are
// O(1) (log scales, normalised numerator), which keeps the Jacobian well conditioned. The numerator
// is free (its zeros may be anywhere).
//
// Fit, in two stages.
// 1. Linearised least squares on data corrected for delay and hold,
//        H_c(ω) = H(ω) · e^{jω(L+½)T} / sinc(ωT/2),   sinc(x) = sin(x)/x,
//    (the ZOH ≈ e^{−jωT/2} sinc(ωT/2) for a band well below Nyquist). Levy: minimise
//    Σ w_k² |N(jω_k) − H_c D(jω_k)|² over monic D, linear in the coefficients (frequency normalised
//    by ω_s); then Sanathanan–Koerner: repeat with weights w_k / |D_prev(jω_k)| (sk_iterations, or
//    until the coefficients settle). w_k = 1/σ_k, σ_k = max(h_std, rel_noise_floor·|H|). Unstable roots
//    are reflected into the left half plane; real roots are paired into quadratics (ζ >= 1).
//    The numerator c is then re-solved by linear least squares for that denominator.
// 2. Weighted Levenberg–Marquardt on θ against the exact sampled model:
//        min_θ Σ_k |sampled_response(P_θ, ω_k, T, L) − H_k|² / σ_k²
//    (forward-difference Jacobian, Marquardt diagonal scaling, lm_iterations at most per start),
//    from two starts: the SK result, and a peak start (first pair at the largest |H_c| with ζ = 0.05,
//    further pairs log-spaced up to 2 ω_max with ζ = 0.5; noisy data can mislead SK). The lower cost
//    wins. Uncertainty: cov(θ) = (JᵀJ)⁻¹ · max(1, reduced cost) at the optimum.
//
// Refusals (IdentError): den_order outside 1..8, num_order outside 0..den_order; fewer usable lines
// than the fit needs: "K of M lines usable, need R" with R = max(kMinLines, params); a fit that
// leaves non-finite parameters; a model that does not explain the data (reduced cost above
// max_reduced_cost); a DC gain <= 0 or one that the data do not determine (relative 1-sigma above
// max_rel_std), likewise the first mode's ωn (typical when only a few lines near a resonance stand
// out of the noise).
#pragma once

#include <complex>
#include <vector>

#include "daemon/design/lti.h"
#include "daemon/ident/frf.h"

namespace hdtorque::ident {

struct FitOptions {
  int num_order = 0;
  int den_order = 4;
  int sk_iterations = 20;
  int lm_iterations = 60;
  double rel_noise_floor = 1e-4;  // σ_k >= this · |H_k| (a noise-free line does not get infinite weight)
  double max_reduced_cost = 10.0; // refuse a fit whose residuals are this many times the noise
  double max_rel_std = 0.1;       // refuse when σ(dc_gain)/dc_gain or σ(ωn)/ωn of the first mode is above
};

struct ModeEstimate {
  double wn_rad_s = 0.0;
  double zeta = 0.0;
  double wn_std = 0.0;    // 1-sigma from the LM covariance (see dc_gain_std)
  double zeta_std = 0.0;
};

struct FitResult {
  control::ContinuousTf model;       // num/den in descending powers, den monic
  std::vector<ModeEstimate> modes;   // complex pairs (ζ < 1), ascending ωn
  std::vector<double> real_poles;    // a > 0 of the factors (s + a), ascending
  double dc_gain = 0.0;
  // 1-sigma: sqrt(diag((JᵀJ)⁻¹) · max(1, cost/dof)) at the optimum, J the Jacobian of the weighted
  // residuals; transformed from the log parameters (σ_ω = ω σ_logω).
  double dc_gain_std = 0.0;
  double reduced_cost = 0.0;         // weighted_cost / (2·lines − params); ≈ 1 or below for a good fit
  std::vector<double> line_error;    // |H_fit − H| / |H| per usable line (in Frf order)
  double rms_error = 0.0;            // rms of line_error
  double weighted_cost = 0.0;        // Σ |H_fit − H|² / σ² at the end (≈ 2·lines for a good fit)
  int iterations = 0;                // SK + LM iterations done
};

FitResult fit_plant(const Frf& frf, const FitOptions& opt = {});

// z^{−L} · P_d(e^{jωT}) of the exact ZOH discretisation of tf (see above). Throws IdentError for an
// improper or non-finite model or period_s <= 0.
std::complex<double> sampled_response(const control::ContinuousTf& tf, double w_rad_s,
                                      double period_s, int loop_delay_cycles);

}  // namespace hdtorque::ident

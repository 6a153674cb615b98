// Experimental adaptive phase of the AFC (AfcConfig::adaptive_phase, off by default), called by
// Afc::step on the RT thread once per completed guard window (afc_guard.h) while |ωm| >= min_speed.
//
// For a plant far from the model the nominal phase advance R_nom = conj(G)/|G| is corrected per
// harmonic by a unit phasor measured from the response of the window residual R to the changes of
// the mean estimate X between two consecutive windows (ΔR, ΔX):
//     S_xr ← ρ S_xr + k − ΔR conj(ΔX) R_nom
//     S_xx ← ρ S_xx + k + |ΔX|²                  k = (1 − ρ) p²   (ρ: forgetting per window)
//     c = S_xr / S_xx,   correction = conj(c) / |c|
// i.e. c = Σ ρ^i (−ΔR conj(ΔX) R_nom) / Σ ρ^i |ΔX|², leaking towards 1 with the weight of a prior
// of equivalent |ΔX| = p (adaptive_phase_prior_nm). Afc applies R = R_nom · correction.
#pragma once

#include <cmath>
#include <complex>

#include "common/rt_annotations.h"
namespace hdtorque::control {

struct AfcAdaptivePhase {
  struct State {
    std::complex<double> sxr{1.0, 0.0};         // S_xr (prior: p², set by initial())
    double sxx = 1.0;                           // S_xx
    std::complex<double> correction{1.0, 0.0};  // unit phasor applied on top of R_nom
    std::complex<double> prev_residual{};
    std::complex<double> prev_x{};
    bool have_prev = false;
  };

  // The state when (re-)armed: the prior only, no correction. prior_nm = p.
  static State initial(double prior_nm) noexcept {
    State s;
    const double p2 = prior_nm * prior_nm;
    s.sxr = {p2, 0.0};
    s.sxx = p2;
    return s;
  }

  // RT: one completed window with residual phasor `resid` and mean estimate `xbar`; rot_nom = R_nom
  // at the harmonic's frequency; rho = ρ, prior_nm = p.
  static void window_from_rt(State& s, std::complex<double> resid, std::complex<double> xbar,
                             std::complex<double> rot_nom, double rho, double prior_nm) noexcept HDT_NONBLOCKING {
    if (s.have_prev) {
      const std::complex<double> dx = xbar - s.prev_x;
      const std::complex<double> dr = resid - s.prev_residual;
      const double k = (1.0 - rho) * prior_nm * prior_nm;
      s.sxr = rho * s.sxr + k - dr * std::conj(dx) * rot_nom;
      s.sxx = rho * s.sxx + k + std::norm(dx);
      const std::complex<double> c = s.sxr / s.sxx;
      if (std::abs(c) > 1e-9 && std::isfinite(c.real()) && std::isfinite(c.imag()))
        s.correction = std::conj(c) / std::abs(c);
    }
    s.prev_x = xbar;
    s.prev_residual = resid;
    s.have_prev = true;
  }
};

}  // namespace hdtorque::control

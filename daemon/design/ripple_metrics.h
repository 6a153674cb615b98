// Ripple metrics (docs/control.md, "Ripple metric"), pure functions on recorded samples (non-RT).
//
// The travelled motor angle |θm − θm[0]| is cut into windows of window_rad (default π, half a
// motor revolution). In each window e = y − r is fitted by least squares with
//     e ≈ c0 + a cos(h θm) + b sin(h θm)
// and the window's ripple at harmonic h is sqrt(a² + b²).
// compare_ripple() pairs the windows of a baseline run (IMC only) with those of a run with AFC
// by window index (the same angle range), and reports
//   - the baseline and AFC amplitudes averaged over the last tail_fraction of the windows,
//   - the reduction 20 log10(afc / baseline) in dB (negative = better),
//   - convergence: the travelled angle, in motor revolutions, from the start until the AFC
//     amplitude stays below threshold (0.1 = −20 dB) times the baseline amplitude (averaged over
//     the paired window ±2 windows) for every later window (NaN when it never does).
//
// A half-revolution window of n samples reads white noise of rms σ as a ripple of about
// 2σ/√n at every harmonic (at 30 motor rps and 1 kHz, n = 17: 0.5 σ), and a non-synchronous
// oscillation near h as a ripple at h. steady_ripple() fits instead ONE model over the last
// tail_fraction of the travelled angle (the same tail as compare_ripple's):
//     e ≈ c0 + c1 (θm − θ̄) + Σ_h (a_h cos(h θm) + b_h sin(h θm))
// with every requested order at once; the amplitudes sqrt(a_h² + b_h²) are the part of e locked
// to the motor angle (noise averaged down by the tail's length), and rest_rms_nm the rms of what
// is left: noise, other orders and oscillations at frequencies not locked to the angle.
#pragma once

#include <cstddef>
#include <span>
#include <vector>

namespace hdtorque::control {

struct RippleWindow {
  double rev_start = 0.0;   // travelled motor revolutions at the window start
  double rev_end = 0.0;
  double t_start_s = 0.0;
  double amplitude_nm = 0.0;
  double phase_rad = 0.0;   // e ≈ A cos(h θm − phase)
  std::size_t samples = 0;
};

// t, theta, e: equal lengths. Windows with fewer than 8 samples are skipped.
std::vector<RippleWindow> ripple_windows(std::span<const double> t_s, std::span<const double> theta_m_rad,
                                         std::span<const double> e_nm, int harmonic,
                                         double window_rad = 3.14159265358979323846);

struct RippleComparison {
  int harmonic = 0;
  double baseline_nm = 0.0;
  double with_afc_nm = 0.0;
  double reduction_db = 0.0;
  double convergence_rev = 0.0;   // NaN: never converged
  std::size_t windows = 0;
};

RippleComparison compare_ripple(const std::vector<RippleWindow>& baseline, const std::vector<RippleWindow>& afc,
                                int harmonic, double tail_fraction = 0.25, double threshold = 0.1);

struct SteadyRipple {
  std::vector<int> orders;
  std::vector<double> amplitude_nm;  // per order; NaN when the tail has too few samples
  double rest_rms_nm = 0.0;          // rms of e minus the fit
  double revolutions = 0.0;          // motor revolutions the tail covers
  std::size_t samples = 0;
};

// Non-finite samples are skipped. Fewer than 4 (2 + 2 per order) samples per fitted coefficient or
// a tail shorter than one revolution: every amplitude NaN.
SteadyRipple steady_ripple(std::span<const double> theta_m_rad, std::span<const double> e_nm,
                           const std::vector<int>& orders, double tail_fraction = 0.25);

// Mean amplitude of windows[first, last).
double mean_amplitude(const std::vector<RippleWindow>& w, std::size_t first, std::size_t last);

}  // namespace hdtorque::control

// Frequency-response estimate from a periodic-excitation record (non-RT).
//
// After the settle periods, the record holds M = periods whole periods of N samples. For period p
// and excited bin k:
//     U_p(k) = (2/N) Σ_n u[pN + n] e^{−j2πkn/N},   Y_p(k) likewise from y
//     Ū = mean_p U_p,  Ȳ = mean_p Y_p,   H(k) = Ȳ / Ū            (measured u: valid in closed loop)
//     E_p = Y_p − H U_p   (the part of each period not explained by H: noise, drift, nonlinearity)
//     s²(k) = Σ_p |E_p|² / (M−1),   s̄²(k) = mean of s² over the lines k−W .. k+W (W = noise_pool_lines)
//     σ_H = sqrt( max(s², s̄²) / M ) / |Ū|                       standard error of H
// (one line's s² has only 2(M−1) degrees of freedom, so by chance it can be far too small; the noise
// spectrum is smooth, and the neighbours' mean keeps a line from passing on a lucky estimate, while
// the max keeps a line with a local disturbance marked noisy)
//     snr_db = 20 log10(|H| / σ_H)                                (+300 when σ_H = 0)
//     coherence γ² = |Σ_p Y_p U_p*|² / (Σ_p |U_p|² · Σ_p |Y_p|²)   (1: noise-free; ~1/M: pure noise)
// A line is usable when snr_db >= min_snr_db and γ² >= min_coherence and Ū != 0; otherwise it is kept
// with usable = false and `why` saying which test failed. Unusable lines never enter the fit.
//
// Refusals (IdentError with the numbers): record vectors of different lengths; fewer samples than
// (settle_periods + periods) · N (unless allow_incomplete and at least 2 whole periods remain);
// a record with a stop_reason (unless allow_incomplete); lines outside 1 .. N/2−1; more than
// max_saturated_fraction of the analysed samples saturated; fewer than min_usable_lines usable lines:
// "too little excitation for the noise: K of M lines usable, need R".
#pragma once

#include <complex>
#include <string>
#include <vector>

#include "daemon/ident/record.h"

namespace hdtorque::ident {

struct FrfOptions {
  double min_snr_db = 10.0;
  double min_coherence = 0.5;
  int min_usable_lines = kMinLines;
  double max_saturated_fraction = 0.01;
  bool allow_incomplete = false;  // use the whole periods of a stopped or short record (>= 2)
  int noise_pool_lines = 4;       // noise variance: max(own, mean over ±this many neighbouring lines)
};

struct FrfLine {
  int bin = 0;
  double f_hz = 0.0;
  std::complex<double> h;   // Ȳ/Ū (includes the loop delay and the hold)
  double h_std = 0.0;       // std error of H from the period-to-period spread
  double snr_db = 0.0;
  double coherence = 0.0;
  bool usable = false;
  std::string why;          // empty when usable
};

struct Frf {
  double period_s = 1e-3;
  int loop_delay_cycles = 1;
  std::vector<FrfLine> lines;
  int periods_used = 0;
  std::size_t saturated_samples = 0;  // in the analysed periods
  int usable_count() const;
};

Frf estimate_frf(const IdentRecord& rec, const FrfOptions& opt = {});

}  // namespace hdtorque::ident

// Linear time-invariant building blocks of the control law (design side: non-RT only).
//
// A continuous-time transfer function is given by its coefficients in descending powers of s,
// exactly as written in the paper's eq. 1:
//     H(s) = (b_0 s^m + ... + b_m) / (a_0 s^n + ... + a_n).
// It is converted to zeros/poles/gain, discretised with the bilinear transform
//     s = K (z - 1) / (z + 1),   K = 2 / T             (plain)
//                                K = w_p / tan(w_p T / 2)  (pre-warped at w_p, exact phase/gain there)
// and realised as a cascade of second-order sections (biquads, see daemon/control/filters.h). Zeros at infinity
// map to z = -1. Products of transfer functions (Q_im·P^-1, Q_do·P^-1) are formed in zpk form, so
// nothing is expanded into high-order polynomials.
//
// Validation (DesignError, with a short field name the YAML loader maps to file:line:key):
// improper (more zeros than poles), unstable or marginally stable continuous models, non-finite
// coefficients, pre-warp frequencies at or above Nyquist.
#pragma once

#include <complex>
#include <stdexcept>
#include <string>
#include <vector>

#include "daemon/control/continuous_tf.h"
#include "daemon/control/filters.h"

namespace hdtorque::control {

using cplx = std::complex<double>;

// Thrown by the design functions; field() names the offending parameter ("num", "den",
// "cutoff_hz", "period_s", ...) so the YAML loader can point at the key.
class DesignError : public std::invalid_argument {
 public:
  DesignError(std::string field, const std::string& what)
      : std::invalid_argument(what), field_(std::move(field)) {}
  const std::string& field() const { return field_; }

 private:
  std::string field_;
};

// H(s) = k * prod(s - z_i) / prod(s - p_j)
struct Zpk {
  std::vector<cplx> zeros;
  std::vector<cplx> poles;
  double gain = 1.0;
};

// Roots of a real polynomial (descending coefficients; leading zeros are stripped).
std::vector<cplx> polynomial_roots(const std::vector<double>& coeffs_desc);

// Checks finiteness, properness (deg num <= deg den) and strict stability (all poles in the
// open left half plane); throws DesignError naming `field` ("num"/"den") otherwise.
Zpk to_zpk(const ContinuousTf& tf);
// Inverse of a minimum-phase, biproper model (for Q·P^-1); throws when zeros are unstable.
Zpk inverse(const Zpk& h);
Zpk series(const Zpk& a, const Zpk& b);
// Relative degree (poles - zeros).
int relative_degree(const Zpk& h);

// Continuous-time frequency response H(jw).
cplx freq_response(const Zpk& h, double w_rad_s);

// Q_im(s) = wc^n / (s + wc)^n (eq. 4, n = 4 in the paper).
Zpk imc_filter(double wc_rad_s, int order);
// IMC filter for input disturbances: Q(s) = (n2 s^2 + n1 s + n0) / (s + wc)^n, n >= 3, with
// Q(0) = 1 and Q(p) · delay = 1 at the plant pole p (upper member of a lightly damped pair), so
// that the disturbance response (1 − Q z^-D) P loses that pair of poles. `delay` is the value of
// the loop's delay operator at the discrete image of p (1 for none).
Zpk imc_filter_input_disturbance(double wc_rad_s, int order, cplx pole, cplx delay);
// Analog Butterworth low-pass of order n with cut-off wc (|H(j wc)| = 1/sqrt(2)).
Zpk butterworth_lowpass(int order, double wc_rad_s);

// Discrete zpk (poles/zeros in z) after the bilinear transform. prewarp_rad_s <= 0: plain
// bilinear (K = 2/T). Throws DesignError("period_s") for T <= 0 and ("prewarp") at or above Nyquist.
Zpk bilinear(const Zpk& analog, double period_s, double prewarp_rad_s = 0.0);

// Groups a discrete zpk into biquads (conjugate pairs together, nearest zeros with each pole
// pair), the whole gain in the first section. Throws when more than SosCascade::kMaxSections
// sections would be needed or the discrete model is unstable (|p| >= 1).
SosCascade to_sos(const Zpk& discrete);

// Convenience: analog zpk -> bilinear -> biquads.
SosCascade discretise(const Zpk& analog, double period_s, double prewarp_rad_s = 0.0);

// Discrete frequency response H(e^{jwT}) of a cascade.
cplx freq_response(const SosCascade& c, double w_rad_s, double period_s);
// The cascade's transfer function at any point: H with z^-1 = zi (freq_response: zi = e^{-jwT}).
cplx sos_response_at(const SosCascade& c, cplx zi);

}  // namespace hdtorque::control

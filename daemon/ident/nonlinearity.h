// Nonlinear distortion of an odd random-phase multisine record, and the set of runs at several
// amplitudes (non-RT).
//
// Detection lines. An odd_multisine (excitation.h) excites only odd bins and leaves, in each group
// of detection_group odd bins, one unexcited; the even bins are never excited. For a linear plant
// the output at those bins is noise only. A nonlinearity of even order (y ∝ u², a stiffness that
// depends on the sign of the torque, ...) puts the sums and differences of two odd bins on even
// bins; one of odd order (y ∝ u³, a stiffness softening near zero, friction, ...) puts its products
// of three odd bins on odd bins, the skipped ones included. For the M averaged periods and every
// bin k from the lowest to the highest excited line:
//     Y_p(k) = (2/N) Σ_n y[pN + n] e^{−j2πkn/N},   Ȳ(k) = mean_p Y_p(k)
//     s²(k)  = Σ_p |Y_p − Ȳ|² / (M − 1)           noise_nm(k) = sqrt(s²(k) / M)   (std of Ȳ)
//     level_nm(k) = |Ȳ(k)|
// and per band (log-spaced over the excited range, `bands` of them; a line belongs to the band its
// frequency falls in):
//     output_nm = rms of level over the excited lines (the response of the best linear approximation)
//     noise_nm  = rms of noise_nm over the band's detection lines (all lines when it has none)
//     even_nm / odd_nm = rms of level over the even / skipped odd lines
//     *_db = 20 log10(* / output_nm)                 (relative to the output, dB)
//     even_detected = even_nm² > noise_nm² · 10^(detect_margin_db/10), odd_detected likewise.
// With no distortion, even_nm²/noise_nm² is an F-distributed ratio of means over the band's lines
// (expectation 1); the default margin of 6 dB (a factor 4 in power) is exceeded by chance with
// probability below 1e-4 for 8 or more lines and M = 4. In mode imc the loop feeds y back into u, so
// the levels are those of the closed loop (the excited lines' H stays the BLA from u to y).
//
// Amplitude set. identify_set() identifies each record (identify_from_record, one amplitude each)
// and reports the spread of the first resonance ωn1 and of the DC gain over the amplitudes:
//     spread = (max − min) / mean,  significant = (max − min) > 3 sqrt(σ_max² + σ_min²)
// (σ: the fit's 1-sigma of the runs at the extremes) — a spread that is significant means the
// resonance or the gain moves with the amplitude: the plant is not linear over that range. The
// nominal model is the run at the median amplitude.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "daemon/ident/record.h"

namespace hdtorque::ident {

struct DistortionOptions {
  int bands = 6;                  // log-spaced over the excited range, 1..64
  double detect_margin_db = 6.0;  // a detection level this far above the noise counts as distortion
};

enum class LineClass : std::uint8_t { excited, even, odd };
const char* to_string(LineClass c);

struct DistortionLine {
  int bin = 0;
  double f_hz = 0.0;
  LineClass cls = LineClass::excited;
  double level_nm = 0.0;  // |Ȳ|
  double noise_nm = 0.0;  // std of Ȳ from the period-to-period spread
};

struct DistortionBand {
  double f_lo_hz = 0.0, f_hi_hz = 0.0;
  int excited = 0, even = 0, odd = 0;  // line counts
  double output_nm = 0.0, noise_nm = 0.0, even_nm = 0.0, odd_nm = 0.0;
  double noise_db = 0.0, even_db = 0.0, odd_db = 0.0;  // relative to output_nm; -inf: no such line in the band
  bool even_detected = false, odd_detected = false;
};

struct DistortionReport {
  bool available = false;    // false: the record is not an odd_multisine (why says so)
  std::string why;
  double amplitude_nm = 0.0;
  double detect_margin_db = 6.0;
  std::vector<DistortionLine> lines;
  std::vector<DistortionBand> bands;
  bool detected() const;     // any band with even or odd distortion above the noise
  // The largest distortion level (dB relative to the output) over bands and kinds, with its band and
  // kind ("even" / "odd"); -inf, -1 and "" when there are no detection lines.
  double worst_db(int* band = nullptr, std::string* kind = nullptr) const;
};

// Throws IdentError on a record that estimate_frf() would refuse (lengths, periods, lines).
DistortionReport estimate_distortion(const IdentRecord& rec, const DistortionOptions& opt = {});

// One line per band whose even or odd level is above `max_db` (relative to the output) and above the
// noise, naming the band, the kind and the level; empty when none.
std::vector<std::string> distortion_warnings(const DistortionReport& d, double max_db);

struct Spread {
  double min = 0.0, max = 0.0, mean = 0.0;
  double rel = 0.0;           // (max − min) / mean
  bool significant = false;   // (max − min) > 3 sqrt(σ_at_max² + σ_at_min²)
};

// The spread of values v_i with 1-sigma s_i (see above). Empty input: all zero.
Spread spread_of(const std::vector<double>& v, const std::vector<double>& s);

}  // namespace hdtorque::ident

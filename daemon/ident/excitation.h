// Periodic excitation for frequency-response identification (non-RT: built once before a run).
//
// One period has N = samples_per_period samples at the loop period T, so the DFT grid is
//     Δf = 1 / (N T),   line k at f_k = k Δf,   k = 1 .. N/2 − 1.
// A run plays the table (settle_periods + periods) times; the estimator discards the first
// settle_periods (transient) and averages the remaining `periods` (see frf.h). Every excited
// frequency is an exact DFT bin of one period, so there is no leakage once the transient is gone.
//
// multisine: e[n] = Σ_{k ∈ lines} cos(2π k n / N + φ_k), scaled so that max_n |e[n]| = amplitude_nm.
//   lines = every bin in [f_lo, f_hi] (max_lines = 0), or a log-spaced subset of at most max_lines
//   distinct bins (always including the bins nearest f_lo and f_hi). Phases: Schroeder phases
//   φ_k = −π k_i (k_i + 1) / K (i = index of the line, K = line count) plus a seeded random offset in
//   [−π/8, π/8) (own splitmix64 generator, identical on every platform), then `crest_iterations`
//   rounds of clip-and-project: clip the time signal at crest_clip · peak, take its DFT, keep only the
//   phases on the excited lines (unit amplitudes), rebuild; the lowest crest factor seen is kept.
//   Crest factor (peak / rms) reached: 1.49 for the default 497 lines (2–250 Hz, N = 2000), 1.61 for
//   111 lines; the starting phases alone give 2.09 (√2 = 1.41 is a single sine; independent random
//   phases give ~3–4). The achieved value is in Excitation::crest_factor.
// chirp:  a periodic logarithmic sweep over one period, instantaneous frequency
//   f(t) = f_lo (f_hi/f_lo)^{t/P}, P = N T, phase rounded so the sweep closes on itself; its energy
//   lies on the bins of the band (plus small leakage tails just outside, which are not listed).
//   lines = every bin in [f_lo, f_hi].
// odd_multisine: odd random-phase multisine with detection lines. Only odd bins k = 1, 3, 5, ... in
//   [f_lo, f_hi] are candidates; they are taken in groups of `detection_group` consecutive odd bins
//   (counted from the lowest odd bin of the band) and in each whole group one bin, chosen by the
//   seeded generator, is skipped. The even bins and the skipped odd bins carry no energy: a
//   nonlinearity shows there (even-order products of odd lines fall on even bins, odd-order ones on
//   odd bins, the skipped ones included), see nonlinearity.h. Phases: independent uniform in [0, 2π)
//   from the seed, then the same clip-and-project rounds as the multisine (they keep only the excited
//   lines, so the detection lines stay empty). max_lines must be 0.
//
// Refusals (IdentError naming the field and bound): period_s <= 0 or non-finite; samples_per_period
// outside [64, 1 000 000]; f_hi_hz at or above the Nyquist frequency 1/(2T); f_lo_hz >= f_hi_hz;
// f_lo_hz below the grid spacing Δf; fewer than kMinLines lines in the band; amplitude_nm <= 0 or
// non-finite; |bias_nm| + amplitude_nm non-finite or above kMaxTorqueNm; periods < 2; settle_periods < 0;
// max_lines in (0, kMinLines); odd_multisine: detection_group outside [2, 64] or max_lines != 0.
#pragma once

#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

namespace hdtorque::ident {

// Every refusal of the identification library: the message names the field or the data problem.
class IdentError : public std::runtime_error {
 public:
  explicit IdentError(const std::string& what) : std::runtime_error(what) {}
};

enum class ExcitationKind { multisine, chirp, odd_multisine };

inline constexpr int kMinLines = 8;              // fewest excited lines accepted
inline constexpr double kMaxTorqueNm = 1.0e4;    // |bias| + amplitude above this is refused

struct ExcitationConfig {
  ExcitationKind kind = ExcitationKind::multisine;
  double amplitude_nm = 5.0;     // peak |e| of the table
  double bias_nm = 0.0;          // constant added by the player (not part of the table)
  double f_lo_hz = 2.0;
  double f_hi_hz = 250.0;
  int samples_per_period = 2000; // N: grid 1/(N T)
  int periods = 4;               // averaged
  int settle_periods = 1;        // leading, discarded
  std::uint32_t seed = 1;
  int max_lines = 0;             // multisine: 0 = every bin in the band, else log-spaced subset
  int crest_iterations = 40;     // multisine: clip-and-project rounds (0 = none)
  int detection_group = 4;       // odd_multisine: one odd bin of every this many is left unexcited
};

struct Excitation {
  ExcitationConfig cfg;
  double period_s = 0.0;         // loop period T
  std::vector<double> table;     // one period, N values, max |table| == amplitude_nm
  std::vector<int> lines;        // DFT bins excited (ascending)
  double crest_factor = 0.0;     // peak / rms of the table
  std::size_t total_samples() const;  // (settle_periods + periods) * N
  double duration_s() const { return static_cast<double>(total_samples()) * period_s; }
  double grid_hz() const;        // Δf = 1 / (N T)
};

// Throws IdentError (see the refusals above).
Excitation make_excitation(const ExcitationConfig& cfg, double period_s);
// Checks cfg against period_s without building the table (same messages as make_excitation).
void validate_excitation(const ExcitationConfig& cfg, double period_s);

const char* to_string(ExcitationKind k);
// "multisine" / "chirp" / "odd_multisine"; throws IdentError for anything else.
ExcitationKind parse_excitation_kind(const std::string& s);

// odd_multisine: the excited bins of the band (ascending). Deterministic in (cfg, period_s).
std::vector<int> odd_multisine_lines(const ExcitationConfig& cfg, double period_s);

}  // namespace hdtorque::ident

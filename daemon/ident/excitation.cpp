#include "daemon/ident/excitation.h"

#include <algorithm>
#include <cmath>
#include <complex>
#include <cstdio>
#include <string>

#include "daemon/ident/dft.h"

namespace hdtorque::ident {

namespace {

constexpr double kPi = 3.14159265358979323846;

std::string num(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

// splitmix64: small, portable, the same sequence on every platform.
struct SplitMix64 {
  std::uint64_t s;
  std::uint64_t next() {
    std::uint64_t z = (s += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
  }
  // Uniform in [0, 1) from the top 53 bits.
  double uniform() { return static_cast<double>(next() >> 11) * (1.0 / 9007199254740992.0); }
};

std::vector<int> band_bins(const ExcitationConfig& c, double period_s) {
  const double df = 1.0 / (static_cast<double>(c.samples_per_period) * period_s);
  const int k_lo = std::max(1, static_cast<int>(std::ceil(c.f_lo_hz / df - 1e-9)));
  const int k_hi = static_cast<int>(std::floor(c.f_hi_hz / df + 1e-9));
  std::vector<int> bins;
  for (int k = k_lo; k <= k_hi; ++k) bins.push_back(k);
  return bins;
}

std::vector<int> log_subset(const std::vector<int>& all, int max_lines) {
  if (max_lines <= 0 || static_cast<int>(all.size()) <= max_lines) return all;
  const double lo = all.front(), hi = all.back();
  std::vector<int> out;
  for (int i = 0; i < max_lines; ++i) {
    const double f = lo * std::pow(hi / lo, static_cast<double>(i) / (max_lines - 1));
    const int k = static_cast<int>(std::lround(f));
    if (out.empty() || k > out.back()) out.push_back(k);
  }
  return out;
}

double peak_of(const std::vector<double>& x) {
  double p = 0.0;
  for (double v : x) p = std::max(p, std::fabs(v));
  return p;
}

double rms_of(const std::vector<double>& x) {
  double s = 0.0;
  for (double v : x) s += v * v;
  return std::sqrt(s / static_cast<double>(x.size()));
}

// Sum of unit cosines on `lines` with phases `ph`: x[n] = Re Σ_i e^{j(2π k_i n / N + φ_i)}, the
// real part of the inverse DFT of the one-sided spectrum (O(N log N)).
void synthesise(const Dft& dft, const std::vector<int>& lines, const std::vector<double>& ph,
                std::vector<std::complex<double>>& buf, std::vector<double>& out) {
  std::fill(buf.begin(), buf.end(), std::complex<double>{0.0, 0.0});
  for (std::size_t i = 0; i < lines.size(); ++i) buf[static_cast<std::size_t>(lines[i])] = std::polar(1.0, ph[i]);
  dft.inverse(buf);
  for (std::size_t n = 0; n < out.size(); ++n) out[n] = buf[n].real();
}

// The odd bins of the band, one of every `detection_group` consecutive ones skipped (seeded choice).
std::vector<int> odd_lines(const ExcitationConfig& c, double period_s) {
  std::vector<int> odd;
  for (int k : band_bins(c, period_s))
    if (k % 2 == 1) odd.push_back(k);
  SplitMix64 rng{static_cast<std::uint64_t>(c.seed) * 0x9E3779B97F4A7C15ULL + 0xDDULL};
  const std::size_t g = static_cast<std::size_t>(std::max(2, c.detection_group));
  std::vector<int> out;
  for (std::size_t start = 0; start < odd.size(); start += g) {
    const std::size_t len = std::min(g, odd.size() - start);
    std::size_t skip = len;  // a trailing partial group keeps all its bins
    if (len == g) skip = static_cast<std::size_t>(rng.uniform() * static_cast<double>(g)) % g;
    for (std::size_t j = 0; j < len; ++j)
      if (j != skip) out.push_back(odd[start + j]);
  }
  return out;
}

Excitation make_multisine(const ExcitationConfig& c, double period_s) {
  Excitation e;
  e.cfg = c;
  e.period_s = period_s;
  const bool odd = c.kind == ExcitationKind::odd_multisine;
  e.lines = odd ? odd_lines(c, period_s) : log_subset(band_bins(c, period_s), c.max_lines);
  const std::size_t n_len = static_cast<std::size_t>(c.samples_per_period);
  const Dft dft(n_len);
  std::vector<std::complex<double>> buf(n_len);
  const std::size_t k_count = e.lines.size();
  SplitMix64 rng{static_cast<std::uint64_t>(c.seed) * 0x2545F4914F6CDD1DULL + 0x1234567ULL};
  std::vector<double> ph(k_count);
  for (std::size_t i = 0; i < k_count; ++i) {
    const double ki = static_cast<double>(i);
    ph[i] = odd ? 2.0 * kPi * rng.uniform()
                : -kPi * ki * (ki + 1.0) / static_cast<double>(k_count) + (rng.uniform() - 0.5) * (kPi / 4.0);
  }
  std::vector<double> x(n_len), best(n_len);
  synthesise(dft, e.lines, ph, buf, x);
  best = x;
  double best_cf = peak_of(x) / rms_of(x);
  for (int it = 0; it < c.crest_iterations; ++it) {
    // Clip at a level below the current peak, then keep only the phases on the excited lines
    // (the phase of the clipped signal's DFT at each line).
    const double level = 0.85 * peak_of(x);
    for (std::size_t n = 0; n < n_len; ++n) buf[n] = {std::clamp(x[n], -level, level), 0.0};
    dft.forward(buf);
    for (std::size_t i = 0; i < k_count; ++i) {
      const std::complex<double> v = buf[static_cast<std::size_t>(e.lines[i])];
      ph[i] = std::atan2(v.imag(), v.real());
    }
    synthesise(dft, e.lines, ph, buf, x);
    const double cf = peak_of(x) / rms_of(x);
    if (cf < best_cf) {
      best_cf = cf;
      best = x;
    }
  }
  const double scale = c.amplitude_nm / peak_of(best);
  for (double& v : best) v *= scale;
  e.table = std::move(best);
  e.crest_factor = best_cf;
  return e;
}

Excitation make_chirp(const ExcitationConfig& c, double period_s) {
  Excitation e;
  e.cfg = c;
  e.period_s = period_s;
  e.lines = band_bins(c, period_s);
  const std::size_t n_len = static_cast<std::size_t>(c.samples_per_period);
  const double p = static_cast<double>(n_len) * period_s;
  const double r = c.f_hi_hz / c.f_lo_hz;
  // Whole number of cycles per period so that the sweep closes on itself.
  const double cycles = std::max(1.0, std::round(c.f_lo_hz * p * (r - 1.0) / std::log(r)));
  e.table.resize(n_len);
  for (std::size_t n = 0; n < n_len; ++n) {
    const double t = static_cast<double>(n) * period_s;
    const double phase = 2.0 * kPi * cycles * (std::pow(r, t / p) - 1.0) / (r - 1.0);
    e.table[n] = std::sin(phase);
  }
  const double scale = c.amplitude_nm / peak_of(e.table);
  for (double& v : e.table) v *= scale;
  e.crest_factor = peak_of(e.table) / rms_of(e.table);
  return e;
}

}  // namespace

std::size_t Excitation::total_samples() const {
  return static_cast<std::size_t>(cfg.settle_periods + cfg.periods) *
         static_cast<std::size_t>(cfg.samples_per_period);
}

double Excitation::grid_hz() const {
  return 1.0 / (static_cast<double>(cfg.samples_per_period) * period_s);
}

void validate_excitation(const ExcitationConfig& c, double period_s) {
  if (!(std::isfinite(period_s) && period_s > 0.0))
    throw IdentError("period_s: must be a positive finite number (got " + num(period_s) + ")");
  if (c.samples_per_period < 64 || c.samples_per_period > 1000000)
    throw IdentError("excitation.samples_per_period: " + std::to_string(c.samples_per_period) +
                     " is outside [64, 1000000]");
  if (!(std::isfinite(c.amplitude_nm) && c.amplitude_nm > 0.0))
    throw IdentError("excitation.amplitude_nm: must be > 0 and finite (got " + num(c.amplitude_nm) + ")");
  if (!std::isfinite(std::fabs(c.bias_nm) + c.amplitude_nm) || std::fabs(c.bias_nm) + c.amplitude_nm > kMaxTorqueNm)
    throw IdentError("excitation.bias_nm: |bias_nm| + amplitude_nm must be finite and <= " + num(kMaxTorqueNm) +
                     " Nm (got " + num(std::fabs(c.bias_nm) + c.amplitude_nm) + ")");
  if (c.periods < 2)
    throw IdentError("excitation.periods: " + std::to_string(c.periods) +
                     " is below 2 (the noise is estimated from the spread across periods)");
  if (c.settle_periods < 0)
    throw IdentError("excitation.settle_periods: " + std::to_string(c.settle_periods) + " is negative");
  if (c.max_lines < 0 || (c.max_lines > 0 && c.max_lines < kMinLines))
    throw IdentError("excitation.max_lines: " + std::to_string(c.max_lines) + " must be 0 (all bins) or >= " +
                     std::to_string(kMinLines));
  if (c.crest_iterations < 0 || c.crest_iterations > 1000)
    throw IdentError("excitation.crest_iterations: " + std::to_string(c.crest_iterations) +
                     " is outside [0, 1000]");
  const double nyquist = 0.5 / period_s;
  const double df = 1.0 / (static_cast<double>(c.samples_per_period) * period_s);
  if (!std::isfinite(c.f_hi_hz) || c.f_hi_hz >= nyquist)
    throw IdentError("excitation.f_hi_hz: " + num(c.f_hi_hz) + " Hz is at or above the Nyquist frequency " +
                     num(nyquist) + " Hz");
  if (!std::isfinite(c.f_lo_hz) || c.f_lo_hz >= c.f_hi_hz)
    throw IdentError("excitation.f_lo_hz: " + num(c.f_lo_hz) + " Hz must be below f_hi_hz = " +
                     num(c.f_hi_hz) + " Hz");
  if (c.f_lo_hz < df * (1.0 - 1e-9))
    throw IdentError("excitation.f_lo_hz: " + num(c.f_lo_hz) + " Hz is below the grid spacing 1/(N T) = " +
                     num(df) + " Hz (raise f_lo_hz or samples_per_period)");
  if (c.kind == ExcitationKind::odd_multisine) {
    if (c.detection_group < 2 || c.detection_group > 64)
      throw IdentError("excitation.detection_group: " + std::to_string(c.detection_group) + " is outside [2, 64]");
    if (c.max_lines != 0)
      throw IdentError("excitation.max_lines: " + std::to_string(c.max_lines) +
                       " must be 0 for odd_multisine (its lines are the odd bins minus the detection lines)");
  }
  const auto bins = band_bins(c, period_s);
  const std::size_t count = c.kind == ExcitationKind::odd_multisine ? odd_lines(c, period_s).size()
                                                                     : log_subset(bins, c.max_lines).size();
  if (count < static_cast<std::size_t>(kMinLines))
    throw IdentError("excitation: only " + std::to_string(count) + " DFT lines in [" + num(c.f_lo_hz) + ", " +
                     num(c.f_hi_hz) + "] Hz on the grid " + num(df) + " Hz, need at least " +
                     std::to_string(kMinLines) + " (widen the band or raise samples_per_period)");
}

Excitation make_excitation(const ExcitationConfig& cfg, double period_s) {
  validate_excitation(cfg, period_s);
  return cfg.kind == ExcitationKind::chirp ? make_chirp(cfg, period_s) : make_multisine(cfg, period_s);
}

const char* to_string(ExcitationKind k) {
  switch (k) {
    case ExcitationKind::chirp: return "chirp";
    case ExcitationKind::odd_multisine: return "odd_multisine";
    case ExcitationKind::multisine: break;
  }
  return "multisine";
}

std::vector<int> odd_multisine_lines(const ExcitationConfig& cfg, double period_s) { return odd_lines(cfg, period_s); }

ExcitationKind parse_excitation_kind(const std::string& s) {
  if (s == "multisine") return ExcitationKind::multisine;
  if (s == "chirp") return ExcitationKind::chirp;
  if (s == "odd_multisine") return ExcitationKind::odd_multisine;
  throw IdentError("excitation.kind: '" + s + "' is not one of multisine, chirp, odd_multisine");
}

}  // namespace hdtorque::ident

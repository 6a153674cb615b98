#include "daemon/ident/nonlinearity.h"

#include <algorithm>
#include <cmath>
#include <complex>
#include <cstdio>
#include <limits>
#include <set>

#include "daemon/ident/dft.h"

namespace hdtorque::ident {

namespace {

std::string g3(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.3g", v);
  return buf;
}

double db_of(double level, double ref) {
  if (!(ref > 0.0)) return 0.0;
  return 20.0 * std::log10(std::max(level, 1e-300) / ref);
}

}  // namespace

const char* to_string(LineClass c) {
  switch (c) {
    case LineClass::even: return "even";
    case LineClass::odd: return "odd";
    case LineClass::excited: break;
  }
  return "excited";
}

bool DistortionReport::detected() const {
  for (const auto& b : bands)
    if (b.even_detected || b.odd_detected) return true;
  return false;
}

double DistortionReport::worst_db(int* band, std::string* kind) const {
  double w = -std::numeric_limits<double>::infinity();
  if (band) *band = -1;
  if (kind) kind->clear();
  for (std::size_t i = 0; i < bands.size(); ++i) {
    const auto& b = bands[i];
    if (b.even > 0 && b.even_db > w) {
      w = b.even_db;
      if (band) *band = static_cast<int>(i);
      if (kind) *kind = "even";
    }
    if (b.odd > 0 && b.odd_db > w) {
      w = b.odd_db;
      if (band) *band = static_cast<int>(i);
      if (kind) *kind = "odd";
    }
  }
  return w;
}

namespace {

// The whole periods after settling that the record holds (>= 2); checks the record.
std::size_t analysed_periods(const IdentRecord& rec) {
  const ExcitationConfig& e = rec.excitation;
  const std::size_t n_len = static_cast<std::size_t>(e.samples_per_period);
  if (n_len < 64) throw IdentError("record: samples_per_period " + std::to_string(n_len) + " is below 64");
  if (e.settle_periods < 0 || e.periods < 2)
    throw IdentError("record: periods " + std::to_string(e.periods) + " / settle_periods " +
                     std::to_string(e.settle_periods) + " are invalid (the noise needs at least 2 periods)");
  if (rec.lines.empty()) throw IdentError("record: no excited lines listed");
  if (rec.lines.front() < 1 || static_cast<std::size_t>(rec.lines.back()) >= n_len / 2)
    throw IdentError("record: lines outside 1 .. N/2-1");
  const std::size_t start = static_cast<std::size_t>(e.settle_periods) * n_len;
  const std::size_t len = rec.y_nm.size();
  const std::size_t m = len > start ? std::min<std::size_t>((len - start) / n_len, static_cast<std::size_t>(e.periods)) : 0;
  if (m < 2)
    throw IdentError("record: " + std::to_string(len) + " samples hold fewer than 2 whole periods after settling");
  for (std::size_t i = start; i < start + m * n_len; ++i)
    if (!std::isfinite(rec.y_nm[i])) throw IdentError("record: sample " + std::to_string(i) + " has a non-finite y");
  return m;
}

// Level and noise of every line from the first to the last excited one, averaged over m periods.
void line_levels(const IdentRecord& rec, std::size_t m, DistortionReport& out) {
  const ExcitationConfig& e = rec.excitation;
  const std::size_t n_len = static_cast<std::size_t>(e.samples_per_period);
  const std::size_t start = static_cast<std::size_t>(e.settle_periods) * n_len;
  const int k_lo = rec.lines.front(), k_hi = rec.lines.back();
  const std::size_t nb = static_cast<std::size_t>(k_hi - k_lo + 1);
  std::vector<std::complex<double>> sum(nb), buf(n_len);
  std::vector<std::vector<std::complex<double>>> per(m, std::vector<std::complex<double>>(nb));
  const Dft dft(n_len);
  const double s = 2.0 / static_cast<double>(n_len);
  for (std::size_t p = 0; p < m; ++p) {
    for (std::size_t n = 0; n < n_len; ++n) buf[n] = {rec.y_nm[start + p * n_len + n], 0.0};
    dft.forward(buf);
    for (std::size_t j = 0; j < nb; ++j) per[p][j] = buf[static_cast<std::size_t>(k_lo) + j] * s;
  }
  const std::set<int> excited(rec.lines.begin(), rec.lines.end());
  const double df = 1.0 / (static_cast<double>(n_len) * rec.period_s);
  const double mp = static_cast<double>(m);
  for (std::size_t j = 0; j < nb; ++j) {
    const int k = k_lo + static_cast<int>(j);
    std::complex<double> mean{};
    for (std::size_t p = 0; p < m; ++p) mean += per[p][j];
    mean /= mp;
    double var = 0.0;
    for (std::size_t p = 0; p < m; ++p) var += std::norm(per[p][j] - mean);
    var /= (mp - 1.0);
    DistortionLine l;
    l.bin = k;
    l.f_hz = k * df;
    l.cls = excited.count(k) ? LineClass::excited : (k % 2 == 0 ? LineClass::even : LineClass::odd);
    l.level_nm = std::abs(mean);
    l.noise_nm = std::sqrt(var / mp);
    out.lines.push_back(l);
  }
}

// Band b of the log-spaced bands over the excited range f_lo..f_hi; false if it holds no excited line.
bool distortion_band(const DistortionReport& out, const DistortionOptions& opt, int b, double f_lo, double f_hi,
                     double margin, DistortionBand& band) {
  band.f_lo_hz = f_lo * std::pow(f_hi / f_lo, static_cast<double>(b) / opt.bands);
  band.f_hi_hz = f_lo * std::pow(f_hi / f_lo, static_cast<double>(b + 1) / opt.bands);
  double out2 = 0, noise_det = 0, noise_all = 0, even2 = 0, odd2 = 0;
  int all = 0;
  for (const auto& l : out.lines) {
    const bool last = b == opt.bands - 1;
    if (l.f_hz < band.f_lo_hz * (1.0 - 1e-12) || (last ? l.f_hz > band.f_hi_hz * (1.0 + 1e-12) : l.f_hz >= band.f_hi_hz))
      continue;
    ++all;
    noise_all += l.noise_nm * l.noise_nm;
    switch (l.cls) {
      case LineClass::excited:
        ++band.excited;
        out2 += l.level_nm * l.level_nm;
        break;
      case LineClass::even:
        ++band.even;
        even2 += l.level_nm * l.level_nm;
        noise_det += l.noise_nm * l.noise_nm;
        break;
      case LineClass::odd:
        ++band.odd;
        odd2 += l.level_nm * l.level_nm;
        noise_det += l.noise_nm * l.noise_nm;
        break;
    }
  }
  if (band.excited == 0) return false;
  const int det = band.even + band.odd;
  band.output_nm = std::sqrt(out2 / band.excited);
  band.noise_nm = det > 0 ? std::sqrt(noise_det / det) : std::sqrt(noise_all / std::max(all, 1));
  band.even_nm = band.even > 0 ? std::sqrt(even2 / band.even) : 0.0;
  band.odd_nm = band.odd > 0 ? std::sqrt(odd2 / band.odd) : 0.0;
  band.noise_db = db_of(band.noise_nm, band.output_nm);
  const double none = -std::numeric_limits<double>::infinity();  // no such detection line in the band
  band.even_db = band.even > 0 ? db_of(band.even_nm, band.output_nm) : none;
  band.odd_db = band.odd > 0 ? db_of(band.odd_nm, band.output_nm) : none;
  const double n2 = band.noise_nm * band.noise_nm;
  band.even_detected = band.even > 0 && band.even_nm * band.even_nm > n2 * margin;
  band.odd_detected = band.odd > 0 && band.odd_nm * band.odd_nm > n2 * margin;
  return true;
}

}  // namespace

DistortionReport estimate_distortion(const IdentRecord& rec, const DistortionOptions& opt) {
  DistortionReport out;
  out.amplitude_nm = rec.excitation.amplitude_nm;
  out.detect_margin_db = opt.detect_margin_db;
  if (opt.bands < 1 || opt.bands > 64)
    throw IdentError("distortion: bands " + std::to_string(opt.bands) + " is outside [1, 64]");
  if (!std::isfinite(opt.detect_margin_db) || opt.detect_margin_db < 0.0)
    throw IdentError("distortion: detect_margin_db must be >= 0");
  if (rec.excitation.kind != ExcitationKind::odd_multisine) {
    out.why = std::string("excitation ") + to_string(rec.excitation.kind) +
              " has no detection lines (use odd_multisine to measure the distortion)";
    return out;
  }
  const std::size_t m = analysed_periods(rec);
  line_levels(rec, m, out);

  // Log-spaced bands over the excited range.
  const double df = 1.0 / (static_cast<double>(rec.excitation.samples_per_period) * rec.period_s);
  const double f_lo = rec.lines.front() * df, f_hi = rec.lines.back() * df;
  const double margin = std::pow(10.0, opt.detect_margin_db / 10.0);
  for (int b = 0; b < opt.bands; ++b) {
    DistortionBand band;
    if (distortion_band(out, opt, b, f_lo, f_hi, margin, band)) out.bands.push_back(band);
  }
  out.available = true;
  return out;
}

std::vector<std::string> distortion_warnings(const DistortionReport& d, double max_db) {
  std::vector<std::string> w;
  if (!d.available) return w;
  for (const auto& b : d.bands) {
    const std::string band = g3(b.f_lo_hz) + ".." + g3(b.f_hi_hz) + " Hz";
    if (b.even_detected && b.even_db > max_db)
      w.push_back("even-order distortion " + g3(b.even_db) + " dB (re. output) in " + band + " at " +
                  g3(d.amplitude_nm) + " Nm peak, above the limit " + g3(max_db) + " dB (noise " + g3(b.noise_db) +
                  " dB)");
    if (b.odd_detected && b.odd_db > max_db)
      w.push_back("odd-order distortion " + g3(b.odd_db) + " dB (re. output) in " + band + " at " +
                  g3(d.amplitude_nm) + " Nm peak, above the limit " + g3(max_db) + " dB (noise " + g3(b.noise_db) +
                  " dB)");
  }
  return w;
}

Spread spread_of(const std::vector<double>& v, const std::vector<double>& sd) {
  Spread s;
  if (v.empty()) return s;
  std::size_t imin = 0, imax = 0;
  double sum = 0.0;
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (v[i] < v[imin]) imin = i;
    if (v[i] > v[imax]) imax = i;
    sum += v[i];
  }
  s.min = v[imin];
  s.max = v[imax];
  s.mean = sum / static_cast<double>(v.size());
  s.rel = s.mean != 0.0 ? (s.max - s.min) / std::fabs(s.mean) : 0.0;
  const double a = imin < sd.size() ? sd[imin] : 0.0, b = imax < sd.size() ? sd[imax] : 0.0;
  s.significant = v.size() > 1 && (s.max - s.min) > 3.0 * std::sqrt(a * a + b * b);
  return s;
}

}  // namespace hdtorque::ident

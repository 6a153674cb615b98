#include "daemon/ident/frf.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace hdtorque::ident {

namespace {

constexpr double kPi = 3.14159265358979323846;

std::string num(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.3g", v);
  return buf;
}

// The analysed span of a record: whole periods after settling.
struct Window {
  std::size_t n_len = 0;      // samples per period
  std::size_t start = 0;      // first analysed sample
  std::size_t end = 0;        // one past the last analysed sample
  std::size_t m_periods = 0;  // periods averaged
};

void check_record_metadata(const IdentRecord& rec, const FrfOptions& opt) {
  const std::size_t len = rec.u_nm.size();
  if (rec.y_nm.size() != len || rec.excitation_nm.size() != len || rec.saturated.size() != len)
    throw IdentError("record: columns differ in length (excitation " + std::to_string(rec.excitation_nm.size()) +
                     ", u " + std::to_string(len) + ", y " + std::to_string(rec.y_nm.size()) + ", saturated " +
                     std::to_string(rec.saturated.size()) + ")");
  if (!(std::isfinite(rec.period_s) && rec.period_s > 0.0))
    throw IdentError("record: period_s " + num(rec.period_s) + " is not a positive number");
  if (rec.loop_delay_cycles < 0 || rec.loop_delay_cycles > 20)
    throw IdentError("record: loop_delay_cycles " + std::to_string(rec.loop_delay_cycles) + " is outside [0, 20]");
  const ExcitationConfig& e = rec.excitation;
  if (e.samples_per_period < 64)
    throw IdentError("record: samples_per_period " + std::to_string(e.samples_per_period) + " is below 64");
  if (e.settle_periods < 0 || e.periods < 1)
    throw IdentError("record: periods " + std::to_string(e.periods) + " / settle_periods " +
                     std::to_string(e.settle_periods) + " are invalid");
  if ((!rec.stop_reason.empty() || rec.partial) && !opt.allow_incomplete)
    throw IdentError("record: the run did not complete (" + (rec.partial ? std::string("partial record, ") : std::string()) +
                     "stop reason: " + (rec.stop_reason.empty() ? std::string("none given") : rec.stop_reason) + ")");
}

// The whole periods to analyse; checks the lines and that the analysed samples are finite.
Window analysed_window(const IdentRecord& rec, const FrfOptions& opt) {
  const std::size_t len = rec.u_nm.size();
  const ExcitationConfig& e = rec.excitation;
  const std::size_t n_len = static_cast<std::size_t>(e.samples_per_period);
  const std::size_t start = static_cast<std::size_t>(e.settle_periods) * n_len;
  const std::size_t needed = static_cast<std::size_t>(e.settle_periods + e.periods) * n_len;
  std::size_t m_periods = static_cast<std::size_t>(e.periods);
  if (len < needed) {
    const std::size_t whole = len > start ? (len - start) / n_len : 0;
    if (!opt.allow_incomplete || whole < 2)
      throw IdentError("record: " + std::to_string(len) + " samples is too short for its metadata: (" +
                       std::to_string(e.settle_periods) + " settle + " + std::to_string(e.periods) + " periods) x " +
                       std::to_string(n_len) + " = " + std::to_string(needed) + " samples" +
                       (opt.allow_incomplete ? " (fewer than 2 whole periods after settling)" : ""));
    m_periods = whole;
  }
  if (m_periods < 2)
    throw IdentError("record: " + std::to_string(m_periods) +
                     " averaged period; at least 2 are needed to estimate the noise");
  if (rec.lines.empty()) throw IdentError("record: no excited lines listed");
  for (int k : rec.lines)
    if (k < 1 || static_cast<std::size_t>(k) >= n_len / 2)
      throw IdentError("record: line " + std::to_string(k) + " is outside 1 .. N/2-1 = " +
                       std::to_string(n_len / 2 - 1));
  const std::size_t end = start + m_periods * n_len;
  for (std::size_t i = start; i < end; ++i)
    if (!std::isfinite(rec.u_nm[i]) || !std::isfinite(rec.y_nm[i]))
      throw IdentError("record: sample " + std::to_string(i) + " has a non-finite u or y");
  return {n_len, start, end, m_periods};
}

void count_saturated(const IdentRecord& rec, const FrfOptions& opt, const Window& win, Frf& out) {
  const std::size_t start = win.start, end = win.end;
  for (std::size_t i = start; i < end; ++i) out.saturated_samples += rec.saturated[i] ? 1u : 0u;
  const double sat_frac = static_cast<double>(out.saturated_samples) / static_cast<double>(end - start);
  if (sat_frac > opt.max_saturated_fraction)
    throw IdentError("record: " + std::to_string(out.saturated_samples) + " of " + std::to_string(end - start) +
                     " analysed samples saturated (" + num(100.0 * sat_frac) + " %, limit " +
                     num(100.0 * opt.max_saturated_fraction) + " %): lower amplitude_nm or bias_nm");
}

// Per excited line: the period-averaged spectra, the residual variance and the coherence.
struct Raw {
  std::complex<double> um, ym;
  double var_e = 0.0;  // Σ_p |E_p|² / (M − 1)
  double coherence = 0.0;
};

std::vector<Raw> line_spectra(const IdentRecord& rec, const Window& win) {
  const std::size_t n_len = win.n_len, start = win.start, m_periods = win.m_periods;
  std::vector<double> cos_t(n_len), sin_t(n_len);
  for (std::size_t n = 0; n < n_len; ++n) {
    const double a = 2.0 * kPi * static_cast<double>(n) / static_cast<double>(n_len);
    cos_t[n] = std::cos(a);
    sin_t[n] = std::sin(a);
  }
  const double mp = static_cast<double>(m_periods);
  std::vector<std::complex<double>> up(m_periods), yp(m_periods);
  std::vector<Raw> raw;
  raw.reserve(rec.lines.size());
  for (int k : rec.lines) {
    const std::size_t ku = static_cast<std::size_t>(k);
    for (std::size_t p = 0; p < m_periods; ++p) {
      double ur = 0, ui = 0, yr = 0, yi = 0;
      std::size_t idx = 0;
      const std::size_t base = start + p * n_len;
      for (std::size_t n = 0; n < n_len; ++n) {
        ur += rec.u_nm[base + n] * cos_t[idx];
        ui -= rec.u_nm[base + n] * sin_t[idx];
        yr += rec.y_nm[base + n] * cos_t[idx];
        yi -= rec.y_nm[base + n] * sin_t[idx];
        idx += ku;
        if (idx >= n_len) idx -= n_len;
      }
      const double s = 2.0 / static_cast<double>(n_len);
      up[p] = {ur * s, ui * s};
      yp[p] = {yr * s, yi * s};
    }
    Raw r;
    std::complex<double> syu{};
    double suu = 0, syy = 0;
    for (std::size_t p = 0; p < m_periods; ++p) {
      r.um += up[p];
      r.ym += yp[p];
      syu += yp[p] * std::conj(up[p]);
      suu += std::norm(up[p]);
      syy += std::norm(yp[p]);
    }
    r.um /= mp;
    r.ym /= mp;
    if (std::abs(r.um) > 0.0) {
      const std::complex<double> h = r.ym / r.um;
      for (std::size_t p = 0; p < m_periods; ++p) r.var_e += std::norm(yp[p] - h * up[p]);
      r.var_e /= (mp - 1.0);
    }
    r.coherence = (suu > 0.0 && syy > 0.0) ? std::norm(syu) / (suu * syy) : 0.0;
    raw.push_back(r);
  }
  return raw;
}

// Line i of the FRF with its pooled noise and the verdict whether it is usable.
// The noise estimate of one line has only 2(M − 1) degrees of freedom; the noise spectrum is smooth,
// so the variance used is max(own, mean over the lines within ±noise_pool_lines).
FrfLine frf_line(const IdentRecord& rec, const FrfOptions& opt, const std::vector<Raw>& raw, std::size_t i,
                 double df, double mp) {
  const std::size_t nl = raw.size();
  const auto& r = raw[i];
  FrfLine l;
  l.bin = rec.lines[i];
  l.f_hz = l.bin * df;
  l.coherence = r.coherence;
  if (std::abs(r.um) == 0.0) {
    l.why = "no input at this line (U = 0)";
    return l;
  }
  l.h = r.ym / r.um;
  if (std::abs(r.ym) == 0.0) {
    l.why = "no output at this line (Y = 0)";
    return l;
  }
  const std::size_t w = static_cast<std::size_t>(std::max(0, opt.noise_pool_lines));
  const std::size_t a = i >= w ? i - w : 0, b = std::min(nl - 1, i + w);
  double pooled = 0.0;
  for (std::size_t j = a; j <= b; ++j) pooled += raw[j].var_e;
  pooled /= static_cast<double>(b - a + 1);
  const double var = std::max(r.var_e, pooled);
  l.h_std = std::sqrt(var / mp) / std::abs(r.um);
  l.snr_db = l.h_std > 0.0 ? std::min(300.0, 20.0 * std::log10(std::abs(l.h) / l.h_std)) : 300.0;
  l.usable = true;
  if (!(l.snr_db >= opt.min_snr_db)) {
    l.usable = false;
    l.why = "snr " + num(l.snr_db) + " dB < " + num(opt.min_snr_db) + " dB";
  }
  if (!(l.coherence >= opt.min_coherence)) {
    if (!l.why.empty()) l.why += ", ";
    l.why += "coherence " + num(l.coherence) + " < " + num(opt.min_coherence);
    l.usable = false;
  }
  return l;
}

}  // namespace

int Frf::usable_count() const {
  int n = 0;
  for (const auto& l : lines) n += l.usable ? 1 : 0;
  return n;
}

Frf estimate_frf(const IdentRecord& rec, const FrfOptions& opt) {
  check_record_metadata(rec, opt);
  const Window win = analysed_window(rec, opt);

  Frf out;
  out.period_s = rec.period_s;
  out.loop_delay_cycles = rec.loop_delay_cycles;
  out.periods_used = static_cast<int>(win.m_periods);
  count_saturated(rec, opt, win, out);

  const std::vector<Raw> raw = line_spectra(rec, win);
  const double df = 1.0 / (static_cast<double>(win.n_len) * rec.period_s);
  const double mp = static_cast<double>(win.m_periods);
  for (std::size_t i = 0; i < raw.size(); ++i) out.lines.push_back(frf_line(rec, opt, raw, i, df, mp));
  const int usable = out.usable_count();
  if (usable < opt.min_usable_lines)
    throw IdentError("too little excitation for the noise: " + std::to_string(usable) + " of " +
                     std::to_string(out.lines.size()) + " lines usable, need " +
                     std::to_string(opt.min_usable_lines) + " (snr >= " + num(opt.min_snr_db) +
                     " dB, coherence >= " + num(opt.min_coherence) +
                     "); raise excitation.amplitude_nm or excitation.periods");
  return out;
}

}  // namespace hdtorque::ident

// make_excitation: peak, excited bins (by a DFT of the table), determinism, crest factor, refusals.
#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <string>

#include "daemon/ident/excitation.h"

using namespace hdtorque::ident;

namespace {

constexpr double kPi = 3.14159265358979323846;

// |DFT| (2/N normalised) of the table at every bin 0 .. N/2.
std::vector<double> spectrum(const std::vector<double>& x) {
  const std::size_t n = x.size();
  std::vector<double> out(n / 2 + 1);
  for (std::size_t k = 0; k <= n / 2; ++k) {
    std::complex<double> s{};
    for (std::size_t i = 0; i < n; ++i)
      s += x[i] * std::polar(1.0, -2.0 * kPi * static_cast<double>(k * i % n) / static_cast<double>(n));
    out[k] = 2.0 * std::abs(s) / static_cast<double>(n);
  }
  return out;
}

double peak(const std::vector<double>& x) {
  double p = 0;
  for (double v : x) p = std::max(p, std::fabs(v));
  return p;
}

void expect_refusal(const ExcitationConfig& c, double t, const std::string& field) {
  try {
    make_excitation(c, t);
    ADD_FAILURE() << "no refusal, expected one naming " << field;
  } catch (const IdentError& e) {
    EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
  }
}

}  // namespace

TEST(IdentExcitation, multisine_peak_equals_amplitude_and_only_band_bins_are_excited) {
  ExcitationConfig c;
  c.amplitude_nm = 4.0;
  c.samples_per_period = 1000;
  c.f_lo_hz = 10.0;
  c.f_hi_hz = 120.0;
  const Excitation e = make_excitation(c, 1e-3);
  ASSERT_EQ(e.table.size(), 1000u);
  EXPECT_NEAR(peak(e.table), 4.0, 1e-12);
  EXPECT_EQ(e.lines.front(), 10);
  EXPECT_EQ(e.lines.back(), 120);
  EXPECT_EQ(e.lines.size(), 111u);
  const auto s = spectrum(e.table);
  double on_min = 1e9, off_max = 0;
  for (std::size_t k = 0; k < s.size(); ++k) {
    if (k >= 10 && k <= 120) on_min = std::min(on_min, s[k]);
    else off_max = std::max(off_max, s[k]);
  }
  // Equal amplitudes on the band, nothing elsewhere.
  EXPECT_GT(on_min, 0.05);
  EXPECT_LT(off_max, 1e-12);
  double on_max = 0;
  for (std::size_t k = 10; k <= 120; ++k) on_max = std::max(on_max, s[k]);
  EXPECT_NEAR(on_max / on_min, 1.0, 1e-9);
  std::printf("[measured] multisine 111 lines: crest factor %.3f\n", e.crest_factor);
}

TEST(IdentExcitation, default_multisine_crest_factor_is_reduced) {
  const Excitation e = make_excitation(ExcitationConfig{}, 1e-3);
  ASSERT_EQ(e.lines.size(), 497u);
  EXPECT_NEAR(peak(e.table), 5.0, 1e-12);
  double rms = 0;
  for (double v : e.table) rms += v * v;
  rms = std::sqrt(rms / static_cast<double>(e.table.size()));
  EXPECT_NEAR(e.crest_factor, 5.0 / rms, 1e-9);
  EXPECT_LT(e.crest_factor, 2.0);
  std::printf("[measured] default multisine (497 lines, 2-250 Hz): crest factor %.3f, duration %.1f s\n",
              e.crest_factor, e.duration_s());
  ExcitationConfig raw;
  raw.crest_iterations = 0;
  const Excitation r = make_excitation(raw, 1e-3);
  std::printf("[measured] without clipping iterations: crest factor %.3f\n", r.crest_factor);
  EXPECT_LE(e.crest_factor, r.crest_factor);
}

TEST(IdentExcitation, same_seed_same_table_other_seed_other_table) {
  ExcitationConfig c;
  c.samples_per_period = 500;
  c.f_hi_hz = 200;
  const Excitation a = make_excitation(c, 1e-3), b = make_excitation(c, 1e-3);
  EXPECT_EQ(a.table, b.table);
  c.seed = 2;
  const Excitation d = make_excitation(c, 1e-3);
  EXPECT_EQ(a.lines, d.lines);
  EXPECT_NE(a.table, d.table);
}

TEST(IdentExcitation, log_spaced_subset_has_at_most_max_lines_in_the_band) {
  ExcitationConfig c;
  c.max_lines = 60;
  const Excitation e = make_excitation(c, 1e-3);
  EXPECT_LE(e.lines.size(), 60u);
  EXPECT_GE(e.lines.size(), 40u);
  EXPECT_EQ(e.lines.front(), 4);
  EXPECT_EQ(e.lines.back(), 500);
  for (std::size_t i = 1; i < e.lines.size(); ++i) EXPECT_GT(e.lines[i], e.lines[i - 1]);
  const auto s = spectrum(e.table);
  std::size_t j = 0;
  for (std::size_t k = 1; k < s.size(); ++k) {
    const bool listed = j < e.lines.size() && static_cast<std::size_t>(e.lines[j]) == k;
    if (listed) {
      EXPECT_GT(s[k], 0.05) << k;
      ++j;
    } else {
      EXPECT_LT(s[k], 1e-12) << k;
    }
  }
}

TEST(IdentExcitation, chirp_is_periodic_with_its_energy_in_the_band) {
  ExcitationConfig c;
  c.kind = ExcitationKind::chirp;
  c.samples_per_period = 2000;
  c.f_lo_hz = 5;
  c.f_hi_hz = 200;
  const Excitation e = make_excitation(c, 1e-3);
  EXPECT_NEAR(peak(e.table), 5.0, 1e-12);
  EXPECT_EQ(e.lines.front(), 10);
  EXPECT_EQ(e.lines.back(), 400);
  const auto s = spectrum(e.table);
  double in = 0, all = 0;
  for (std::size_t k = 0; k < s.size(); ++k) {
    all += s[k] * s[k];
    if (k >= 10 && k <= 400) in += s[k] * s[k];
  }
  EXPECT_GT(in / all, 0.95);
  // Closes on itself: the wrap-around step is no larger than a typical step at the top of the band.
  EXPECT_LT(std::fabs(e.table.front() - e.table.back()), 5.0 * 2 * kPi * 200e-3);
}

TEST(IdentExcitation, total_samples_counts_settle_and_averaged_periods) {
  ExcitationConfig c;
  c.periods = 3;
  c.settle_periods = 2;
  const Excitation e = make_excitation(c, 1e-3);
  EXPECT_EQ(e.total_samples(), 10000u);
  EXPECT_DOUBLE_EQ(e.duration_s(), 10.0);
  EXPECT_DOUBLE_EQ(e.grid_hz(), 0.5);
}

TEST(IdentExcitation, refusals_name_the_field_and_bound) {
  ExcitationConfig c;
  c.f_hi_hz = 500.0;
  expect_refusal(c, 1e-3, "f_hi_hz: 500 Hz is at or above the Nyquist frequency 500 Hz");
  c = {};
  c.f_lo_hz = 250.0;
  expect_refusal(c, 1e-3, "f_lo_hz: 250 Hz must be below f_hi_hz");
  c = {};
  c.f_lo_hz = 0.2;
  expect_refusal(c, 1e-3, "f_lo_hz: 0.2 Hz is below the grid spacing");
  c = {};
  c.f_lo_hz = 2.0;
  c.f_hi_hz = 4.0;
  expect_refusal(c, 1e-3, "only 5 DFT lines");
  c = {};
  c.amplitude_nm = 0.0;
  expect_refusal(c, 1e-3, "amplitude_nm: must be > 0");
  c = {};
  c.amplitude_nm = -1.0;
  expect_refusal(c, 1e-3, "amplitude_nm");
  c = {};
  c.periods = 1;
  expect_refusal(c, 1e-3, "periods: 1 is below 2");
  c = {};
  c.samples_per_period = 16;
  expect_refusal(c, 1e-3, "samples_per_period: 16 is outside [64, 1000000]");
  c = {};
  c.samples_per_period = 2000000;
  expect_refusal(c, 1e-3, "samples_per_period");
  c = {};
  c.bias_nm = std::nan("");
  expect_refusal(c, 1e-3, "bias_nm");
  c = {};
  c.bias_nm = HUGE_VAL;
  expect_refusal(c, 1e-3, "bias_nm");
  c = {};
  c.max_lines = 3;
  expect_refusal(c, 1e-3, "max_lines");
  expect_refusal(ExcitationConfig{}, 0.0, "period_s");
}

namespace {

// The multisine as it was built before the FFT: every line summed directly over the period, O(K N)
// per round (the same phases, clipping and selection rule as make_excitation's multisine).
std::vector<double> direct_sum_multisine(const ExcitationConfig& c, const std::vector<int>& lines, double* crest) {
  const std::size_t n_len = static_cast<std::size_t>(c.samples_per_period);
  std::vector<double> cos_t(n_len), sin_t(n_len);
  for (std::size_t n = 0; n < n_len; ++n) {
    const double a = 2.0 * kPi * static_cast<double>(n) / static_cast<double>(n_len);
    cos_t[n] = std::cos(a);
    sin_t[n] = std::sin(a);
  }
  auto synth = [&](const std::vector<double>& ph, std::vector<double>& out) {
    std::fill(out.begin(), out.end(), 0.0);
    for (std::size_t i = 0; i < lines.size(); ++i) {
      const double cp = std::cos(ph[i]), sp = std::sin(ph[i]);
      std::size_t idx = 0;
      for (std::size_t n = 0; n < n_len; ++n) {
        out[n] += cos_t[idx] * cp - sin_t[idx] * sp;
        idx += static_cast<std::size_t>(lines[i]);
        if (idx >= n_len) idx -= n_len;
      }
    }
  };
  // The seeded start phases (splitmix64, as in excitation.cpp).
  std::uint64_t s = static_cast<std::uint64_t>(c.seed) * 0x2545F4914F6CDD1DULL + 0x1234567ULL;
  auto uniform = [&s] {
    std::uint64_t z = (s += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return static_cast<double>((z ^ (z >> 31)) >> 11) * (1.0 / 9007199254740992.0);
  };
  const std::size_t k_count = lines.size();
  std::vector<double> ph(k_count);
  for (std::size_t i = 0; i < k_count; ++i) {
    const double ki = static_cast<double>(i);
    ph[i] = -kPi * ki * (ki + 1.0) / static_cast<double>(k_count) + (uniform() - 0.5) * (kPi / 4.0);
  }
  auto pk = [](const std::vector<double>& x) { return peak(x); };
  auto rms = [](const std::vector<double>& x) {
    double q = 0;
    for (double v : x) q += v * v;
    return std::sqrt(q / static_cast<double>(x.size()));
  };
  std::vector<double> x(n_len), best, clipped(n_len);
  synth(ph, x);
  best = x;
  double best_cf = pk(x) / rms(x);
  for (int it = 0; it < c.crest_iterations; ++it) {
    const double level = 0.85 * pk(x);
    for (std::size_t n = 0; n < n_len; ++n) clipped[n] = std::clamp(x[n], -level, level);
    for (std::size_t i = 0; i < k_count; ++i) {
      double re = 0, im = 0;
      std::size_t idx = 0;
      for (std::size_t n = 0; n < n_len; ++n) {
        re += clipped[n] * cos_t[idx];
        im -= clipped[n] * sin_t[idx];
        idx += static_cast<std::size_t>(lines[i]);
        if (idx >= n_len) idx -= n_len;
      }
      ph[i] = std::atan2(im, re);
    }
    synth(ph, x);
    const double cf = pk(x) / rms(x);
    if (cf < best_cf) {
      best_cf = cf;
      best = x;
    }
  }
  const double scale = c.amplitude_nm / pk(best);
  for (double& v : best) v *= scale;
  *crest = best_cf;
  return best;
}

}  // namespace

TEST(IdentExcitation, fft_multisine_equals_the_direct_sum_within_rounding) {
  struct Case {
    int n;
    double lo, hi;
    int max_lines, iterations;
    std::uint32_t seed;
  };
  // Power of two, round, prime, odd and log-spaced lengths; the default table; no iterations.
  const Case cases[] = {{2000, 2, 250, 0, 40, 1}, {1024, 5, 200, 0, 40, 3}, {1009, 3, 300, 0, 20, 7},
                        {3001, 1, 400, 60, 40, 2}, {64, 16, 400, 0, 40, 1},  {4096, 2, 250, 0, 0, 5}};
  for (const Case& k : cases) {
    ExcitationConfig c;
    c.samples_per_period = k.n;
    c.f_lo_hz = k.lo;
    c.f_hi_hz = k.hi;
    c.max_lines = k.max_lines;
    c.crest_iterations = k.iterations;
    c.seed = k.seed;
    const Excitation e = make_excitation(c, 1e-3);
    double crest = 0;
    const std::vector<double> ref = direct_sum_multisine(c, e.lines, &crest);
    ASSERT_EQ(e.table.size(), ref.size());
    double dev = 0;
    for (std::size_t i = 0; i < ref.size(); ++i) dev = std::max(dev, std::abs(e.table[i] - ref[i]));
    EXPECT_LT(dev, 1e-9 * c.amplitude_nm) << "N " << k.n;
    EXPECT_NEAR(e.crest_factor, crest, 1e-9) << "N " << k.n;
    std::printf("[measured] N %d, %zu lines: max |fft - direct sum| %.2e Nm, crest %.4f\n", k.n, e.lines.size(), dev,
                e.crest_factor);
  }
}

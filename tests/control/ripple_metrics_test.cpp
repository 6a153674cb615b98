// The ripple metric on synthetic signals with known answers.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "daemon/design/ripple_metrics.h"

using namespace hdtorque::control;

namespace {
struct Signal {
  std::vector<double> t, th, e;
};
// 10 rps, 1 kHz; e = offset + A(t) cos(h θ − φ) + 0.3 cos(4θ).
Signal make(double (*amp)(double), double phase, int h = 2) {
  Signal s;
  for (int k = 0; k < 2000; ++k) {
    const double t = k * 1e-3;
    const double th = 0.3 + 2.0 * M_PI * 10.0 * t;
    s.t.push_back(t);
    s.th.push_back(th);
    s.e.push_back(0.7 + amp(t) * std::cos(h * th - phase) + 0.3 * std::cos(4.0 * th));
  }
  return s;
}
}  // namespace

TEST(RippleMetrics, recovers_amplitude_and_phase_per_half_revolution) {
  const Signal s = make([](double) { return 1.5; }, 0.4);
  const auto w = ripple_windows(s.t, s.th, s.e, 2);
  ASSERT_EQ(w.size(), 40u);  // 20 revolutions
  // The window edges fall between samples, so the 4th harmonic leaks a little (< 0.5 %).
  for (const auto& x : w) {
    EXPECT_NEAR(x.amplitude_nm, 1.5, 0.0075);
    EXPECT_NEAR(x.phase_rad, 0.4, 0.005);
  }
  EXPECT_NEAR(w[3].rev_start, 1.5, 1e-12);
  const auto w4 = ripple_windows(s.t, s.th, s.e, 4);
  EXPECT_NEAR(w4[5].amplitude_nm, 0.3, 0.003);
}

TEST(RippleMetrics, reduction_and_convergence_against_a_baseline) {
  const Signal base = make([](double) { return 2.0; }, 0.0);
  // Decays by 10x every 0.1 s (= 1 revolution): below 10 % of 2.0 after 1 revolution.
  const Signal afc = make([](double t) { return 2.0 * std::pow(10.0, -t / 0.1); }, 0.0);
  const auto c = compare_ripple(ripple_windows(base.t, base.th, base.e, 2), ripple_windows(afc.t, afc.th, afc.e, 2), 2);
  EXPECT_NEAR(c.baseline_nm, 2.0, 0.01);
  EXPECT_LT(c.reduction_db, -60.0);  // floor: leakage of the 4th harmonic
  EXPECT_GE(c.convergence_rev, 0.5);
  EXPECT_LE(c.convergence_rev, 1.5);
  // Never converging: NaN.
  const auto n = compare_ripple(ripple_windows(base.t, base.th, base.e, 2), ripple_windows(base.t, base.th, base.e, 2), 2);
  EXPECT_TRUE(std::isnan(n.convergence_rev));
  EXPECT_NEAR(n.reduction_db, 0.0, 1e-9);
}

// 30 rps at 1 kHz (17 samples per half revolution), 160 revolutions: a locked ripple of 0.05 Nm at
// h2 and 0.02 Nm at h4 under white noise of 0.1 Nm rms, an oscillation of 0.2 Nm at 7.5 times the
// motor frequency (not locked to the angle) and a slow drift.
TEST(RippleMetrics, steady_ripple_averages_the_noise_that_half_revolution_windows_read_as_ripple) {
  std::vector<double> t, th, e;
  unsigned seed = 12345u;
  auto gauss = [&seed]() {  // Box-Muller on a small LCG: the data does not depend on a library's generator
    auto u = [&seed]() {
      seed = seed * 1664525u + 1013904223u;
      return (static_cast<double>(seed >> 8) + 0.5) / 16777216.0;
    };
    const double a = u(), b = u();
    return std::sqrt(-2.0 * std::log(a)) * std::cos(2.0 * M_PI * b);
  };
  const int n = static_cast<int>(160.0 / 30.0 / 1e-3);
  for (int k = 0; k < n; ++k) {
    const double tk = k * 1e-3;
    const double x = 1.0 + 2.0 * M_PI * 30.0 * tk;
    t.push_back(tk);
    th.push_back(x);
    e.push_back(0.3 + 0.1 * tk + 0.05 * std::cos(2.0 * x - 0.7) + 0.02 * std::sin(4.0 * x) +
                0.2 * std::cos(7.5 * x + 0.2) + 0.1 * gauss());
  }
  const SteadyRipple s = steady_ripple(th, e, {2, 4});
  ASSERT_EQ(s.amplitude_nm.size(), 2u);
  EXPECT_NEAR(s.revolutions, 40.0, 0.05);
  // 1333 samples in the tail: each coefficient has a noise of 0.1 sqrt(2/1333) = 0.0039 Nm.
  EXPECT_NEAR(s.amplitude_nm[0], 0.05, 0.01);
  EXPECT_NEAR(s.amplitude_nm[1], 0.02, 0.01);
  EXPECT_NEAR(s.rest_rms_nm, std::sqrt(0.1 * 0.1 + 0.2 * 0.2 / 2.0), 0.01);
  // The per-window metric reads the noise as ripple: at h4 more than twice the truth.
  const auto w = ripple_windows(t, th, e, 4);
  const double per_window = mean_amplitude(w, w.size() - w.size() / 4, w.size());
  EXPECT_GT(per_window, 2.0 * 0.02);
  EXPECT_GT(per_window, 2.0 * s.amplitude_nm[1]) << "steady " << s.amplitude_nm[0] << " " << s.amplitude_nm[1];
}

TEST(RippleMetrics, steady_ripple_needs_a_revolution_in_its_tail) {
  std::vector<double> th, e;
  for (int k = 0; k < 1000; ++k) {  // 3 revolutions in all: the last quarter is 0.75 of one
    th.push_back(2.0 * M_PI * 3.0 * k / 1000.0);
    e.push_back(std::cos(2.0 * th.back()));
  }
  const SteadyRipple s = steady_ripple(th, e, {2});
  EXPECT_TRUE(std::isnan(s.amplitude_nm[0]));
  const SteadyRipple all = steady_ripple(th, e, {2}, 1.0);
  EXPECT_NEAR(all.amplitude_nm[0], 1.0, 1e-9);
  EXPECT_NEAR(all.rest_rms_nm, 0.0, 1e-9);
}

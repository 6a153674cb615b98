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

// The AFC's divergence guard alone (daemon/control/afc_guard.h), on synthetic sample sequences: each
// rule trips on a sequence built to trip it and stays quiet on a neighbouring one that must not,
// without an Afc, a plant or a controller around it. Also the loader's limit on the number of
// harmonics the AFC runs.
#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <functional>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "common/config_node.h"
#include "daemon/control/afc.h"
#include "daemon/control/afc_guard.h"
#include "daemon/design/control_yaml.h"

using namespace hdtorque;
using namespace hdtorque::control;

namespace {

constexpr double kT = 1e-3;
constexpr double kBound = 1.0;
constexpr double kStep = M_PI / 50.0 * 1.0001;  // a half-revolution window of 51 samples (h = 2)

using Cplx = std::complex<double>;

// One guard for harmonic 2 fed sample by sample at a constant speed.
struct Fed {
  explicit Fed(const AfcGuardConfig& cfg, bool measure_windows = true)
      : guard(cfg, kBound, kT, measure_windows) {}
  AfcGuard guard;
  AfcGuard::State s{};
  double theta = 0.0;
  int windows = 0;  // completed

  AfcGuard::Verdict sample(Cplx resid, Cplx x, bool adapt = true, bool adapted = true, bool at_bound = false) {
    AfcGuard::Sample in;
    in.adapt = adapt;
    in.adapted = adapted;
    in.at_bound = at_bound;
    in.x = x;
    in.demod = 0.5 * resid;  // the mean of ε e^{-jhθ} is half the residual phasor
    in.theta_m_rad = theta;
    theta += kStep;
    const AfcGuard::Verdict v = guard.step_from_rt(s, 2, in);
    if (v.window_done) ++windows;
    return v;
  }
  // One window with residual |resid| and the estimate x(k) at its k-th sample (51 samples, fewer at
  // a trip).
  AfcGuard::Verdict window(double resid, const std::function<Cplx(int)>& x, bool adapt = true) {
    AfcGuard::Verdict v;
    for (int k = 0; k < 51; ++k) {
      v = sample(Cplx(resid, 0.0), x(k), adapt);
      if (v.window_done || v.trip != GuardReason::none) return v;
    }
    return v;
  }
  AfcGuard::Verdict window(double resid) {
    return window(resid, [](int) { return Cplx(0.2, 0.0); });
  }
};

// Feeds one window per residual; returns the 1-based window that tripped (0: none) and its verdict.
int first_trip(Fed& f, const std::vector<double>& residuals, AfcGuard::Verdict* out = nullptr) {
  for (std::size_t w = 0; w < residuals.size(); ++w) {
    const AfcGuard::Verdict v = f.window(residuals[w]);
    if (v.trip != GuardReason::none) {
      if (out != nullptr) *out = v;
      return static_cast<int>(w + 1);
    }
  }
  return 0;
}

AfcGuardConfig only_growth() {
  AfcGuardConfig c;
  c.creep_windows = 0;
  return c;
}

std::vector<double> repeat(double v, std::size_t n) { return std::vector<double>(n, v); }

}  // namespace

TEST(AfcGuardRule, a_window_spans_half_a_revolution_for_an_even_harmonic_and_yields_its_residual) {
  Fed f(AfcGuardConfig{});
  const AfcGuard::Verdict v = f.window(0.7);
  ASSERT_TRUE(v.window_done);
  EXPECT_EQ(f.s.windows, 1u);
  EXPECT_NEAR(std::abs(v.residual), 0.7, 1e-12);
  EXPECT_NEAR(f.s.residual_nm, 0.7, 1e-12);
  EXPECT_NEAR(f.s.guard_time_s, 51 * kT, 1e-12);
  EXPECT_NEAR(std::abs(v.mean_x - Cplx(0.2, 0.0)), 0.0, 1e-12);
}

TEST(AfcGuardRule, growth_trips_when_the_residual_stays_above_growth_ratio_times_its_minimum_for_confirm_windows) {
  Fed f(only_growth());
  std::vector<double> r = repeat(1.0, 4);
  for (int i = 0; i < 6; ++i) r.push_back(5.0);
  AfcGuard::Verdict v;
  EXPECT_EQ(first_trip(f, r, &v), 6);  // windows 5 and 6 above 4 x 1.0
  EXPECT_EQ(v.trip, GuardReason::residual_growth);
  EXPECT_NEAR(v.limit_nm, 4.0, 1e-9);
}

TEST(AfcGuardRule, growth_ignores_a_steady_residual_a_single_spike_window_and_growth_during_warmup) {
  Fed steady(only_growth());
  EXPECT_EQ(first_trip(steady, repeat(1.0, 30)), 0);
  Fed spike(only_growth());
  std::vector<double> r = repeat(1.0, 4);
  r.push_back(10.0);
  for (int i = 0; i < 20; ++i) r.push_back(1.0);
  EXPECT_EQ(first_trip(spike, r), 0);
  // Below the floor the limit is growth_ratio x floor_nm: 0.01 -> 1.9 never trips.
  Fed floor(only_growth());
  std::vector<double> small = repeat(0.01, 4);
  for (int i = 0; i < 10; ++i) small.push_back(1.9);
  EXPECT_EQ(first_trip(floor, small), 0);
  // The first windows are the minimum only after warm-up: large, then smaller, never trips.
  Fed warm(only_growth());
  EXPECT_EQ(first_trip(warm, {8.0, 8.0, 3.0, 3.0, 3.0, 3.0}), 0);
}

TEST(AfcGuardRule, wander_trips_on_an_estimate_rotating_within_the_window_while_adapting_only) {
  const auto rotating = [](int k) { return 2.0 * std::exp(Cplx(0.0, 2.0 * M_PI * k / 51.0)); };
  Fed f(only_growth());
  AfcGuard::Verdict v;
  int w = 0;
  for (; w < 10 && v.trip == GuardReason::none; ++w) v = f.window(0.1, rotating);
  EXPECT_EQ(v.trip, GuardReason::estimate_wander);
  EXPECT_EQ(w, 4);  // armed after 2 warm-up windows, confirmed in windows 3 and 4
  EXPECT_NEAR(v.limit_nm, 3.0 * 0.5, 1e-9);  // wander_ratio x max(|mean X| ~ 0, floor)
  EXPECT_GT(f.s.wander_nm, 1.9);

  Fed held(only_growth());  // the same swing while the adaptation holds (|ωm| < min_speed)
  for (int i = 0; i < 10; ++i) EXPECT_EQ(held.window(0.1, rotating, false).trip, GuardReason::none);
  Fed settled(only_growth());  // a large estimate that does not move
  for (int i = 0; i < 10; ++i) EXPECT_EQ(settled.window(0.1, [](int) { return Cplx(2.0, -1.0); }).trip, GuardReason::none);
  EXPECT_NEAR(settled.s.wander_nm, 0.0, 1e-9);
}

TEST(AfcGuardRule, creep_trips_when_the_mean_of_the_last_creep_windows_exceeds_creep_ratio_times_the_warmup_level) {
  Fed f(AfcGuardConfig{});  // creep_windows 6, creep_ratio 1.5, warm-up 2 windows (102 ms > 0.1 s)
  std::vector<double> r = repeat(0.8, 2);
  for (int i = 0; i < 20; ++i) r.push_back(2.0);  // 2.5 x: below the growth limit 4 x 0.8
  AfcGuard::Verdict v;
  EXPECT_EQ(first_trip(f, r, &v), 8);  // the ring of six is full after window 2 + 6
  EXPECT_EQ(v.trip, GuardReason::residual_creep);
  EXPECT_NEAR(v.limit_nm, 1.5 * 0.8, 1e-9);
  EXPECT_NEAR(f.s.creep_mean_nm, 2.0, 1e-9);
}

TEST(AfcGuardRule, creep_ignores_a_steady_residual_a_rise_within_its_ratio_and_is_off_with_zero_windows) {
  Fed steady(AfcGuardConfig{});
  EXPECT_EQ(first_trip(steady, repeat(0.8, 40)), 0);
  Fed within(AfcGuardConfig{});
  std::vector<double> r = repeat(0.8, 2);
  for (int i = 0; i < 30; ++i) r.push_back(1.15);  // below 1.5 x 0.8 = 1.2
  EXPECT_EQ(first_trip(within, r), 0);
  AfcGuardConfig off;
  off.creep_windows = 0;
  Fed none(off);
  std::vector<double> rise = repeat(0.8, 2);
  for (int i = 0; i < 30; ++i) rise.push_back(2.0);
  EXPECT_EQ(first_trip(none, rise), 0);
}

namespace {

// Harmonic 4's guard fed with ε = ripple(t) cos 4θ + white noise of 2 Nm rms (fixed seed): the first
// 0.3 s at 2 rps (half-revolution windows of 250 samples: the noise's residual is small there, it
// sets the creep reference), then at 29 rps (windows of 17 samples: the residual of the noise alone
// is about 4 / sqrt(17) = 0.97 Nm rms). Only the creep rule is judged (growth and wander limits
// out of reach). Returns the first trip (none: no trip) after `seconds`.
AfcGuard::Verdict feed_h4(double ripple_fast_nm, double seconds, AfcGuard::State* st = nullptr) {
  AfcGuardConfig c;
  c.growth_ratio = 1e6;
  c.wander_ratio = 1e6;
  const AfcGuard g(c, 10.0, kT, true);
  AfcGuard::State s{};
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0.0, 2.0);
  double theta = 0.0;
  AfcGuard::Verdict first;
  for (int k = 0; k < static_cast<int>(seconds / kT); ++k) {
    const bool fast = k * kT >= 0.3;
    const double omega = 2.0 * M_PI * (fast ? 29.0 : 2.0);
    const double eps = (fast ? ripple_fast_nm : 0.0) * std::cos(4.0 * theta) + noise(rng);
    AfcGuard::Sample in;
    in.adapt = in.adapted = true;
    in.x = Cplx(0.2, 0.0);
    in.demod = eps * std::exp(Cplx(0.0, -4.0 * theta));
    in.eps = eps;
    in.theta_m_rad = theta;
    const AfcGuard::Verdict v = g.step_from_rt(s, 4, in);
    if (v.trip != GuardReason::none && first.trip == GuardReason::none) first = v;
    theta += omega * kT;
  }
  if (st != nullptr) *st = s;
  return first;
}

}  // namespace

TEST(AfcGuardRule, creep_limit_scales_with_the_window_noise_so_noise_alone_at_high_speed_does_not_trip) {
  AfcGuard::State s;
  const AfcGuard::Verdict v = feed_h4(0.0, 3.0, &s);  // 2.7 s at 29 rps: about 300 windows of 17 samples
  EXPECT_EQ(v.trip, GuardReason::none) << "limit " << v.limit_nm;
  // The noise floor estimated from the windows is what white noise of 2 Nm gives 17 samples.
  EXPECT_NEAR(s.noise_mean_nm, 4.0 / std::sqrt(17.0), 0.25);
  EXPECT_GT(s.creep_mean_nm, 0.75);  // above the fixed limit 1.5 x floor 0.5 that noise alone used to trip
}

TEST(AfcGuardRule, creep_still_trips_on_a_coherent_residual_above_the_noise_scaled_limit_at_high_speed) {
  const AfcGuard::Verdict v = feed_h4(4.0, 1.0);  // 4 Nm at h4: 4 x the noise floor of a window
  EXPECT_EQ(v.trip, GuardReason::residual_creep);
  // The limit it passed is the noise term's (3 x the mean noise floor of the last six windows,
  // some still from 2 rps), above the fixed 1.5 x floor 0.5 Nm, below the residual.
  EXPECT_GT(v.limit_nm, 1.5);
  EXPECT_LT(v.limit_nm, 3.0 * 4.0 / std::sqrt(17.0) + 0.5);
}

TEST(AfcGuardRule, amplitude_bound_trips_after_hold_s_at_the_bound_and_the_leaky_count_forgives_brief_touches) {
  AfcGuardConfig c = only_growth();
  c.hold_s = 0.05;
  Fed f(c);
  AfcGuard::Verdict v;
  int n = 0;
  for (; n < 1000 && v.trip == GuardReason::none; ++n) v = f.sample(Cplx(0.1, 0.0), Cplx(kBound, 0.0), true, true, true);
  EXPECT_EQ(v.trip, GuardReason::amplitude_bound);
  EXPECT_NEAR(n, 50, 1);
  EXPECT_EQ(v.limit_nm, kBound);

  Fed touch(c);  // at the bound one sample in five: +T then 4 x −T/4, never accumulates
  for (int k = 0; k < 2000; ++k)
    ASSERT_EQ(touch.sample(Cplx(0.1, 0.0), Cplx(kBound, 0.0), true, true, k % 5 == 0).trip, GuardReason::none) << k;
  EXPECT_LE(touch.s.at_bound_s, kT + 1e-12);
  Fed held(c);  // clipped but not adapted (the flag counts only with an update)
  for (int k = 0; k < 200; ++k) ASSERT_EQ(held.sample(Cplx(0.1, 0.0), Cplx(kBound, 0.0), true, false, true).trip, GuardReason::none);
}

TEST(AfcGuardRule, a_non_finite_estimate_trips_even_with_the_guard_disabled_and_a_finite_one_never_does) {
  AfcGuardConfig off;
  off.enabled = false;
  Fed f(off, false);
  for (int k = 0; k < 500; ++k) ASSERT_EQ(f.sample(Cplx(50.0, 0.0), Cplx(5.0, 5.0), true, true, true).trip, GuardReason::none);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(f.sample(Cplx(0.1, 0.0), Cplx(0.0, nan)).trip, GuardReason::non_finite);
  Fed inf(AfcGuardConfig{});
  EXPECT_EQ(inf.sample(Cplx(0.1, 0.0), Cplx(std::numeric_limits<double>::infinity(), 0.0)).trip,
            GuardReason::non_finite);
}

TEST(AfcGuardRule, disabled_it_never_trips_on_growth_but_still_measures_the_windows_for_the_adaptive_phase) {
  AfcGuardConfig off = only_growth();
  off.enabled = false;
  Fed f(off, true);
  std::vector<double> r = repeat(1.0, 4);
  for (int i = 0; i < 6; ++i) r.push_back(50.0);
  EXPECT_EQ(first_trip(f, r), 0);
  EXPECT_EQ(f.windows, 10);
  EXPECT_NEAR(f.s.residual_nm, 50.0, 1e-9);
  Fed none(off, false);  // nobody needs the windows
  (void)first_trip(none, r);
  EXPECT_EQ(none.windows, 0);
}

TEST(AfcGuardRule, rearm_is_due_after_rearm_after_s_only_within_the_budget_and_never_when_off) {
  AfcGuardConfig c;
  c.rearm_after_s = 0.1;
  c.max_auto_rearms = 2;
  const AfcGuard g(c, kBound, kT, true);
  AfcGuard::State s;
  int n = 1;
  while (!g.rearm_due_from_rt(s, 0) && n < 1000) ++n;
  EXPECT_NEAR(n, 100, 1);
  AfcGuard::State spent;
  for (int k = 0; k < 1000; ++k) ASSERT_FALSE(g.rearm_due_from_rt(spent, 2));
  AfcGuardConfig off;  // rearm_after_s = 0
  const AfcGuard never(off, kBound, kT, true);
  AfcGuard::State t;
  for (int k = 0; k < 1000; ++k) ASSERT_FALSE(never.rearm_due_from_rt(t, 0));
}

TEST(AfcGuardRule, the_loader_refuses_more_harmonics_than_the_afc_runs_naming_the_key_and_the_limit) {
  std::string yaml = "controller:\n  afc:\n    harmonics:\n";
  for (std::size_t h = 1; h <= Afc::kMaxHarmonics + 1; ++h)
    yaml += "      - {order: " + std::to_string(h) + ", gain_dob: 1, gain_conventional: 0.1}\n";
  std::string err;
  try {
    ConfigNode root = ConfigNode::load_string(yaml, "ctl.yaml");
    ConfigNode c = root.child("controller");
    (void)load_controller_config(c, 1e-3);
  } catch (const ConfigError& e) {
    err = e.what();
  }
  EXPECT_NE(err.find("ctl.yaml:"), std::string::npos) << err;
  EXPECT_NE(err.find("controller.afc.harmonics"), std::string::npos) << err;
  EXPECT_NE(err.find("at most " + std::to_string(Afc::kMaxHarmonics)), std::string::npos) << err;
  // The limit itself loads (orders 2..9: the conventional AFC's harmonic 1 has too little phase margin
  // just above min_speed_rad_s, which the check covers).
  std::string ok = "controller:\n  afc:\n    harmonics:\n";
  for (std::size_t h = 1; h <= Afc::kMaxHarmonics; ++h)
    ok += "      - {order: " + std::to_string(h + 1) + ", gain_dob: 1, gain_conventional: 0.1}\n";
  ConfigNode root = ConfigNode::load_string(ok, "ctl.yaml");
  ConfigNode c = root.child("controller");
  EXPECT_EQ(load_controller_config(c, 1e-3).afc.harmonics.size(), Afc::kMaxHarmonics);
}
